"""Reachable apex set and step lengths of one stance on an (L_a0, t_s) grid (paper Sec. V.B ii-iii).

Every grid point is one actuator policy; its outcome comes from the closed-form stance
(``slip.py``) and a closed-form flight back-solve:

- the hip servo in flight is a linear second-order system (PD plus hip friction, leg inertia
  as seen from the boom-locked body), so the leg angle at any flight time is closed form;
- the centre of mass of body and leg is exactly ballistic under the effective gravity
  (W_h + m_l*g)/(M_h + m_l) (the boom only scales the hip's mass and weight), and the foot
  is a fixed offset from it along the leg: the next foothold is where the foot, at the servo's
  angle, meets the ground (assumed at the current foothold's height: the controller does not
  know the ground). Against the flight integrated under the same continuous servos it agrees
  to 40 nm; the controller's hold of the servo currents over its 1 ms tick moves the foothold
  by up to 0.3 mm, in the shortest flights only (docs/slip.md, "Flight back-solve").

The grid is (L_a0, sigma), sigma in [-1, 1]: t_s = t_end1 + (1 - |sigma|)*(t_pass - t_end1), the
thrust heading for the upper travel limit when sigma > 0 and for the lower one when sigma < 0.
t_end1 is when the first move ends and t_pass the take-off time without a thrust, so sigma = 0
is "no thrust" from either side, the map is continuous, every grid point is a distinct profile
and the bounds are a box for Nelder-Mead. The lower limit is where the main spring would stop
pushing at take-off (the stance model has the foot on the ground until L = L0).
"""
import math

import numpy as np
from numba import njit

from frankctl.layout import (CG_HIP_KD, CG_HIP_KP, CG_K_RAIBERT, CG_LA_ACCEL, CG_LA_FLIGHT, CG_LA_MAX,
                                     CG_LA_MIN, CG_LA_SPEED, CG_TH_MAX, CG_TH_MIN, CG_THETA0,
                                     CG_LAND_DY, CG_UMAX, CG_XDOT_R)
from frankctl.control.touchdown import theta_td_raibert
from frankctl.model.hybrid import foot_offset_x, takeoff_map
from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight
from frankctl.params import (P_boom_geo, P_J_l, P_K_t, P_L0, P_M_h, P_N, P_W_h, P_b3, P_c_main, P_d_l, P_g,
                             P_k, P_m_l)
from frankctl.planning.apex import LA_SPRING_MARGIN
from frankctl.control.reference import R_LEN
from frankctl.control.reference import move_duration
from frankctl.planning.slip import (HS_LEN, HS_TS, NO_REFCOUNT, PF_LEN, REFCOUNT, SLIP_NODES, SLIP_ORDER,
                                    SLIP_T_SUB, STANCE_NO_ROOM, STANCE_OK, WK_USER, new_workspace, slip_prefix,
                                    slip_profile, slip_stance, slip_stance_prefixed, slip_takeoff)

# Row layout of a grid evaluation (SI units, radians).
(RG_LA0, RG_SIGMA, RG_TS, RG_LA_LIMIT, RG_TAU_TO, RG_TH_TO, RG_THD_TO, RG_LD_TO, RG_XD_TO,
 RG_TH_NEXT, RG_T_FLIGHT, RG_X_FOOT, RG_S, RG_Y_APEX, RG_XD_APEX, RG_OK) = range(16)
RG_LEN = 16
# RG_OK: > 0 valid; otherwise why not
PT_OK, PT_NO_TAKEOFF, PT_NO_ROOM, PT_NO_FLIGHT = 1.0, 0.0, -1.0, -2.0

SIGMA_MIN, SIGMA_MAX = -1.0, 1.0   # thrust down ... none (0) ... thrust up

TAKEOFF_PERIODS = 1.0      # take-off searched within one spring period 2*pi/w after touch-down
NO_TAKEOFF_PERIODS = 0.75  # thrust window when the leg would not take off without one


@njit(**NO_REFCOUNT)
def _servo_response(e0, ed0, t, alpha, w0sq):
    """e(t), e'(t) of e'' + 2*alpha*e' + w0sq*e = 0 from (e0, ed0); any damping ratio."""
    wd2 = w0sq - alpha * alpha
    if wd2 > 1e-9:
        wd = math.sqrt(wd2)
        C = math.cos(wd * t)
        S = math.sin(wd * t) / wd
    elif wd2 < -1e-9:
        wd = math.sqrt(-wd2)
        C = math.cosh(wd * t)
        S = math.sinh(wd * t) / wd
    else:  # critically damped
        C = 1.0
        S = t
    ex = math.exp(-alpha * t)
    return ex * (e0 * C + (ed0 + alpha * e0) * S), ex * (ed0 * C - (alpha * ed0 + w0sq * e0) * S)


