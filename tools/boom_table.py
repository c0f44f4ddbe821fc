"""docs/mujoco.md's boom-model table (issue 22 item 1): robot.boom_model effective against
geometric, on frankctl's own plant and on the MuJoCo plant (whose boom is a rod on hinges either
way), through `simulate`, graded by the plant's truth as tools/mujoco_table.py grades.

    python tools/boom_table.py            # print the table (8 runs of 32-33 hops)
    python tools/boom_table.py --write    # and replace the block in docs/mujoco.md
    python tools/boom_table.py --hops 8   # a shorter smoke run

Each row is `frankctl simulate CONFIG --no-trace [--set plant.engine=mujoco] --set
robot.boom_model=MODEL`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(ROOT))

from mujoco_table import _fmt, simulate_row, write_block  # noqa: E402

CONFIGS = ("apex_height.yaml", "step_length.yaml")
DOC = ROOT / "docs" / "mujoco.md"
BEGIN, END = "<!-- boom-table:begin -->", "<!-- boom-table:end -->"


def table(hops: int | None = None) -> str:
    lines = ["| config | plant | robot.boom_model | apex error hops 3+ [% of clearance] / mean \\|S − S_ref\\| | "
             "apex speed [m/s] (cmd 0.42) | stance at the current limit | foot slide per stance, status |",
             "|---|---|---|---|---|---|---|"]
    extra = [f"commands.hops={hops}"] if hops else []
    for config in CONFIGS:
        for plant, sets in (("frankctl", []), ("MuJoCo", ["plant.engine=mujoco"])):
            for model in ("effective", "geometric"):
                print(f"  {config} {plant} {model} ...", file=sys.stderr, flush=True)
                m = simulate_row(config, sets + [f"robot.boom_model={model}"] + extra)
                lines.append(f"| `{config}` | {plant} | {model} | " + " | ".join(_fmt(m)) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="replace the table in docs/mujoco.md")
    ap.add_argument("--hops", type=int, default=None, help="hops per run (default: the config's)")
    args = ap.parse_args()
    text = table(args.hops)
    print(text)
    if args.write:
        write_block(DOC, BEGIN, END, text)


if __name__ == "__main__":
    main()
