"""Apex-height planning (paper Sec. IV, Fig. 3), pure and compiled.

Given a (predicted or measured) touch-down state, choose the actuator thrust dLa of a
piecewise-linear profile (hold La, then at maximum SEA speed move by dLa, centred on the
compression bottom where the spring force, hence the injected work, is largest) so that the
coming flight reaches the commanded apex. Two ways to pick the take-off state:

- ``symmetry`` (frankctl's derivation, not the paper's formula): eq. 7's assumptions
  (theta_TO = -theta_TD, thetad_TO = thetad_TD) put into the exact take-off kinematics
  (ydot_TO = v_r cos theta_TO - L0 thetad_TO sin theta_TO) and the boom's effective gravity of
  hip plus leg; dLa is bisected for the take-off leg speed it gives.
- ``paper_eq7``: the paper's take-off leg speed exactly as printed (Sec. IV),
  m_s/(m_l+m_s)*Ld_TO = sqrt(2g(h_des - L0)) - L0*thetad_TO*m_l/(2(m_l+m_s)), with eq. 7's
  thetad_TO = thetad_TD (theta_TO = -theta_TD does not enter it): Table I masses, plain g, no
  boom, no cos(theta) in the take-off height. dLa is bisected for it as for ``symmetry``.
- ``paper_eq7_plus``: the same formula with the opposite sign of its thetad term
  (+ L0*thetad_TO*m_l/(2(m_l+m_s))): the sign that makes the offset command "a slightly higher"
  Ld_TO for thetad_TD > 0, as the paper's text says; frankctl's reading, not the print.
- ``model_exact``: theta_TO and thetad_TO come from integrating the theta equation along the
  planned L(t), then the flight is integrated to the apex under the flight servos; dLa is
  root-found on the predicted apex height itself.
"""
import math

import numpy as np
from numba import njit

from frankctl.layout import (CG_ENERGY_MODE, CG_K_RAIBERT, CG_LA_FLIGHT, CG_LA_MAX,
                                     CG_LA_ACCEL, CG_LA_MIN, CG_LA_SPEED, CG_T_BLEND, CG_TH_MAX, CG_TH_MIN,
                                     CG_THETA0, CG_XDOT_R, ENERGY_MODEL_EXACT,
                                     ENERGY_PAPER_EQ7, ENERGY_PAPER_EQ7_PLUS)
from frankctl.control.touchdown import theta_td_raibert
from frankctl.model import _equations as eq
from frankctl.model.hybrid import takeoff_map
from frankctl.params import P_L0, P_M_h, P_W_h, P_c_main, P_g, P_m_l, P_m_s
from frankctl.planning.flight import STOP_APEX, predict_flight
from frankctl.control.reference import (R_LD_TO, R_TAU_TO, move_duration, ref_add_move, ref_bottom_time,
                                         ref_closed_form, ref_eval, ref_find_takeoff, ref_init,
                                         ref_La, ref_set_blend, ref_start)

# steps.csv's plan_status (docs/run-format.md): 3 is the flight's, set by the callers that
# predict the flight to the touch-down (planning/hop.py, the step planners)
PLAN_OK, PLAN_CLAMPED, PLAN_NO_TAKEOFF, PLAN_NO_TOUCHDOWN = 0, 1, 2, 3
THRUST_DURATION_MAX = 0.15  # [s] the ramp must fit inside a stance
LA_SPRING_MARGIN = 2e-3  # [m] main-spring compression kept at take-off


@njit(cache=True)
def add_move(ref, dLa, t_at, v_max, a_max, centred):
    """Append an actuator move by dLa [m] (reference.ref_add_move) starting at t_at, or centred
    on t_at when ``centred`` (clipped to start >= 0); returns its end time [s]."""
    t1 = max(0.0, t_at - 0.5 * move_duration(dLa, v_max, a_max)) if centred else t_at
    return ref_add_move(ref, t1, dLa, v_max, a_max)[0]