@njit(**NO_REFCOUNT)
def flight_servo_constants(theta_cmd, cg, p):
    """(theta_eq [rad], alpha [1/s], w0^2 [1/s^2]) of the flight hip servo linearised about theta_cmd."""
    M, m_l, L0, d_l = p[P_M_h], p[P_m_l], p[P_L0], p[P_d_l]
    J_eff = p[P_J_l] + M * m_l / (M + m_l) * (L0 - d_l) ** 2
    NK = p[P_N] * p[P_K_t]
    # the boom's extra weight at the hip tilts the leg: a small negative stiffness
    G = (L0 - d_l) * m_l * (p[P_W_h] - M * p[P_g]) / (M + m_l)
    k_th = NK * cg[CG_HIP_KP] - G
    c_th = NK * cg[CG_HIP_KD] + p[P_b3]
    return NK * cg[CG_HIP_KP] * theta_cmd / k_th, 0.5 * c_th / J_eff, k_th / J_eff


@njit(**NO_REFCOUNT)
def flight_backsolve(Xf, ground_y, theta_next, cg, p):
    """Closed-form flight from the take-off flight state Xf to the next foot strike.

    Returns (x_foot_next [m], t_flight [s], y_apex [m], xd_apex [m/s], ok). The apex is the
    hip's at the centre of mass's apex (they differ by the leg's swing, micrometres).
    """
    M, m_l, L0, d_l = p[P_M_h], p[P_m_l], p[P_L0], p[P_d_l]
    Mt = M + m_l
    g_eff = (p[P_W_h] + m_l * p[P_g]) / Mt
    c_off = m_l * (L0 - d_l) / Mt          # hip minus centre of mass, along the leg
    th0, thd0 = Xf[2], Xf[6]
    s0, c0 = math.sin(th0), math.cos(th0)
    xc, yc = Xf[0] - c_off * s0, Xf[1] - c_off * c0
    xdc, ydc = Xf[4] - c_off * thd0 * c0, Xf[5] + c_off * thd0 * s0
    th_eq, alpha, w0sq = flight_servo_constants(theta_next, cg, p)
    if ydc <= 0.0:
        return np.nan, np.nan, np.nan, np.nan, False
    ell = L0 - c_off
    # foot strike: y_c(t) = ground + ell*cos(theta(t)); start from the settled-leg root
    h = yc - ground_y - ell * math.cos(theta_next)
    disc = ydc * ydc + 2.0 * g_eff * h
    if disc <= 0.0:
        return np.nan, np.nan, np.nan, np.nan, False
    t = (ydc + math.sqrt(disc)) / g_eff
    for _ in range(8):
        e, ed = _servo_response(th0 - th_eq, thd0, t, alpha, w0sq)
        th, thd = th_eq + e, ed
        f = yc + (ydc - 0.5 * g_eff * t) * t - ground_y - ell * math.cos(th)
        fd = ydc - g_eff * t + ell * math.sin(th) * thd
        if fd >= 0.0:
            break
        dt = f / fd
        t -= dt
        if abs(dt) < 1e-12:
            break
    e, ed = _servo_response(th0 - th_eq, thd0, t, alpha, w0sq)
    th = th_eq + e
    x_foot = xc + xdc * t - ell * math.sin(th)
    t_a = ydc / g_eff
    e, ed = _servo_response(th0 - th_eq, thd0, t_a, alpha, w0sq)
    th_a = th_eq + e
    y_apex = yc + 0.5 * ydc * t_a + c_off * math.cos(th_a)
    xd_apex = xdc + c_off * math.cos(th_a) * ed
    return x_foot, t, y_apex, xd_apex, True


@njit(**NO_REFCOUNT)
def la0_bounds(La_td, cg, p):
    """Search range of L_a0 [m]: the main spring must still push at take-off, and the first move
    must end by the passive compression bottom (a quarter spring period), after which it is a thrust.
    """
    w = math.sqrt(p[P_k] / p[P_M_h])
    lo = max(cg[CG_LA_MIN], LA_SPRING_MARGIN - p[P_c_main])
    hi = min(cg[CG_LA_MAX], La_td + cg[CG_LA_SPEED] * 0.5 * math.pi / w)
    return lo, max(hi, lo)


