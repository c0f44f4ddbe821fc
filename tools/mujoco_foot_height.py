"""What the MuJoCo apex error follows (docs/mujoco.md, rule 4): the foot height the planner plans on.

    python tools/mujoco_foot_height.py            # 32 hops of apex_height.yaml on MuJoCo, rule 4 off and on
    python tools/mujoco_foot_height.py --set ground.contact=compliant --set ground.stiffness_N_per_m=1e5
                                                  # the same on frankctl's compliant ground instead

Per hop (hops 3+): the foot height the touch-down read and, with the rule on, the one averaged
once the foot has settled, against the foot's height at the last stance tick (where it leaves
the ground; the plant's truth); the apex miss h_apex - h_plan (what the model got wrong) and its
correlation with the planner's foot-height error.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from frankctl import layout as lay  # noqa: E402
from frankctl.config.load import load_experiment  # noqa: E402
from frankctl.experiments import planners  # noqa: E402
from frankctl.experiments.simulate import run_simulation  # noqa: E402


def run(settle_s: float, hops: int = 32, plant: list[str] | None = None) -> dict:
    read = {}
    td_orig, st_orig = planners.ApexHeightPlanner.plan_touchdown, planners.ApexHeightPlanner.plan_settled

    def td(self, ctrl, hop, plan):
        read[hop] = [ctrl.est[lay.E_FOOTY], np.nan]
        return td_orig(self, ctrl, hop, plan)

    def st(self, ctrl, hop, plan):
        info = st_orig(self, ctrl, hop, plan)
        read[hop][1] = ctrl.est[lay.E_FOOTY]
        return info

    planners.ApexHeightPlanner.plan_touchdown, planners.ApexHeightPlanner.plan_settled = td, st
    try:
        cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml",
                                 (plant or ["plant.engine=mujoco"]) + [f"commands.hops={hops}",
                                                                       f"planner.replan_settled_s={settle_s}",
                                                                       # rule 4 alone: rule 5
                                                                       # (tools/mujoco_touchdown_speed.py)
                                                                       # learns on top of it
                                                                       "adaptation.touchdown_speed=false"])
        res = run_simulation(cfg, write=False, keep_trace=True)
    finally:
        planners.ApexHeightPlanner.plan_touchdown, planners.ApexHeightPlanner.plan_settled = td_orig, st_orig
    tr = res.trace
    rows = []
    for s in res.steps[3:]:
        hop = s["step"]
        j = np.where((tr["step"] == hop) & (tr["phase"] == 1))[0][-1]
        y_to = tr["y"][j] - tr["L"][j] * np.cos(tr["theta"][j])
        y_td, y_settled = read[hop]
        rows.append((1e3 * y_td, 1e3 * y_settled, 1e3 * y_to, 1e3 * (s["h_apex"] - s["h_plan"]), s["apex_error_pct"]))
    return {"rows": np.array(rows), "summary": res.summary}


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=None, dest="sets",
                    help="the plant instead of plant.engine=mujoco (dotted.key=value, repeatable)")
    args = ap.parse_args()
    for settle in (0.0, 0.03):
        r = run(settle, plant=args.sets)["rows"]
        used = r[:, 1] if settle else r[:, 0]
        err = used - r[:, 2]
        print(f"planner.replan_settled_s={settle:g} (hops 3+ of 32):")
        print(f"  foot height read at touch-down {r[:, 0].mean():+.2f} +- {r[:, 0].std():.2f} mm, "
              f"at take-off {r[:, 2].mean():+.2f} +- {r[:, 2].std():.2f} mm")
        if settle:
            print(f"  foot height read settled {r[:, 1].mean():+.2f} +- {r[:, 1].std():.2f} mm")
        print(f"  |planned-on - take-off| {np.abs(err).mean():.2f} mm; apex miss {r[:, 3].mean():+.3f} +- "
              f"{r[:, 3].std():.3f} mm, its correlation with planned-on - take-off {np.corrcoef(r[:, 3], err)[0, 1]:+.2f}; "
              f"apex error {r[:, 4].mean():.3f} %")


if __name__ == "__main__":
    main()
