"""docs/mujoco.md's compliant-ground table (issue 22 item 2): frankctl's own plant with
ground.contact rigid and compliant, beside the MuJoCo plant, with frankctl's contact rules on
("after") and off ("before", tools/mujoco_table.py's BEFORE), through `simulate`, graded by the
plant's truth as tools/mujoco_table.py grades.

    python tools/compliant_table.py                 # print the table
    python tools/compliant_table.py --write         # and replace the block in docs/mujoco.md
    python tools/compliant_table.py --hops 8        # a shorter smoke run
    python tools/compliant_table.py --plants rigid,compliant,compliant_1e5,compliant_2e5,compliant_5e5
                                                    # without MuJoCo (docs/mujoco.md's table)

Each row is `frankctl simulate CONFIG --no-trace [--set ground.contact=compliant [--set
ground.stiffness_N_per_m=K] | --set plant.engine=mujoco] [BEFORE]`; the last column is the
run's wall time in this process (the numba cache warm; the first row of a process also loads it).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(ROOT))

from mujoco_table import BEFORE, _fmt, simulate_row, write_block  # noqa: E402

CONFIGS = ("apex_height.yaml", "step_length.yaml")
# compliant_1e5: the stiffness at which frankctl's compliant plant best follows the MuJoCo plant's
# default ground on a passive drop (docs/mujoco.md, "Compliant ground in frankctl's own plant")
PLANTS = {"rigid": ("frankctl, rigid", []),
          "compliant": ("frankctl, compliant (K = 5e4)", ["ground.contact=compliant"]),
          "compliant_1e5": ("frankctl, compliant (K = 1e5)", ["ground.contact=compliant", "ground.stiffness_N_per_m=1e5"]),
          "compliant_2e5": ("frankctl, compliant (K = 2e5)", ["ground.contact=compliant", "ground.stiffness_N_per_m=2e5"]),
          "compliant_5e5": ("frankctl, compliant (K = 5e5)", ["ground.contact=compliant", "ground.stiffness_N_per_m=5e5"]),
          "mujoco": ("MuJoCo", ["plant.engine=mujoco"])}
# The table compares with the MuJoCo residual of rules 1-4 (docs/mujoco.md): it runs with the
# settings that residual was measured with, before rule 5 learnt it away and rule 3's ramp grew
# to 100 ms for the step configs
PINNED = ["adaptation.touchdown_speed=false", "controller.feedback_ramp_s=0.06"]
DOC = ROOT / "docs" / "mujoco.md"
BEGIN, END = "<!-- compliant-table:begin -->", "<!-- compliant-table:end -->"


def table(hops: int | None = None, plants: tuple[str, ...] = tuple(PLANTS)) -> str:
    lines = ["| config | plant | rules | apex error hops 3+ [% of clearance] / mean \\|S − S_ref\\| | "
             "apex speed [m/s] (cmd 0.42) | stance at the current limit | foot slide per stance, status | wall [s] |",
             "|---|---|---|---|---|---|---|---|"]
    extra = [f"commands.hops={hops}"] if hops else []
    for config in CONFIGS:
        for key in plants:
            name, sets = PLANTS[key]
            for rules, rsets in (("before", BEFORE), ("after", [])):
                print(f"  {config} {name} {rules} ...", file=sys.stderr, flush=True)
                t0 = time.perf_counter()
                m = simulate_row(config, PINNED + sets + rsets + extra)
                wall = time.perf_counter() - t0
                lines.append(f"| `{config}` | {name} | {rules} | " + " | ".join(_fmt(m)) + f" | {wall:.1f} |")
                print("   " + lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="replace the table in docs/mujoco.md")
    ap.add_argument("--hops", type=int, default=None, help="hops per run (default: the config's)")
    ap.add_argument("--plants", default=",".join(PLANTS), help="comma-separated: rigid, compliant, mujoco")
    args = ap.parse_args()
    text = table(args.hops, tuple(args.plants.split(",")))
    print(text)
    if args.write:
        write_block(DOC, BEGIN, END, text)


if __name__ == "__main__":
    main()
