"""What the MuJoCo apex miss follows once the foot height is settled (docs/mujoco.md, rule 5): the
leg's speed at touch-down.

    python tools/mujoco_touchdown_speed.py        # 32 hops of apex_height.yaml on MuJoCo, the fit's term off and on

Per hop (hops 3+): the apex miss h_apex - h_plan (the plant's apex against the height the planner
aimed at) and the leg's speed dL/dt at the touch-down the plan was made at (the reference's start);
their correlation, and what a least-squares fit of the miss leaves on that speed alone and with
the target (the terms adaptation.touchdown_speed learns online); then the apex error with the
setting off (the fit on the target alone) and on.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from frankctl.config.load import load_experiment  # noqa: E402
from frankctl.experiments.simulate import run_simulation  # noqa: E402


def run(touchdown_speed: bool, hops: int = 32) -> np.ndarray:
    """Rows (miss [m], touch-down dL/dt [m/s], h_plan [m], apex error [%]) of hops 3+."""
    cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml",
                             ["plant.engine=mujoco", f"commands.hops={hops}",
                              f"adaptation.touchdown_speed={str(touchdown_speed).lower()}"])
    res = run_simulation(cfg, write=False, keep_trace=True)
    tr = res.trace
    rows = []
    for s in res.steps[3:]:
        idx = np.where((tr["step"] == s["step"]) & (tr["phase"] == 1))[0]
        ld_td = tr["Ld_ref"][idx][np.isfinite(tr["Ld_ref"][idx])][0]
        rows.append((s["h_apex"] - s["h_plan"], ld_td, s["h_plan"], s["apex_error_pct"]))
    return np.array(rows)


def _resid_mm(y: np.ndarray, *cols: np.ndarray) -> float:
    X = np.column_stack([np.ones_like(y), *cols])
    c, *_ = np.linalg.lstsq(X, y, rcond=None)
    return 1e3 * float(np.std(y - X @ c))


def main() -> None:
    off = run(False)
    miss, ld, h_plan = off[:, 0], off[:, 1], off[:, 2]
    print("adaptation.touchdown_speed=false (hops 3+ of 32):")
    print(f"  apex miss {1e3 * miss.mean():+.3f} +- {1e3 * miss.std():.3f} mm; touch-down dL/dt "
          f"{ld.mean():+.2f} +- {ld.std():.2f} m/s, its correlation with the miss {np.corrcoef(miss, ld)[0, 1]:+.2f}")
    print(f"  miss left by a fit on dL/dt {_resid_mm(miss, ld):.3f} mm, on dL/dt and the target "
          f"{_resid_mm(miss, ld, h_plan):.3f} mm")
    print(f"  apex error {off[:, 3].mean():.3f} %")
    on = run(True)
    print(f"adaptation.touchdown_speed=true: apex error {on[:, 3].mean():.3f} % (max {on[:, 3].max():.2f})")


if __name__ == "__main__":
    main()