@njit(cache=True)
def thrust_window(ref, Xs_td, L_a0, cg, p):
    """(t_end1, t_pass) [s]: end of the first move and take-off time with no thrust (or a cap)."""
    v, a = cg[CG_LA_SPEED], cg[CG_LA_ACCEL]
    t1 = move_duration(L_a0 - Xs_td[2], v, a)
    w = math.sqrt(p[P_k] / p[P_M_h])
    slip_profile(ref, Xs_td[1], Xs_td[4], Xs_td[2], L_a0, 0.0, v, a, L_a0, p)
    t_pass = slip_takeoff(ref, p[P_L0], TAKEOFF_PERIODS * 2.0 * math.pi / w)
    if t_pass != t_pass:
        t_pass = NO_TAKEOFF_PERIODS * 2.0 * math.pi / w
    return t1, max(t_pass, t1)


@njit(cache=True)
def policy_outcome(ref, wk, Xs_td, foot_x, foot_y, L_a0, sigma, t1, t_pass, cg, p,
                   order, t_sub, n_nodes, row):
    """Outcome of the policy (L_a0 [m], sigma [-]) into ``row`` (RG_* layout); returns ok.

    (t1, t_pass) come from ``thrust_window`` for this L_a0.
    ``ref`` is left holding the policy's profile.
    """
    v, a = cg[CG_LA_SPEED], cg[CG_LA_ACCEL]
    w = math.sqrt(p[P_k] / p[P_M_h])
    t_s, La_limit = _policy_start(Xs_td, L_a0, sigma, t1, t_pass, cg, p, row)
    stance = slip_stance(ref, Xs_td[1], Xs_td[4], Xs_td[2], Xs_td[0], Xs_td[3], L_a0, t_s, v, a, La_limit,
                         TAKEOFF_PERIODS * 2.0 * math.pi / w, order, t_sub, n_nodes, p, wk)
    return _policy_flight(stance, wk, foot_x, foot_y, cg, p, row)


@njit(**NO_REFCOUNT)
def policy_outcome_prefixed(pre, hold, ref, wk, Xs_td, foot_x, foot_y, L_a0, sigma, t1, t_pass, cg, p,
                            order, t_sub, n_nodes, row):
    """``policy_outcome`` with the stance from the prefix ``pre`` of L_a0 (``stance_prefix``) and
    the held state ``hold`` (``slip.slip_stance_prefixed``): the same row, bit for bit, without
    repeating the first move, nor the hold the policy of the opposite sigma shares.
    """
    t_s, La_limit = _policy_start(Xs_td, L_a0, sigma, t1, t_pass, cg, p, row)
    stance = slip_stance_prefixed(pre, ref, hold, Xs_td[0], Xs_td[3], L_a0, t_s, cg[CG_LA_SPEED],
                                  cg[CG_LA_ACCEL], La_limit, order, t_sub, n_nodes, p, wk)
    return _policy_flight(stance, wk, foot_x, foot_y, cg, p, row)


@njit(cache=True)
def stance_prefix(pre, wk, Xs_td, L_a0, cg, p, order, t_sub, n_nodes):
    """The stance prefix (slip.py, PF_* layout) shared by every sigma of L_a0 [m] into ``pre``."""
    w = math.sqrt(p[P_k] / p[P_M_h])
    slip_prefix(pre, Xs_td[1], Xs_td[4], Xs_td[2], Xs_td[0], Xs_td[3], L_a0, cg[CG_LA_SPEED], cg[CG_LA_ACCEL],
                TAKEOFF_PERIODS * 2.0 * math.pi / w, order, t_sub, n_nodes, p, wk)


@njit(**NO_REFCOUNT)
def _policy_start(Xs_td, L_a0, sigma, t1, t_pass, cg, p, row):
    """(t_s [s], La_limit [m]) of the policy, written into a fresh ``row`` marked as no take-off."""
    t_s = t1 + (1.0 - abs(sigma)) * (t_pass - t1)
    La_limit = cg[CG_LA_MAX] if sigma >= 0.0 else la0_bounds(Xs_td[2], cg, p)[0]
    row[:] = np.nan
    row[RG_LA0], row[RG_SIGMA], row[RG_TS], row[RG_LA_LIMIT] = L_a0, sigma, t_s, La_limit
    row[RG_OK] = PT_NO_TAKEOFF
    return t_s, La_limit


