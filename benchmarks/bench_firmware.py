"""Cost of one emulated device tick with an answered COMMAND: the C firmware through its POSIX
port (ctypes, HAL callbacks into Python) against the Python device, in the same process, printed
as a ratio (docs/firmware.md). The plant is a still one, so this is the device's own cost.

    .venv/bin/python benchmarks/bench_firmware.py [--ticks 20000]
"""
from __future__ import annotations

import argparse
import time

from frankctl.hardware.cdevice import make_device
from frankctl.hardware.device import DeviceConfig, RawSample
from frankctl.hardware.protocol import Arm, ClearFault, Command, FrameDecoder, Hello, Telemetry, encode_frame


class StillPlant:
    def __init__(self):
        self.u = (0.0, 0.0)

    def read_raw(self):
        from frankctl.hardware.protocol import EncoderCounts

        return RawSample(EncoderCounts(108_600, 10_000, 1_000, 0, 600_000))

    def apply_current(self, a, b):
        self.u = (a, b)


def run(kind: str, ticks: int) -> float:
    dev = make_device(kind, StillPlant(), DeviceConfig(watchdog_ms=50))
    dec = FrameDecoder()
    seq = 1000
    for m in (Hello(nonce=1), ClearFault(), Arm()):
        dev.on_bytes(encode_frame(m, seq), 0)
        seq += 1
    horizon = tuple((1000 + j, -j) for j in range(25))
    first = dev.tx_seq  # IDENT and two ACKs went before: TELEMETRY i has seq first + i
    # the host's side (encoding) outside the timing: each COMMAND answers its tick on time
    cmds = [encode_frame(Command(1500, -200, 0, (first + i) & 0xFFFF, horizon), (seq + i) & 0xFFFF)
            for i in range(ticks)]
    outs = []
    t0 = time.perf_counter()
    for i in range(ticks):
        outs.append(dev.tick(i * 1000))
        dev.on_bytes(cmds[i], i * 1000 + 300)
    wall = time.perf_counter() - t0
    tel = [f for f in dec.feed(b"".join(outs)) if isinstance(f.msg, Telemetry)]
    assert dev.armed and len(tel) == ticks and dev.stats.late_commands == 0, (kind, dev.armed, len(tel))
    return wall / ticks * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20_000)
    args = ap.parse_args()
    run("c", 100)  # compile (once) and load the library outside the timing
    py = run("python", args.ticks)
    c = run("c", args.ticks)
    print(f"per tick + 25-entry COMMAND: python {py:.1f} us, c {c:.1f} us (c/python = {c / py:.2f}), "
          f"{args.ticks} ticks each")


if __name__ == "__main__":
    main()
