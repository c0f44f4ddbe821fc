"""The per-hop planning calls of Fig. 3, on the controller's arrays (pure, compiled).

``plan_at_takeoff`` runs in flight: eq. 6 for the coming touch-down angle, flight prediction to
the touch-down (ground assumed at the last foothold's estimated height, since the controller is
not told the ground), and the stance plan from the predicted touch-down state.
``plan_at_touchdown`` re-plans from the measured touch-down state, warm-started by the first plan;
this is how early or late touch-downs on uneven ground are absorbed.
"""
import numpy as np
from numba import njit

from frankctl.control.layout import (CG_K_RAIBERT, CG_LA_FLIGHT, CG_TH_MAX, CG_TH_MIN, CG_THETA0,
                                     CG_XDOT_R, E_FOOTX, E_FOOTY, E_T, E_THTD_CMD, E_TTD, E_XD)
from frankctl.control.pfl import pfl_terms
from frankctl.control.touchdown import theta_td_raibert
from frankctl.estimation import pack
from frankctl.model.hybrid import FLIGHT, STANCE, touchdown_map
from frankctl.planning.apex import plan_apex
from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight


@njit(cache=True)
def plan_at_takeoff(est, ref, cg, p, h_cmd, dLa_guess, slope_guess):
    """Returns (theta_td_cmd, dLa, status, slope, predicted flight time to touch-down)."""
    th_td = theta_td_raibert(cg[CG_THETA0], cg[CG_K_RAIBERT], cg[CG_XDOT_R], est[E_XD], cg[CG_TH_MIN], cg[CG_TH_MAX])
    est[E_THTD_CMD] = th_td
    Xf = pack(est, FLIGHT)
    ground_guess = est[E_FOOTY]
    Xf_td, t_fl, ok = predict_flight(Xf, th_td, cg[CG_LA_FLIGHT], ground_guess, STOP_TOUCHDOWN, 2.5e-3, 3.0, cg, p)
    if not ok:
        return th_td, dLa_guess, 3, slope_guess, t_fl
    Xs = np.empty(6)
    foot_x = touchdown_map(Xf_td, p, Xs)
    _, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], cg, p)
    dLa, status, slope = plan_apex(ref, Xs, foot_x, ground_guess, h_cmd, dLa_guess, slope_guess, Ldd, Lddd, cg, p)
    return th_td, dLa, status, slope, t_fl


@njit(cache=True)
def plan_at_touchdown(est, ref, cg, p, h_cmd, dLa_guess, slope_guess):
    """Re-plan from the estimated state at the detected touch-down; the reference starts now."""
    est[E_TTD] = est[E_T]
    Xs = pack(est, STANCE)
    _, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], cg, p)
    return plan_apex(ref, Xs, est[E_FOOTX], est[E_FOOTY], h_cmd, dLa_guess, slope_guess, Ldd, Lddd, cg, p)