@njit(**REFCOUNT)  # calls into hybrid.py
def _takeoff_map(Xs, foot_x, foot_y, p, Xf):
    takeoff_map(Xs, foot_x, foot_y, p, Xf)


@njit(**REFCOUNT)  # calls into flight.py, which allocates
def _flight_geometric(Xf, foot_y, theta_next, cg, p):
    """(x_foot_next [m], t_flight [s], ok) of the flight integrated with the boom as it is.

    flight_backsolve's ballistic flight keeps x speed constant and the foot L0*sin(theta) ahead;
    on the boom's sphere the yaw's momentum M_h*cos(psi)^2*xd is what is kept and the foot sits
    L0*sin(theta)/cos(psi) ahead: from the same take-off, 1.36 mm further at FRANK's step length
    (docs/mujoco.md). No closed form here, so robot.boom_model: geometric integrates it."""
    # the landing's ground as flight_backsolve's: the take-off foothold's plus the planned change
    # (CG_LAND_DY, the foothold task's sighted planner; 0 elsewhere)
    Xtd, t, ok = predict_flight(Xf, theta_next, cg[CG_LA_FLIGHT], foot_y + cg[CG_LAND_DY], STOP_TOUCHDOWN,
                                2.5e-3, 3.0, cg, p)
    return Xtd[0] - foot_offset_x(Xtd[2], p[P_L0], Xtd[1], p), t, ok


@njit(**NO_REFCOUNT)
def _policy_flight(stance, wk, foot_x, foot_y, cg, p, row):
    """The rest of a policy's row from its ``slip_stance`` result: take-off, eq. 6 and flight."""
    tau, th, thd, Ld, La, _, status = stance
    if status != STANCE_OK:
        # a profile that needs more segments than the reference holds is outside the family
        row[RG_OK] = PT_NO_ROOM if status == STANCE_NO_ROOM else PT_NO_TAKEOFF
        return False
    row[RG_TAU_TO], row[RG_TH_TO], row[RG_THD_TO], row[RG_LD_TO] = tau, th, thd, Ld
    Xs_to = wk[WK_USER:WK_USER + 6]
    Xf = wk[WK_USER + 6:WK_USER + 14]
    Xs_to[0], Xs_to[1], Xs_to[2], Xs_to[3], Xs_to[4], Xs_to[5] = th, p[P_L0], La, thd, Ld, 0.0
    _takeoff_map(Xs_to, foot_x, foot_y, p, Xf)
    row[RG_XD_TO] = Xf[4]
    th_next = theta_td_raibert(cg[CG_THETA0], cg[CG_K_RAIBERT], cg[CG_XDOT_R], Xf[4],
                               cg[CG_TH_MIN], cg[CG_TH_MAX])
    row[RG_TH_NEXT] = th_next
    x_foot, t_fl, y_apex, xd_apex, ok = flight_backsolve(Xf, foot_y + cg[CG_LAND_DY], th_next, cg, p)
    if not ok:
        row[RG_OK] = PT_NO_FLIGHT
        return False
    if p[P_boom_geo] != 0.0:
        # the apex figures stay the closed form's: they only rank policies by their apex speed
        x_foot, t_fl, ok = _flight_geometric(Xf, foot_y, th_next, cg, p)
        if not ok:
            row[RG_OK] = PT_NO_FLIGHT
            return False
    row[RG_T_FLIGHT], row[RG_X_FOOT], row[RG_S] = t_fl, x_foot, x_foot - foot_x
    row[RG_Y_APEX], row[RG_XD_APEX] = y_apex, xd_apex
    row[RG_OK] = PT_OK
    return True


@njit(cache=True)
def reachable_grid(Xs_td, foot_x, foot_y, La0_lo, La0_hi, n_La, n_sigma, cg, p,
                   order, t_sub, n_nodes, out):
    """Evaluate the n_La x n_sigma policy grid from the touch-down state into ``out`` (RG_* rows).

    Rows are ordered L_a0-major: row i*n_sigma + j is (L_a0_i, sigma_j), L_a0 spaced evenly over
    [La0_lo, La0_hi] and sigma over [SIGMA_MIN, SIGMA_MAX]. Returns the number of valid points.
    """
    ref = np.zeros(R_LEN)
    wk = new_workspace()
    pre = np.zeros(PF_LEN)
    holds = np.empty((n_sigma, HS_LEN))
    n_ok = 0
    for i in range(n_La):
        L_a0 = La0_lo + (La0_hi - La0_lo) * (i / (n_La - 1) if n_La > 1 else 0.5)
        t1, t_pass = thrust_window(ref, Xs_td, L_a0, cg, p)
        # the first move is the same for every sigma of this L_a0: its stance once, here
        stance_prefix(pre, wk, Xs_td, L_a0, cg, p, order, t_sub, n_nodes)
        n_ok += _grid_row(pre, holds, ref, wk, Xs_td, foot_x, foot_y, L_a0, t1, t_pass, cg, p, order, t_sub,
                          n_nodes, n_sigma, out, i * n_sigma)
    return n_ok