@njit(cache=True)
def build_ref(ref, Xs_td, dLa, Ldd_td, Lddd_td, cg, p):
    """Reference for a thrust dLa [m] from the touch-down state; returns planned tau_TO (NaN if none)."""
    ref_init(ref, p)
    L_td, La_td, Ld_td = Xs_td[1], Xs_td[2], Xs_td[4]
    ref_start(ref, L_td, Ld_td, La_td)
    add_move(ref, dLa, ref_bottom_time(ref), cg[CG_LA_SPEED], cg[CG_LA_ACCEL], True)
    tau_to = ref_find_takeoff(ref, p[P_L0], 0.0, 1.0)
    _, _, Ldd0, Lddd0, _ = ref_closed_form(ref, 0.0)
    # the blend must be over well before take-off, where the plan's take-off state is read
    T_blend = cg[CG_T_BLEND] if tau_to != tau_to else min(cg[CG_T_BLEND], 0.6 * tau_to)
    ref_set_blend(ref, T_blend, 0.0, 0.0, Ldd_td - Ldd0, Lddd_td - Lddd0)
    ref[R_TAU_TO] = tau_to
    ref[R_LD_TO] = ref_closed_form(ref, tau_to)[1] if tau_to == tau_to else np.nan
    return tau_to


@njit(cache=True)
def theta_along_ref(ref, th0, thd0, tau_end, h, p):
    """Integrate the stance theta equation along the planned L(t) (u_hip = 0); (theta, thetad)."""
    th, thd = th0, thd0
    t = 0.0
    L2, Ld2, _, _, _ = ref_eval(ref, t)
    while t < tau_end - 1e-12:
        dt = min(h, tau_end - t)
        L1, Ld1 = L2, Ld2  # the last step's end: the same tau, so the same values
        Lm, Ldm, _, _, _ = ref_eval(ref, t + 0.5 * dt)
        L2, Ld2, _, _, _ = ref_eval(ref, t + dt)
        a1 = eq.stance_accel(th, L1, 0.0, thd, Ld1, 0.0, 0.0, 0.0, p)[0]
        th2, thd2 = th + 0.5 * dt * thd, thd + 0.5 * dt * a1
        a2 = eq.stance_accel(th2, Lm, 0.0, thd2, Ldm, 0.0, 0.0, 0.0, p)[0]
        th3, thd3 = th + 0.5 * dt * thd2, thd + 0.5 * dt * a2
        a3 = eq.stance_accel(th3, Lm, 0.0, thd3, Ldm, 0.0, 0.0, 0.0, p)[0]
        th4, thd4 = th + dt * thd3, thd + dt * a3
        a4 = eq.stance_accel(th4, L2, 0.0, thd4, Ld2, 0.0, 0.0, 0.0, p)[0]
        th += dt / 6.0 * (thd + 2 * thd2 + 2 * thd3 + thd4)
        thd += dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        t += dt
    return th, thd


@njit(cache=True)
def ld_to_symmetry(h_cmd, theta_td, thetad_td, foot_y, p):
    """Take-off leg speed for apex h_cmd under eq. 7 (theta_TO = -theta_TD, thetad_TO = thetad_TD)."""
    L0, M_h, m_l = p[P_L0], p[P_M_h], p[P_m_l]
    g_eff = (p[P_W_h] + m_l * p[P_g]) / (M_h + m_l)
    th_to = -theta_td
    y_to = foot_y + L0 * math.cos(th_to)
    yd = math.sqrt(2.0 * g_eff * max(h_cmd - y_to, 0.0))
    v_r = (yd + L0 * thetad_td * math.sin(th_to)) / math.cos(th_to)
    return v_r * (M_h + m_l) / M_h


@njit(cache=True)
def ld_to_paper_eq7(h_cmd, thetad_td, foot_y, p):
    """Take-off leg speed [m/s] for apex h_cmd [m] by the paper's formula as printed (Sec. IV).

    m_s/(m_l+m_s)*Ld_TO = sqrt(2*g*(h_des - L0)) - L0*thetad_TO*m_l/(2*(m_l+m_s)) with
    thetad_TO = thetad_TD [rad/s] (eq. 7); h_des is the apex above the touch-down ground foot_y.
    Unlike ld_to_symmetry this is not the small-angle form of anything: its thetad term stays at
    theta = 0, and it ignores the boom's share of the hip's mass and weight.
    """
    return ld_to_paper_eq7_signed(h_cmd, thetad_td, foot_y, -1.0, p)


