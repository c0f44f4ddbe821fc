"""Step-length planning, steps i-v (step_length.py): reach, landing, infeasible commands, inputs."""
import math

import numpy as np
import pytest

from frankctl.layout import CG_K_RAIBERT, CG_LEN, CG_TH_MAX, CG_TH_MIN, CG_THETA0, CG_XDOT_R
from frankctl.control.touchdown import theta_td_raibert
from frankctl.model.hybrid import takeoff_map
from frankctl.params import P_L0
from frankctl.control.reference import R_LD_TO, R_TAU_TO, R_TBLEND, new_ref, ref_closed_form, ref_eval, ref_La
from frankctl.planning.reachable import integrate_flight
from frankctl.planning.slip import integrate_template, slip_takeoff
from frankctl.planning.step_length import S_TOL, StepPlan, plan_step_length, touchdown_prediction

COMMANDS = (0.13, 0.17, 0.20, 0.23, 0.26)
# measured over 15 commands 0.12-0.265 m: median 0.004 mm, max 0.044 mm
LANDING_BOUND = 0.15e-3


@pytest.fixture(scope="module")
def plans(fig7):
    out = {}
    for S_ref in COMMANDS:
        ref = new_ref()
        out[S_ref] = (plan_step_length(fig7.Xs, fig7.foot_x, 0.0, S_ref, fig7.cg, fig7.p, ref), ref)
    return out


@pytest.mark.parametrize("S_ref", COMMANDS)
def test_reachable_commands_are_met_within_1mm(plans, S_ref):
    plan, _ = plans[S_ref]
    assert plan.feasible and plan.infeasible_dist == 0.0
    assert abs(plan.S_pred - S_ref) < min(1e-3, S_TOL)
    assert plan.S_min < S_ref < plan.S_max


@pytest.mark.parametrize("S_ref", COMMANDS)
def test_ref_holds_the_plan(plans, fig7, S_ref):
    plan, ref = plans[S_ref]
    assert ref_La(ref, 0.0) == pytest.approx(fig7.Xs[2])
    assert ref_closed_form(ref, 0.0)[:2] == pytest.approx((fig7.Xs[1], fig7.Xs[4]))
    assert slip_takeoff(ref, fig7.p[P_L0], 1.0) == pytest.approx(plan.tau_to, abs=1e-12)
    assert ref[R_TAU_TO] == plan.tau_to and ref[R_LD_TO] == plan.Ld_to
    assert ref[R_TBLEND] == 0.0


@pytest.mark.parametrize("S_ref", COMMANDS)
def test_the_integrated_template_driven_by_the_plan_lands_on_s_ref(plans, fig7, S_ref):
    """Stance and flight both integrated by solve_ivp (rtol 1e-10) from the plan's reference."""
    plan, ref = plans[S_ref]
    tau, th, thd, Ld = integrate_template(ref, fig7.Xs, fig7.p)
    Xf = np.empty(8)
    takeoff_map(np.array([th, fig7.p[P_L0], ref_La(ref, tau), thd, Ld, 0.0]), fig7.foot_x, 0.0, fig7.p, Xf)
    cg = fig7.cg
    th_next = theta_td_raibert(cg[CG_THETA0], cg[CG_K_RAIBERT], cg[CG_XDOT_R], Xf[4], cg[CG_TH_MIN],
                               cg[CG_TH_MAX])
    S = integrate_flight(Xf, th_next, 0.0, cg, fig7.p) - fig7.foot_x
    assert abs(S - S_ref) < LANDING_BOUND


@pytest.mark.parametrize("S_ref", (0.02, 0.60))
def test_infeasible_commands_are_marked_not_raised(fig7, S_ref):
    ref = new_ref()
    plan = plan_step_length(fig7.Xs, fig7.foot_x, 0.0, S_ref, fig7.cg, fig7.p, ref)
    assert not plan.feasible
    assert plan.infeasible_dist == pytest.approx(abs(plan.S_pred - S_ref)) and plan.infeasible_dist > 0.05
    # the nearest reachable step: at (or refined past) the grid's extreme on that side
    if S_ref < plan.S_min:
        assert plan.S_pred <= plan.S_min + 1e-9
    else:
        assert plan.S_pred >= plan.S_max - 1e-9
    assert slip_takeoff(ref, fig7.p[P_L0], 1.0) == pytest.approx(plan.tau_to, abs=1e-12)


def test_warm_replan_from_the_measured_touchdown(fig7, plans):
    plan, _ = plans[0.20]
    Xs = fig7.Xs.copy()
    Xs[3] += 0.03
    Xs[4] *= 1.02
    ref = new_ref()
    re = plan_step_length(Xs, fig7.foot_x, 0.0, 0.20, fig7.cg, fig7.p, ref, warm=plan)
    assert re.warm and re.feasible and abs(re.S_pred - 0.20) < S_TOL
    assert math.isnan(re.S_min) and re.n_eval < 80


def test_touchdown_derivatives_switch_the_start_blend_on(fig7):
    ref = new_ref()
    plan = plan_step_length(fig7.Xs, fig7.foot_x, 0.0, 0.2, fig7.cg, fig7.p, ref, Ldd_td=-3.0, Lddd_td=380.0)
    assert 0.0 < ref[R_TBLEND] <= 0.6 * plan.tau_to
    r = ref_eval(ref, 0.0)
    assert (r[2], r[3]) == pytest.approx((-3.0, 380.0))
    assert ref_eval(ref, plan.tau_to)[0] == pytest.approx(fig7.p[P_L0], abs=1e-12)


def test_touchdown_prediction_is_step_i(fig7):
    cg, p = fig7.cg, fig7.p
    Xf = np.array([0.3, 0.60, 0.06, 0.02, 0.45, 1.1, 0.6, 0.0])
    th_td, Xs, foot_x, t_fl, ok = touchdown_prediction(Xf, 0.0, cg, p)
    assert ok and th_td == theta_td_raibert(cg[CG_THETA0], cg[CG_K_RAIBERT], cg[CG_XDOT_R], 0.45,
                                             cg[CG_TH_MIN], cg[CG_TH_MAX])
    assert Xs[1] == pytest.approx(p[P_L0]) and Xs[4] < 0 and Xs[0] == pytest.approx(th_td, abs=2e-3)
    assert foot_x > 0.3 and 0.2 < t_fl < 0.5


def _bad_inputs(fig7):
    Xs, cg = fig7.Xs, fig7.cg
    yield dict(Xs_td=Xs[:5])
    yield dict(Xs_td=np.where(np.arange(6) == 3, np.nan, Xs))
    yield dict(Xs_td=np.where(np.arange(6) == 4, 0.5, Xs))        # not compressing
    yield dict(Xs_td=np.where(np.arange(6) == 1, 0.2, Xs))        # not a touch-down
    yield dict(S_ref=math.inf)
    yield dict(cg=cg[:CG_LEN - 1])
    yield dict(ref=np.zeros(3))


def test_bad_inputs_are_rejected_once_at_the_entry(fig7):
    for bad in _bad_inputs(fig7):
        args = dict(Xs_td=fig7.Xs, foot_x=fig7.foot_x, foot_y=0.0, S_ref=0.2, cg=fig7.cg, p=fig7.p,
                    ref=new_ref())
        args.update(bad)
        with pytest.raises(ValueError):
            plan_step_length(**args)


def test_plan_reports_its_timing(plans):
    plan, _ = plans[0.20]
    assert isinstance(plan, StepPlan)
    assert plan.grid_ms > 0 and plan.refine_ms > 0 and plan.n_eval > 0
