"""Seed corpus for the libFuzzer target: frankctl.hardware.fuzz's seeded streams (every
mutation of docs/protocol.md's fuzzing section), each behind an intact HELLO, CLEAR_FAULT, ARM
so the device part starts armed. Usage: make_corpus.py OUT_DIR [N_FILES]."""
from __future__ import annotations

import random
import sys
from pathlib import Path

from frankctl.hardware import fuzz
from frankctl.hardware.protocol import Arm, ClearFault, Command, Hello, encode_frame


def main(out: Path, n_files: int = 64) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(0)
    for i in range(n_files):
        head = b"".join(encode_frame(m, 100 + k) for k, m in enumerate((Hello(nonce=i), ClearFault(), Arm())))
        horizon = tuple((rng.randrange(-20000, 20000), rng.randrange(-20000, 20000)) for _ in range(rng.randrange(8)))
        head += encode_frame(Command(rng.randrange(-20000, 20000), 0, 0, 0, horizon), 103)
        body = b"".join(w for _, _, w in fuzz.stream(rng, rng.randrange(1, 30), to_device=i % 4 != 3))
        (out / f"seed{i:03d}").write_bytes(bytes([rng.randrange(256)]) + head + body)
    print(f"{n_files} seed inputs in {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 64)