@njit(cache=True)
def ld_to_paper_eq7_signed(h_cmd, thetad_td, foot_y, sign, p):
    """ld_to_paper_eq7 with the thetad term's sign as an argument: -1.0 is the print, +1.0 the
    sign under which the offset raises Ld_TO for thetad_TD > 0 (the text's "slightly higher")."""
    L0, m_s, m_l = p[P_L0], p[P_m_s], p[P_m_l]
    h_des = h_cmd - foot_y
    rhs = math.sqrt(2.0 * p[P_g] * max(h_des - L0, 0.0)) + sign * L0 * thetad_td * m_l / (2.0 * (m_l + m_s))
    return rhs * (m_l + m_s) / m_s


@njit(cache=True)
def predicted_apex_state(ref, Xs_td, foot_x, foot_y, tau_to, cg, p):
    """Model-exact apex height [m], apex forward speed [m/s] and take-off (theta, thetad)."""
    th_to, thd_to = theta_along_ref(ref, Xs_td[0], Xs_td[3], tau_to, 4e-3, p)
    Xs_to = np.empty(6)
    Xs_to[0], Xs_to[1], Xs_to[2] = th_to, p[P_L0], ref_La(ref, tau_to)
    Xs_to[3], Xs_to[4], Xs_to[5] = thd_to, ref[R_LD_TO], 0.0
    Xf = np.empty(8)
    takeoff_map(Xs_to, foot_x, foot_y, p, Xf)
    th_next = theta_td_raibert(cg[CG_THETA0], cg[CG_K_RAIBERT], cg[CG_XDOT_R], Xf[4], cg[CG_TH_MIN], cg[CG_TH_MAX])
    Xa, _, ok = predict_flight(Xf, th_next, cg[CG_LA_FLIGHT], -1e9, STOP_APEX, 2.5e-3, 2.0, cg, p)
    if not ok:
        return Xf[1], Xf[4], th_to, thd_to
    return Xa[1], Xa[4], th_to, thd_to


@njit(cache=True)
def _objective(ref, Xs_td, foot_x, foot_y, dLa, h_cmd, ld_target, Ldd_td, Lddd_td, cg, p):
    """(objective, apex speed [m/s]) of thrust dLa; the speed is what model_exact predicts on the
    way (NaN in the other modes), kept so the model touch-down law need not predict it again."""
    tau_to = build_ref(ref, Xs_td, dLa, Ldd_td, Lddd_td, cg, p)
    if tau_to != tau_to:
        return -1e3, np.nan  # never takes off: far too little energy
    if int(cg[CG_ENERGY_MODE]) == ENERGY_MODEL_EXACT:
        y_apex, xd_apex, _, _ = predicted_apex_state(ref, Xs_td, foot_x, foot_y, tau_to, cg, p)
        return y_apex - h_cmd, xd_apex
    return ref[R_LD_TO] - ld_target, np.nan


@njit(cache=True)
def plan_apex(ref, Xs_td, foot_x, foot_y, h_cmd, dLa_guess, slope_guess, Ldd_td, Lddd_td, cg, p):
    """Fill ``ref`` for the stance starting at Xs_td; returns (dLa, status, slope).

    The objective is smooth and increasing in dLa, so a secant iteration started at dLa_guess
    with the slope of the previous plan usually converges in two or three evaluations; if it
    does not (or leaves the SEA's travel and speed limits), the root is bracketed and found by
    the Illinois variant of regula falsi. ``slope`` (objective per metre of dLa) seeds the next plan.
    """
    dLa, status, slope, _ = plan_apex_speed(ref, Xs_td, foot_x, foot_y, h_cmd, dLa_guess, slope_guess,
                                            Ldd_td, Lddd_td, cg, p)
    return dLa, status, slope


