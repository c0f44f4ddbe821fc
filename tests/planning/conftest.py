"""Fixtures of the step-length planner tests: the Fig. 7 scenario and its reachable grid."""
import math

import numpy as np
import pytest

from frankctl.layout import CG_LA_ACCEL, CG_LA_FLIGHT, CG_LA_SPEED
from frankctl.build import controller_array
from frankctl.model.hybrid import touchdown_map
from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight
from frankctl.planning.reachable import (RG_LA0, RG_LA_LIMIT, RG_LEN, RG_OK, RG_TS, la0_bounds,
                                         reachable_grid_default)
from frankctl.control.reference import new_ref
from frankctl.planning.slip import integrate_template, slip_profile
from frankctl.planning.step_length import GRID_SHAPE
from tests.conftest import load

FIG7 = ("touchdown.theta0_deg=-3", "touchdown.xdot_r=0.4", "initial.xdot=0.4")


class Scenario:
    """Controller arrays and the touch-down after a flight from the apex (0, y_apex) at xd."""

    def __init__(self, y_apex=0.62, xd=0.4, theta_td_deg=-3.0):
        cfg = load("apex_height.yaml", *FIG7)
        self.cg, self.p = controller_array(cfg), cfg.robot.to_array()
        th = math.radians(theta_td_deg)
        Xf = np.array([0.0, y_apex, th, self.cg[CG_LA_FLIGHT], xd, 0.0, 0.0, 0.0])
        Xf_td, _, ok = predict_flight(Xf, th, self.cg[CG_LA_FLIGHT], 0.0, STOP_TOUCHDOWN, 2.5e-4, 3.0,
                                      self.cg, self.p)
        assert ok
        self.Xs = np.empty(6)
        self.foot_x = touchdown_map(Xf_td, self.p, self.Xs)
        self.lo, self.hi = la0_bounds(self.Xs[2], self.cg, self.p)

    def grid(self):
        n_La, n_sig = GRID_SHAPE
        out = np.zeros((n_La * n_sig, RG_LEN))
        reachable_grid_default(self.Xs, self.foot_x, 0.0, self.lo, self.hi, n_La, n_sig, self.cg, self.p, out)
        return out

    def template(self, row, rtol=1e-10):
        """The numerically integrated template for a grid row's policy: (tau, theta, thetad, Ld)."""
        ref = new_ref()
        slip_profile(ref, self.Xs[1], self.Xs[4], self.Xs[2], row[RG_LA0], row[RG_TS], self.cg[CG_LA_SPEED],
                     self.cg[CG_LA_ACCEL], row[RG_LA_LIMIT], self.p)
        return integrate_template(ref, self.Xs, self.p, rtol=rtol)


@pytest.fixture(scope="session")
def fig7():
    return Scenario()


@pytest.fixture(scope="session")
def fig7_grid(fig7):
    """The nominal grid and, for its valid rows, the template integrated at rtol 1e-10."""
    out = fig7.grid()
    valid = out[out[:, RG_OK] > 0]
    return valid, np.array([fig7.template(r) for r in valid])

