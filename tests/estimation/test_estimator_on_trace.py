"""The estimator, replayed on a simulated run's exact sensor samples, reproduces the true state,
including across each impact (docs/model.md: an impact placed at the sample time instead of
where the predicted motion crosses the guard biases the post-impact velocities)."""
import numpy as np
import pytest

from frankctl.layout import (E_LAD, E_LD, E_LEN, E_PHASE, E_THD, E_UHIP, E_ULEG, E_XD, E_YD,
                                     M_CONTACT, M_L, M_LA, M_LEN, M_T, M_TH, M_X, M_Y)
from frankctl.estimation import estimator_init, estimator_update
from frankctl.build import controller_array
from frankctl.experiments.loop import MemorySink, run_hops
from frankctl.build import make_sim_robot
from frankctl.experiments.simulate import warm_up
from frankctl.model.hybrid import STANCE
from frankctl.sim.plant import TRACE_COLUMNS
from tests.conftest import load

COL = {c: i for i, c in enumerate(TRACE_COLUMNS)}
MEAS = ((M_TH, "m_theta"), (M_L, "m_L"), (M_LA, "m_La"), (M_X, "m_x"), (M_Y, "m_y"), (M_CONTACT, "m_contact"))


@pytest.fixture(scope="module")
def replay():
    # exact sensors (the shipped nominal config); the replay sees only what the controller saw
    cfg = load("apex_height.yaml", "commands.hops=6")
    warm_up(cfg)
    sink = MemorySink()
    assert run_hops(cfg, make_sim_robot(cfg), sink).status == "completed"
    tr = sink.trace_array
    cg, p = controller_array(cfg), cfg.robot.to_array()
    est = np.zeros(E_LEN)
    r0 = tr[0]
    estimator_init(est, np.array([r0[COL[c]] for c in ("x", "y", "theta", "La", "xd", "yd", "thetad", "Lad")]),
                   r0[COL["t"]], p)
    meas = np.zeros(M_LEN)
    out = []  # per row from the second: (changed, phase, velocity errors)
    for k, r in enumerate(tr):
        if k > 0:
            meas[M_T] = r[COL["t"]]
            for i, c in MEAS:
                meas[i] = r[COL[c]]
            changed = estimator_update(est, meas, cg, p)
            if int(est[E_PHASE]) == STANCE:
                err = [est[E_THD] - r[COL["thetad"]], est[E_LD] - r[COL["Ld"]], est[E_LAD] - r[COL["Lad"]]]
            else:
                err = [est[E_XD] - r[COL["xd"]], est[E_YD] - r[COL["yd"]], est[E_THD] - r[COL["thetad"]],
                       est[E_LAD] - r[COL["Lad"]]]
            out.append((changed, int(est[E_PHASE]), np.max(np.abs(err))))
        est[E_ULEG], est[E_UHIP] = r[COL["u_leg"]], r[COL["u_hip"]]  # what was applied over this tick
    return out


# Largest velocity error measured [m/s or rad/s] (6 hops of configs/apex_height.yaml): ordinary
# ticks 9.6e-7 (the estimator predicts with one RK4 step per tick, the plant with two, and the
# smoothed SEA friction is steep near zero speed), the sample after touch-down 1.9e-11, after
# take-off 2.5e-9. Placing an impact at the sample time instead errs by 1e-2 - 1e-1.
# Bounds at about 3x (the touch-down one at a round-off floor).
TOL_TICK = 3e-6
TOL_IMPACT = {"touch-down": 1e-10, "take-off": 7.5e-9}


def test_estimate_matches_the_plant_between_impacts(replay):
    errs = [e for changed, _, e in replay if not changed]
    assert len(errs) > 2000
    assert max(errs) < TOL_TICK


@pytest.mark.parametrize("phase, name", [(STANCE, "touch-down"), (0, "take-off")])
def test_velocities_after_each_impact_match_the_plant(replay, phase, name):
    errs = [e for changed, ph, e in replay if changed and ph == phase]
    assert len(errs) >= 5, name
    assert max(errs) < TOL_IMPACT[name], (name, errs)
