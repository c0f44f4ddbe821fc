"""Long seeded fuzz of the link: 10^6 frames each through the frame decoder, the host's reader
and the device (frankctl/hardware/fuzz.py; the CI test runs 10^5). Prints the figures quoted in
docs/protocol.md §3 and exits 1 if any invariant broke.

    .venv/bin/python benchmarks/fuzz_link.py [--frames 1000000] [--seed 0]
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from frankctl.hardware import fuzz


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = {}
    ok = True
    for name, f in (("decoder", fuzz.fuzz_decoder), ("host", fuzz.fuzz_host), ("device", fuzz.fuzz_device)):
        t0 = time.perf_counter()
        rep = f(args.frames, args.seed)
        wall = time.perf_counter() - t0
        ok &= not rep.problems
        out[name] = {"frames": rep.frames, "wall_s": round(wall, 1), "problems": rep.problems,
                     **{k: v for k, v in vars(rep).items() if k not in ("frames", "problems") and v}}
        print(f"{name}: {json.dumps(out[name])}", flush=True)
    d = out["decoder"]
    if d.get("damaged_total"):
        print(f"undetected random corruptions: {d.get('damaged_accepted', 0)} of {d['damaged_total']} "
              f"({d.get('damaged_accepted', 0) / d['damaged_total']:.2e}; CRC-16 predicts {2 ** -16:.2e})")
    print("OK" if ok else "INVARIANT BROKEN")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