@njit(cache=True)
def plan_apex_speed(ref, Xs_td, foot_x, foot_y, h_cmd, dLa_guess, slope_guess, Ldd_td, Lddd_td, cg, p):
    """plan_apex, also returning the plan's predicted apex speed [m/s] where model_exact computed
    it (NaN in the other modes): (dLa, status, slope, xdot_apex)."""
    La_td = Xs_td[2]
    span = cg[CG_LA_SPEED] * THRUST_DURATION_MAX  # a move must fit well inside a stance
    # The main spring only pushes: an actuator below -c_main at take-off would pull the foot
    # off the ground before the leg reaches its stop, which the stance model cannot represent.
    lo = max(max(cg[CG_LA_MIN], LA_SPRING_MARGIN - p[P_c_main]) - La_td, -span)
    hi = min(cg[CG_LA_MAX] - La_td, span)
    mode = int(cg[CG_ENERGY_MODE])
    if mode == ENERGY_PAPER_EQ7:
        ld_target = ld_to_paper_eq7(h_cmd, Xs_td[3], foot_y, p)
    elif mode == ENERGY_PAPER_EQ7_PLUS:
        ld_target = ld_to_paper_eq7_signed(h_cmd, Xs_td[3], foot_y, 1.0, p)
    else:
        ld_target = ld_to_symmetry(h_cmd, Xs_td[0], Xs_td[3], foot_y, p)
    tol = 1e-8  # 10 nm of apex, or 10 um/s of take-off speed

    x0 = min(max(dLa_guess, lo), hi)
    f0, v0 = _objective(ref, Xs_td, foot_x, foot_y, x0, h_cmd, ld_target, Ldd_td, Lddd_td, cg, p)
    built = x0  # the thrust whose reference ref holds (each objective call builds one)
    x1 = x0 - f0 / slope_guess if slope_guess > 0.0 else x0 + 2e-3
    x1 = min(max(x1, lo), hi)
    slope = slope_guess
    for _ in range(6):
        if abs(f0) < tol or x1 == x0:
            break
        f1, v1 = _objective(ref, Xs_td, foot_x, foot_y, x1, h_cmd, ld_target, Ldd_td, Lddd_td, cg, p)
        built = x1
        if f1 != f1 or f1 == f0:
            break
        slope = (f1 - f0) / (x1 - x0)
        x0, f0, v0 = x1, f1, v1
        if slope <= 0.0:
            break
        x1 = min(max(x1 - f1 / slope, lo), hi)
    if abs(f0) < tol:
        if built != x0:
            build_ref(ref, Xs_td, x0, Ldd_td, Lddd_td, cg, p)
        return x0, PLAN_OK, slope, v0

    a = min(max(dLa_guess - 2e-3, lo), hi)
    b = min(max(dLa_guess + 2e-3, lo), hi)
    fa, va = _objective(ref, Xs_td, foot_x, foot_y, a, h_cmd, ld_target, Ldd_td, Lddd_td, cg, p)
    fb, vb = _objective(ref, Xs_td, foot_x, foot_y, b, h_cmd, ld_target, Ldd_td, Lddd_td, cg, p)
    # widen the bracket geometrically towards the side that holds the root
    step = 4e-3
    while fa > 0.0 and a > lo:
        a = max(a - step, lo)
        step *= 2.0
        fa, va = _objective(ref, Xs_td, foot_x, foot_y, a, h_cmd, ld_target, Ldd_td, Lddd_td, cg, p)
    step = 4e-3
    while fb < 0.0 and b < hi:
        b = min(b + step, hi)
        step *= 2.0
        fb, vb = _objective(ref, Xs_td, foot_x, foot_y, b, h_cmd, ld_target, Ldd_td, Lddd_td, cg, p)
    status = PLAN_OK
    if fa > 0.0:
        x, vx = a, va
        status = PLAN_CLAMPED
    elif fb < 0.0:
        x, vx = b, vb
        status = PLAN_CLAMPED
    else:
        if b > a:
            slope = (fb - fa) / (b - a)
        side = 0
        x, vx = b, vb
        for _ in range(60):
            x = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            fx, vx = _objective(ref, Xs_td, foot_x, foot_y, x, h_cmd, ld_target, Ldd_td, Lddd_td, cg, p)
            if abs(fx) < tol or b - a < 1e-10:
                break
            if fx < 0.0:
                a, fa = x, fx
                if side == -1:
                    fb *= 0.5
                side = -1
            else:
                b, fb = x, fx
                if side == 1:
                    fa *= 0.5
                side = 1
    tau_to = build_ref(ref, Xs_td, x, Ldd_td, Lddd_td, cg, p)
    if tau_to != tau_to:
        status = PLAN_NO_TAKEOFF
    return x, status, slope, vx
