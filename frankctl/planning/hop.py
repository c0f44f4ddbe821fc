"""The per-hop planning calls of Fig. 3, on the controller's arrays (pure, compiled).

``plan_for_theta`` runs in flight for a chosen touch-down angle (eq. 6's, or the model law's
candidates in ``plan_at_takeoff_speed``): flight prediction to the touch-down (ground assumed at
the last foothold's estimated height, since the controller is not told the ground), and the
stance plan from the predicted touch-down state.
``plan_at_touchdown`` re-plans from the measured touch-down state, warm-started by the first plan;
this is how early or late touch-downs on uneven ground are absorbed.
"""
import numpy as np
from numba import njit

from frankctl.layout import CG_LA_FLIGHT, CG_TH_MAX, CG_TH_MIN, E_FOOTX, E_FOOTY, E_T, E_THTD_CMD, E_TTD
from frankctl.control.pfl import pfl_terms
from frankctl.estimation import pack
from frankctl.model.hybrid import FLIGHT, STANCE, touchdown_map
from frankctl.planning.apex import PLAN_NO_TOUCHDOWN, plan_apex, plan_apex_speed, predicted_apex_state
from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight
from frankctl.control.reference import R_TAU_TO


# The per-hop planning calls release the GIL (nogil), as the tick loop does: a writer thread
# runs meanwhile.
@njit(cache=True, nogil=True)
def plan_for_theta(est, ref, cg, p, th_td, h_cmd, dLa_guess, slope_guess, want_speed):
    """Stance plan for touch-down angle th_td from the flight estimate in est.

    Sets est's commanded touch-down angle. Returns (dLa, status, slope, t_flight, xdot_apex),
    xdot_apex being the model's apex speed after that stance when ``want_speed`` (else NaN).
    """
    est[E_THTD_CMD] = th_td
    Xf = pack(est, FLIGHT)
    ground_guess = est[E_FOOTY]
    Xf_td, t_fl, ok = predict_flight(Xf, th_td, cg[CG_LA_FLIGHT], ground_guess, STOP_TOUCHDOWN, 2.5e-3, 3.0, cg, p)
    if not ok:
        return dLa_guess, PLAN_NO_TOUCHDOWN, slope_guess, t_fl, np.nan
    Xs = np.empty(6)
    foot_x = touchdown_map(Xf_td, p, Xs)
    _, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], cg, p)
    dLa, status, slope, xd_plan = plan_apex_speed(ref, Xs, foot_x, ground_guess, h_cmd, dLa_guess, slope_guess,
                                                  Ldd, Lddd, cg, p)
    xd_apex = np.nan
    if want_speed and ref[R_TAU_TO] == ref[R_TAU_TO]:
        # model_exact predicted it for the chosen plan already (the same ref, the same call)
        xd_apex = xd_plan if xd_plan == xd_plan else predicted_apex_state(ref, Xs, foot_x, ground_guess,
                                                                          ref[R_TAU_TO], cg, p)[1]
    return dLa, status, slope, t_fl, xd_apex


SPEED_TOL = 2e-4  # [m/s] of predicted apex speed (0.05 % of FRANK's 0.42 m/s)
SPEED_ITER = 6
SPEED_STEP = 0.02  # [rad] first secant step when no slope is known


@njit(cache=True, nogil=True)
def plan_at_takeoff_speed(est, ref, cg, p, h_cmd, xdot_cmd, th_guess, dLa_guess, slope_guess, vslope_guess):
    """Model-based touch-down law: the angle whose planned stance ends at apex speed xdot_cmd.

    One step ahead: for a candidate theta_TD the flight to touch-down is predicted, the apex
    plan made for h_cmd, and the apex speed after that stance predicted by the same model
    (planning.apex.predicted_apex_state); a secant iteration on theta_TD, started at th_guess
    (eq. 6 plus the last hop's offset from it is a good one) with the last hop's speed slope
    ``vslope_guess`` [m/s per rad] (0: unknown), drives that speed to xdot_cmd; warm-started, two
    or three plans usually do, which matters on the robot, where this runs on a control tick.
    Speed and height couple through the stance, so each candidate carries its own height plan;
    the best one stays in ``ref``. Returns (theta_td, dLa, status, slope, t_flight, xdot_pred,
    vslope).
    """
    lo, hi = cg[CG_TH_MIN], cg[CG_TH_MAX]
    th0 = min(max(th_guess, lo), hi)
    dLa, status, slope, t_fl, v0 = plan_for_theta(est, ref, cg, p, th0, h_cmd, dLa_guess, slope_guess, True)
    if v0 != v0:
        return th0, dLa, status, slope, t_fl, v0, vslope_guess
    f0 = v0 - xdot_cmd
    if vslope_guess != 0.0:
        th1 = min(max(th0 - f0 / vslope_guess, lo), hi)
    else:
        th1 = min(max(th0 + (SPEED_STEP if f0 < 0.0 else -SPEED_STEP), lo), hi)
    vslope = vslope_guess
    th_best, f_best, th_last = th0, f0, th0
    for _ in range(SPEED_ITER):
        if abs(f_best) < SPEED_TOL or th1 == th0:
            break
        dLa, status, slope, t_fl, v1 = plan_for_theta(est, ref, cg, p, th1, h_cmd, dLa, slope, True)
        th_last = th1
        if v1 != v1:
            break
        f1 = v1 - xdot_cmd
        if abs(f1) < abs(f_best):
            th_best, f_best = th1, f1
        if f1 == f0:
            break
        vslope = (f1 - f0) / (th1 - th0)
        th2 = th1 - f1 / vslope
        th0, f0 = th1, f1
        th1 = min(max(th2, lo), hi)
    if th_best != th_last:  # leave the best candidate's plan in ref
        dLa, status, slope, t_fl, v_best = plan_for_theta(est, ref, cg, p, th_best, h_cmd, dLa, slope, True)
        f_best = v_best - xdot_cmd
    return th_best, dLa, status, slope, t_fl, f_best + xdot_cmd, vslope


@njit(cache=True, nogil=True)
def plan_at_touchdown(est, ref, cg, p, h_cmd, dLa_guess, slope_guess):
    """Re-plan from the estimated state at the detected touch-down; the reference starts now."""
    est[E_TTD] = est[E_T]
    Xs = pack(est, STANCE)
    _, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], cg, p)
    return plan_apex(ref, Xs, est[E_FOOTX], est[E_FOOTY], h_cmd, dLa_guess, slope_guess, Ldd, Lddd, cg, p)
