"""The step lengths one stance can reach from an apex, on the step planner's grid (docs/terrain.md).

    .venv/bin/python benchmarks/reachable_steps.py

From apexes (height [m] over flat ground, forward speed [m/s]) of configs/stepping_stones.yaml's
robot and planner: eq. 6's touch-down, the paper's 20 x 25 reachable grid (planning/reachable.py),
and the range of its step lengths, next apex heights and speeds. What the foothold rule's
step range and the look-ahead's lever (the next apex height) are chosen against.
"""
import math

import numpy as np

from frankctl.build import controller_array
from frankctl.config.load import load_experiment
from frankctl.planning.reachable import RG_LEN, RG_OK, RG_S, RG_XD_APEX, RG_Y_APEX, la0_bounds, reachable_grid
from frankctl.planning.slip import SLIP_NODES, SLIP_ORDER, SLIP_T_SUB
from frankctl.planning.step_length import GRID_SHAPE, touchdown_prediction

cfg = load_experiment("configs/stepping_stones.yaml")[0]
cg, p = controller_array(cfg), cfg.robot.to_array()
n_La, n_sig = GRID_SHAPE
for h in (0.60, 0.64, 0.70, 0.78):
    for xd in (0.25, 0.35, 0.45, 0.55, 0.65):
        Xf = np.zeros(8)
        Xf[1], Xf[2], Xf[3], Xf[4] = h, math.radians(cfg.touchdown.theta0_deg), cfg.controller.La_flight, xd
        _, Xs, foot_x, _, ok = touchdown_prediction(Xf, 0.0, cg, p)
        lo, hi = la0_bounds(Xs[2], cg, p)
        out = np.zeros((n_La * n_sig, RG_LEN))
        reachable_grid(Xs, foot_x, 0.0, lo, hi, n_La, n_sig, cg, p, SLIP_ORDER, SLIP_T_SUB, SLIP_NODES, out)
        g = out[out[:, RG_OK] > 0]
        print(f"apex {h:.2f} m, {xd:.2f} m/s: step {g[:, RG_S].min():.3f}-{g[:, RG_S].max():.3f} m; next apex "
              f"{g[:, RG_Y_APEX].min():.3f}-{g[:, RG_Y_APEX].max():.3f} m, "
              f"{g[:, RG_XD_APEX].min():.3f}-{g[:, RG_XD_APEX].max():.3f} m/s")
