"""The estimator's touch-down rules (docs/mujoco.md): a contact whose leg does not compress as
the pinned foot would is deferred, but for at most estimator.touchdown_max_ticks ticks."""
import numpy as np

from frankctl import layout as lay
from frankctl.build import controller_array, initial_flight_state
from frankctl.estimation import estimator_init, estimator_update
from frankctl.model.integrate import rk4_step
from tests.conftest import load


def _first_stance_tick(max_ticks: int, compress: bool) -> int:
    """Ticks of closed contact until the estimate takes the touch-down, for a foot that meets the
    ground at the first sample and a leg that compresses as the model says, or not at all."""
    cfg = load("apex_height.yaml", f"estimator.touchdown_max_ticks={max_ticks}", "initial.y_apex=0.5435")
    cg, p = controller_array(cfg), cfg.robot.to_array()
    dt = cg[lay.CG_DT]
    Xf = initial_flight_state(cfg)
    Xf[4] = 0.0  # straight down
    Xf[5] = -1.0
    est = np.zeros(lay.E_LEN)
    estimator_init(est, Xf, 0.0, p)
    X = Xf.copy()
    for k in range(1, 20):
        X = rk4_step(0, X, 0.0, 0.0, dt, p)  # the hip goes on falling (flight model)
        meas = np.zeros(lay.M_LEN)
        meas[lay.M_T], meas[lay.M_TH], meas[lay.M_LA] = k * dt, X[2], X[3]
        meas[lay.M_X], meas[lay.M_Y] = X[0], X[1]
        foot_y0 = 0.5435 - p[0] * np.cos(Xf[2])  # where the foot met the ground, below the start
        L = (X[1] - foot_y0) / np.cos(X[2])
        meas[lay.M_L] = min(L, p[0]) if compress else p[0]
        meas[lay.M_CONTACT] = 1.0
        if estimator_update(est, meas, cg, p) == 1:
            return k
    return -1


def test_a_leg_that_compresses_is_taken_at_once():
    assert _first_stance_tick(5, compress=True) == 1


def test_a_contact_without_compression_is_taken_after_the_cap():
    """The foot still sinking (no leg compression): deferred, then taken at the cap."""
    assert _first_stance_tick(5, compress=False) == 5
    assert _first_stance_tick(3, compress=False) == 3
