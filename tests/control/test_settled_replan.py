"""The settled-foot re-plan (planner.replan_settled_s; docs/mujoco.md, "What changed").

On a compliant ground the foot height read at the touch-down is mid-transient, so the planner's
take-off height errs by the foot's sink then against its sink at take-off. The rule re-solves the
thrust T after touch-down on the foot height averaged over T/2..T. Guarded here: the trigger
(once a stance, at T, the mean of the window's samples), and that the re-plan moves the thrust
the way the foot height says (a foot found lower needs more thrust for the same apex).
"""
from __future__ import annotations

import math

import numpy as np

from frankctl import layout as lay
from frankctl.config.load import load_experiment
from frankctl.control.controller import controller_estimate
from frankctl.experiments.loop import Controller
from frankctl.model.hybrid import STANCE
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _controller(T: float) -> Controller:
    cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml", [f"planner.replan_settled_s={T}"])
    return Controller(cfg)


def _meas(t: float, foot_y: float, L: float = 0.52, th: float = 0.0) -> np.ndarray:
    m = np.zeros(lay.M_LEN)
    m[lay.M_T], m[lay.M_TH], m[lay.M_L], m[lay.M_LA] = t, th, L, 0.02
    m[lay.M_Y] = foot_y + L * math.cos(th)
    m[lay.M_CONTACT] = 1.0
    return m


def _in_stance(ctrl: Controller) -> None:
    e = ctrl.est
    e[lay.E_PHASE], e[lay.E_T], e[lay.E_TTD] = STANCE, 0.0, 0.0
    e[lay.E_TH], e[lay.E_L], e[lay.E_LA], e[lay.E_LD] = 0.0, 0.52, 0.02, -1.0
    e[lay.E_LMEAS] = 0.52


def test_the_re_plan_is_due_once_at_T_with_the_window_mean():
    ctrl = _controller(0.02)
    _in_stance(ctrl)
    due = []
    for k in range(1, 41):
        t = 1e-3 * k
        foot = -2e-3 if t < 0.0095 else -1e-3 - 1e-4 * (k % 2)  # sunk early, then ringing
        due.append(controller_estimate(ctrl.est, _meas(t, foot), ctrl.cg, ctrl.p))
    assert [k + 1 for k, d in enumerate(due) if d] == [20]
    # the window is 10..20 ms: eleven samples alternating -1.0 and -1.1 mm
    expect = np.mean([-1e-3 - 1e-4 * (k % 2) for k in range(10, 21)])
    assert abs(ctrl.est[lay.E_FOOTY_SETTLED] - expect) < 1e-12
    assert ctrl.est[lay.E_SETTLED] == 1.0


def test_off_by_default_never_due():
    ctrl = _controller(0.0)
    _in_stance(ctrl)
    assert not any(controller_estimate(ctrl.est, _meas(1e-3 * k, -1e-3), ctrl.cg, ctrl.p) for k in range(1, 60))


def test_a_lower_foot_gets_more_thrust_for_the_same_apex():
    """The planned apex is the hip's, so a foot 1 mm lower than the touch-down read must be met by
    a thrust that gives 1 mm more clearance: the predicted apex from the new foot is the target."""
    from frankctl.planning.apex import predicted_apex_state
    from frankctl.control.reference import R_TAU_TO

    ctrl = _controller(0.02)
    e = ctrl.est
    e[lay.E_PHASE], e[lay.E_T] = STANCE, 1.0
    e[lay.E_TH], e[lay.E_L], e[lay.E_LA], e[lay.E_THD], e[lay.E_LD] = -0.06, 0.54, 0.02, 0.64, -1.35
    e[lay.E_FOOTX], e[lay.E_FOOTY] = 0.0, -2e-3
    ctrl.plan_touchdown(3, {})
    dLa_td = ctrl.dLa
    e[lay.E_FOOTY_SETTLED], e[lay.E_SETTLED] = -3e-3, 1.0
    info = ctrl.plan_touchdown(3, {})
    assert info["status_td"] == 0 and e[lay.E_SETTLED] == 2.0 and e[lay.E_FOOTY] == -3e-3
    assert ctrl.dLa > dLa_td + 1e-4  # more thrust (measured 0.4 mm more SEA travel)
    Xs = np.array([-0.06, 0.54, 0.02, 0.64, -1.35, 0.0])
    y_apex, _, _, _ = predicted_apex_state(ctrl.ref, Xs, 0.0, -3e-3, ctrl.ref[R_TAU_TO], ctrl.cg, ctrl.p)
    assert abs(y_apex - ctrl.planner.td[2]) < 1e-6