@njit(**NO_REFCOUNT)
def _grid_row(pre, holds, ref, wk, Xs_td, foot_x, foot_y, L_a0, t1, t_pass, cg, p, order, t_sub, n_nodes,
              n_sigma, out, k0):
    """The sigma row of L_a0 into out[k0:k0 + n_sigma] from its prefix; returns the valid points."""
    n_ok = 0
    for j in range(n_sigma):
        # sigma and -sigma share the hold before their thrusts (when their t_s are the same bits)
        holds[j, HS_TS] = np.nan
    for j in range(n_sigma):
        sigma = SIGMA_MIN + (SIGMA_MAX - SIGMA_MIN) * (j / (n_sigma - 1) if n_sigma > 1 else 0.5)
        if policy_outcome_prefixed(pre, holds[min(j, n_sigma - 1 - j)], ref, wk, Xs_td, foot_x, foot_y,
                                   L_a0, sigma, t1, t_pass, cg, p, order, t_sub, n_nodes, out[k0 + j]):
            n_ok += 1
    return n_ok


@njit(cache=True)
def reachable_grid_default(Xs_td, foot_x, foot_y, La0_lo, La0_hi, n_La, n_sigma, cg, p, out):
    """``reachable_grid`` with the series settings chosen in docs/slip.md."""
    return reachable_grid(Xs_td, foot_x, foot_y, La0_lo, La0_hi, n_La, n_sigma, cg, p,
                          SLIP_ORDER, SLIP_T_SUB, SLIP_NODES, out)


@njit(cache=True)
def servo_saturates(Xf, theta_next, cg):
    """True if the flight hip servo starts saturated, where the linear flight model is off."""
    u = cg[CG_HIP_KP] * (theta_next - Xf[2]) - cg[CG_HIP_KD] * Xf[6]
    return abs(u) >= cg[CG_UMAX]


@njit(cache=True)
def evaluate_policy(Xs_td, foot_x, foot_y, L_a0, sigma, cg, p, order, t_sub, n_nodes, ref, wk, row):
    """One policy's outcome (RG_* row) from scratch: its thrust window, stance and flight."""
    t1, t_pass = thrust_window(ref, Xs_td, L_a0, cg, p)
    return policy_outcome(ref, wk, Xs_td, foot_x, foot_y, L_a0, sigma, t1, t_pass, cg, p,
                          order, t_sub, n_nodes, row)


def integrate_flight(Xf, theta_cmd, ground_y, cg, p, rtol=1e-10, atol=1e-12):
    """Numerical reference for ``flight_backsolve``: the flight under the controller's servos
    (continuous, unsaturated as well as saturated) by ``solve_ivp`` (DOP853) to the foot strike.

    Returns the foot's x [m] at the strike.
    """
    from scipy.integrate import solve_ivp

    from frankctl.control.servos import flight_currents
    from frankctl.model.hybrid import FLIGHT, flight_rhs
    from frankctl.model.integrate import GUARD_CONTACT, guard

    buf = np.empty(8)

    def f(t, x):
        u_leg, u_hip = flight_currents(x[2], x[6], x[3], x[7], theta_cmd, cg[CG_LA_FLIGHT], cg, p)
        flight_rhs(x, u_leg, u_hip, p, buf)
        return buf.copy()

    def strike(t, x):
        # the foot leaves the ground at take-off: only a later return counts
        return guard(FLIGHT, x, GUARD_CONTACT, ground_y, p) if t > 0.05 else 1.0
    strike.terminal = True
    strike.direction = -1.0
    sol = solve_ivp(f, (0.0, 3.0), np.asarray(Xf, dtype=float), method="DOP853", rtol=rtol, atol=atol,
                    events=strike)
    if not sol.t_events[0].size:
        return np.nan
    x = sol.y_events[0][0]
    return float(x[0] - p[P_L0] * math.sin(x[2]))
