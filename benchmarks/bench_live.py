"""What `--live` costs the loop's process: one snapshot (read the robot's counters, copy the hop
rows) and its pickle, in thread CPU time, against the 1 ms control tick.

    .venv/bin/python benchmarks/bench_live.py

The drawing itself happens in another process (frankctl/cli/live.py); the pipe write releases
the GIL. benchmarks/bench_link.py --live both measures the loop end to end with and without.
"""
from __future__ import annotations

import pickle
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from frankctl.cli.live import HOP_ROWS, REFRESH_PER_S, SHOWN_STEP_KEYS, hardware_snapshot  # noqa: E402


class FakeRobot:
    """The attributes hardware_snapshot reads, sized as after 60 s at 1 kHz."""

    def __init__(self):
        self.latencies_s = [1e-4] * 60_000
        self.armed_at_s, self.t, self.device_ticks, self.missed = 1.0, 60.0, 60_000, 12
        self._last_cmd = (3.2, -0.4, None)


def main(n: int = 5000) -> None:
    snap = hardware_snapshot({"robot": FakeRobot()})
    hops = [(i, {k: 0.1 for k in SHOWN_STEP_KEYS}) for i in range(HOP_ROWS)]
    t0 = time.thread_time()
    for _ in range(n):
        body = pickle.dumps({"snap": {"elapsed": "60.0 s", **snap()}, "hops": list(hops), "n": HOP_ROWS},
                            protocol=pickle.HIGHEST_PROTOCOL)
    per = (time.thread_time() - t0) / n
    print(f"one snapshot + pickle: {per * 1e6:.1f} us of Python holding the GIL ({len(body)} bytes), "
          f"{per / 1e-3:.3f} of a 1 ms tick; at {REFRESH_PER_S:g} Hz {per * REFRESH_PER_S * 1e2:.4f} % of one core")


if __name__ == "__main__":
    main()
