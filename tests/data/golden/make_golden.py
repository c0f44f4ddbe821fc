"""Regenerate the golden steps.csv files the speed work is checked against (tests/sim/test_golden.py).

    .venv/bin/python tests/data/golden/make_golden.py

Written from main's code before the speed work (issue 15); rerun only when a change is meant
to move results, and say so in the commit.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
HERE = Path(__file__).resolve().parent
# config -> overrides: short runs keep the test cheap; every planner/law kind is covered
GOLDEN = {
    "apex_height": ("configs/apex_height.yaml", ["commands.hops=20"]),
    "apex_height_realistic": ("configs/apex_height_realistic.yaml", ["commands.hops=20"]),
    "apex_height_baseline": ("configs/apex_height_baseline.yaml", ["commands.hops=20"]),
    "step_length": ("configs/step_length.yaml", ["commands.hops=12"]),
}


def main() -> None:
    from frankctl.experiments.simulate import simulate

    with tempfile.TemporaryDirectory() as tmp:
        for name, (path, sets) in GOLDEN.items():
            r = simulate(ROOT / path, sets, out=Path(tmp) / name, trace=False)
            shutil.copy(r.run_dir / "steps.csv", HERE / f"{name}.steps.csv")
            print(f"{name}: {len(r.steps)} hops -> {name}.steps.csv")


if __name__ == "__main__":
    main()
