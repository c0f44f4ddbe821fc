"""Which linear ground (K, B) of frankctl's compliant plant follows the MuJoCo plant's default
ground (ground.stiffness_N_per_m 5e4, ground.damping_Ns_per_m 200) on a passive drop and bounce
(docs/mujoco.md, "Compliant ground in frankctl's own plant").

    python tools/compliant_drop_fit.py

The drop of tests/sim/test_mujoco_plant.py: 0.62 m at rest, the SEA held at 0.02 m, 600 ticks of
1 ms. Per (K, B): the hip heights' largest and RMS difference from MuJoCo's, the peak penetration
of each, and the penetration at tick 300 (the foot under the stance's load).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from frankctl.params import load_params  # noqa: E402
from frankctl.sim.compliant import CompliantPlant, compliant_substeps  # noqa: E402

LA0 = 0.02


def sea_hold(p, La: float, Lad: float) -> float:
    u = (p.k * (LA0 + p.c_main) + p.k_p * (LA0 + p.c_tension)) / p.gamma + (2e4 * (LA0 - La) - 750.0 * Lad) / p.gamma
    return min(max(u, -p.u_max), p.u_max)


def drop(plant, p, ticks: int = 600) -> tuple[np.ndarray, np.ndarray]:
    """Hip height and penetration per tick."""
    y, pen = [], []
    for _ in range(ticks):
        s = plant.state()
        plant.step(sea_hold(p, s[2], s[9]), 0.0)
        plant.contact()  # MujocoPlant's lateral servo goes limp on the contact it last saw
        y.append(plant.state()[4])
        pen.append(-plant.foot_bottom_z())
    return np.array(y), np.array(pen)


def mujoco_drop(p):
    from frankctl.sim.mjcf import ContactSpec
    from frankctl.sim.mujoco_plant import MujocoPlant

    mj = MujocoPlant(p, ContactSpec(5e4, 200.0, p.ground_mu), 1e-3, 1e-4)
    mj.set_flight_state(np.array([0.0, 0.62, 0.0, LA0, 0.0, 0.0, 0.0, 0.0]))
    return drop(mj, p)


def compliant_drop(p, K: float, B: float):
    fk = CompliantPlant(p, K, B, p.ground_mu, 1e-3, compliant_substeps(1e-3, 2, K, B, p.m_l))
    fk.set_flight_state(np.array([0.0, 0.62, 0.0, LA0, 0.0, 0.0, 0.0, 0.0]))
    return drop(fk, p)


def main() -> None:
    p = load_params(ROOT / "configs" / "frank.yaml")
    y_mj, pen_mj = mujoco_drop(p)
    print("| K [N/m] | B [N s/m] | max \\|Δy\\| [mm] | RMS Δy [mm] | peak penetration MuJoCo / here [mm] | "
          "penetration at 300 ms MuJoCo / here [mm] |")
    print("|---|---|---|---|---|---|")
    for K in (5e4, 1e5, 2e5, 5e5):
        for B in (200.0, 400.0, 800.0):
            y, pen = compliant_drop(p, K, B)
            d = 1e3 * (y - y_mj)
            print(f"| {K:.0e} | {B:.0f} | {np.max(np.abs(d)):.2f} | {np.sqrt(np.mean(d * d)):.2f} | "
                  f"{1e3 * pen_mj.max():.2f} / {1e3 * pen.max():.2f} | {1e3 * pen_mj[300]:.2f} / {1e3 * pen[300]:.2f} |")


if __name__ == "__main__":
    main()
