"""State estimation from encoder samples (pure, compiled).

Each tick the estimate is propagated one control period through the controller's own model with
the currents it applied (one RK4 step), then corrected by the measured positions with an
alpha-beta update per channel. With exact sensors and model this reproduces the state; with
noise and quantisation alpha, beta trade lag against noise. Contact changes re-initialise the
velocities through the same impact maps as the plant. Ldd and Lddd are not filtered: the
controller evaluates them from the model on this estimate (paper Sec. III, as on FRANK).
"""
import math

import numpy as np
from numba import njit

from frankctl.layout import (CG_EST_A, CG_EST_B, CG_TD_MAX, CG_TD_RATE, CG_TO_TOL, E_LMEAS, E_TD_N, E_APEX_T, E_APEX_XD, E_APEX_Y, E_FOOTX, E_FOOTY, E_INIT, E_L, E_LA,
                                     E_LAD, E_LD, E_PHASE, E_T, E_TH, E_THD, E_ULEG, E_UHIP, E_X,
                                     E_XD, E_Y, E_YD, M_CONTACT, M_L, M_LA, M_T, M_TH, M_X, M_Y)
from frankctl.model.hybrid import FLIGHT, STANCE, foot_offset_x, stance_hip, takeoff_map, touchdown_map
from frankctl.model.integrate import GUARD_CONTACT, guard, locate_event, rk4_flight, rk4_stance, rk4_step
from frankctl.params import P_L0, P_M_h, P_W_h, P_boom_geo, P_g, P_m_l

_S = (E_TH, E_L, E_LA, E_THD, E_LD, E_LAD)
_F = (E_X, E_Y, E_TH, E_LA, E_XD, E_YD, E_THD, E_LAD)


def kalman_gains(meas_std: float, accel_std: float, dt: float) -> tuple[float, float]:
    """Steady-state Kalman gains (alpha, beta) of a position/velocity pair measured in position.

    The model prediction carries the state; what is left to filter is its error, a
    random walk in velocity driven by the model's acceleration error (std ``accel_std``) and
    seen through noise of std ``meas_std``. For that pair the steady-state gains have the closed
    form of Kalata (1984) in the tracking index lambda = accel_std*dt^2/meas_std. An exact
    sensor (meas_std = 0) gives the dead-beat gains (1, 1): the measurement is the state.
    """
    if meas_std <= 0.0:
        return 1.0, 1.0
    if accel_std <= 0.0:
        return 0.0, 0.0
    lam = accel_std * dt * dt / meas_std
    r = (4.0 + lam - math.sqrt(8.0 * lam + lam * lam)) / 4.0
    alpha = 1.0 - r * r
    beta = 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(1.0 - alpha)
    return alpha, beta


@njit(cache=True)
def pack(est, phase):
    if phase == STANCE:
        X = np.empty(6)
        X[0], X[1], X[2], X[3], X[4], X[5] = est[E_TH], est[E_L], est[E_LA], est[E_THD], est[E_LD], est[E_LAD]
    else:
        X = np.empty(8)
        X[0], X[1], X[2], X[3] = est[E_X], est[E_Y], est[E_TH], est[E_LA]
        X[4], X[5], X[6], X[7] = est[E_XD], est[E_YD], est[E_THD], est[E_LAD]
    return X


@njit(cache=True, inline="always")
def _stance_hip(est, p):
    """The hip's position and velocity from est's stance joints and foothold."""
    if p[P_boom_geo] != 0.0:
        X = np.array([est[E_TH], est[E_L], 0.0, est[E_THD], est[E_LD], 0.0])
        est[E_X], est[E_Y], est[E_XD], est[E_YD] = stance_hip(X, est[E_FOOTX], est[E_FOOTY], p)
        return
    th, L, thd, Ld = est[E_TH], est[E_L], est[E_THD], est[E_LD]
    s, c = math.sin(th), math.cos(th)
    est[E_X] = est[E_FOOTX] + L * s
    est[E_Y] = est[E_FOOTY] + L * c
    est[E_XD] = Ld * s + L * thd * c
    est[E_YD] = Ld * c - L * thd * s


@njit(cache=True)
def unpack(est, phase, X, p):
    if phase == STANCE:
        est[E_TH], est[E_L], est[E_LA], est[E_THD], est[E_LD], est[E_LAD] = X[0], X[1], X[2], X[3], X[4], X[5]
        _stance_hip(est, p)
    else:
        est[E_X], est[E_Y], est[E_TH], est[E_LA] = X[0], X[1], X[2], X[3]
        est[E_XD], est[E_YD], est[E_THD], est[E_LAD] = X[4], X[5], X[6], X[7]


@njit(cache=True)
def estimator_init(est, Xf, t, p):
    """Start in flight from a known hip state Xf (the experiment's initial condition)."""
    est[:] = 0.0
    est[E_PHASE] = FLIGHT
    est[E_T] = t
    est[E_L] = p[P_L0]
    unpack(est, FLIGHT, Xf, p)
    est[E_INIT] = 1.0
    est[E_LMEAS] = p[P_L0]
    est[E_APEX_T] = est[E_APEX_Y] = est[E_APEX_XD] = np.nan


@njit(cache=True, inline="always")
def estimator_update(est, meas, cg, p):
    """Fold one sensor sample into est. Returns 1 when the contact state changed, else 0.

    On a contact change the impact happened somewhere in the last control period: the impact
    is placed where the predicted motion crosses the guard (foot height against the ground
    just measured, or L against L0), the impact map applied there, and the new phase
    propagated for the rest of the period, so the velocities after the impact are not off by
    up to a period of the wrong phase's dynamics. Where the prediction does not cross (a late
    contact sensor, noise), the map is applied at the sample time.
    """
    phase = int(est[E_PHASE])
    dt = meas[M_T] - est[E_T]
    u_leg, u_hip = est[E_ULEG], est[E_UHIP]
    contact = STANCE if meas[M_CONTACT] > 0.5 else FLIGHT
    L_prev = est[E_LMEAS]
    est[E_LMEAS] = meas[M_L]
    if contact == phase:
        if phase == FLIGHT:
            est[E_TD_N] = 0.0  # the switch opened again: a later contact counts from zero
        return _update_in_phase(est, meas, phase, dt, u_leg, u_hip, cg, p)
    if contact == FLIGHT and meas[M_L] < p[P_L0] - cg[CG_TO_TOL]:
        # the contact lost while the leg is still compressed is the foot bouncing: the model's
        # take-off is the leg reaching its stop
        return _update_in_phase(est, meas, phase, dt, u_leg, u_hip, cg, p)
    X0 = pack(est, phase)
    X = rk4_step(phase, X0, u_leg, u_hip, dt, p) if dt > 0.0 else X0
    if contact == STANCE:
        foot_y = meas[M_Y] - meas[M_L] * math.cos(meas[M_TH])
        Xs, crossed = _touchdown_state(X0, X, u_leg, u_hip, dt, foot_y, p)
        est[E_TD_N] += 1.0
        if not _foot_stopped(est, meas, L_prev, dt, crossed, Xs, cg, p):
            return _update_in_phase(est, meas, phase, dt, u_leg, u_hip, cg, p)
        est[E_TD_N] = 0.0
        unpack(est, phase, X, p)
        est[E_T] = meas[M_T]
        est[E_FOOTX] = meas[M_X] - foot_offset_x(meas[M_TH], meas[M_L], meas[M_Y], p)
        est[E_FOOTY] = foot_y
        Xs[0], Xs[1], Xs[2] = meas[M_TH], meas[M_L], meas[M_LA]
        est[E_PHASE] = STANCE
        unpack(est, STANCE, Xs, p)
    else:
        est[E_TD_N] = 0.0
        unpack(est, phase, X, p)
        est[E_T] = meas[M_T]
        g0 = guard(STANCE, X0, GUARD_CONTACT, 0.0, p)
        g1 = guard(STANCE, X, GUARD_CONTACT, 0.0, p)
        Xf = np.empty(8)
        if dt > 0.0 and g0 < 0.0 and g1 >= 0.0:
            m = locate_event(STANCE, X0, u_leg, u_hip, dt, g0, g1, GUARD_CONTACT, 0.0, p)
            takeoff_map(rk4_step(STANCE, X0, u_leg, u_hip, m, p), est[E_FOOTX], est[E_FOOTY], p, Xf)
            Xf = rk4_step(FLIGHT, Xf, u_leg, u_hip, dt - m, p)
        else:
            takeoff_map(X, est[E_FOOTX], est[E_FOOTY], p, Xf)
        Xf[0], Xf[1], Xf[2], Xf[3] = meas[M_X], meas[M_Y], meas[M_TH], meas[M_LA]
        est[E_PHASE] = FLIGHT
        est[E_L] = p[P_L0]
        est[E_LD] = 0.0
        unpack(est, FLIGHT, Xf, p)
    return 1


@njit(cache=True)
def _touchdown_state(X0, X, u_leg, u_hip, dt, foot_y, p):
    """(Xs, crossed): the pinned-foot model's stance state at the sample time after a touch-down
    in the period from flight state X0 to X. Where the predicted motion crosses the ground
    (``crossed``), the impact is placed there and the stance propagated for the rest of the
    period; else the map is applied at the sample time (a late contact sensor, noise)."""
    g0 = guard(FLIGHT, X0, GUARD_CONTACT, foot_y, p)
    g1 = guard(FLIGHT, X, GUARD_CONTACT, foot_y, p)
    Xs = np.empty(6)
    if dt > 0.0 and g0 > 0.0 and g1 <= 0.0:
        m = locate_event(FLIGHT, X0, u_leg, u_hip, dt, g0, g1, GUARD_CONTACT, foot_y, p)
        touchdown_map(rk4_step(FLIGHT, X0, u_leg, u_hip, m, p), p, Xs)
        Xs = rk4_step(STANCE, Xs, u_leg, u_hip, dt - m, p)
        return Xs, True
    touchdown_map(X, p, Xs)
    return Xs, False


@njit(cache=True)
def _foot_stopped(est, meas, L_prev, dt, crossed, Xs, cg, p):
    """Whether a contact the flight estimate has not yet taken is the touch-down the model knows.

    The model's touch-down is instantaneous: the foot stops and the leg compresses at the hip's
    closing speed at once. On a compliant ground the foot takes milliseconds to stop, and a
    stance controller started at the first contact tracks a reference that leads the leg by that
    much (the saturation this avoids). So a touch-down is accepted once the leg compresses as
    the pinned-foot model says: where the predicted motion crosses the ground in this period
    (``crossed``, ``Xs`` the model's state at the sample), the measured compression must reach
    CG_TD_RATE of the model's compression since the crossing (on a rigid ground they agree, and
    nothing changes); after that, the measured compression rate must reach CG_TD_RATE of the
    hip's closing speed along the leg; after CG_TD_MAX ticks of contact (est[E_TD_N]) it is
    accepted anyway.
    """
    if est[E_TD_N] >= cg[CG_TD_MAX] or dt <= 0.0 or cg[CG_TD_RATE] <= 0.0:
        return True
    L0 = p[P_L0]
    if crossed:
        return L0 - meas[M_L] >= cg[CG_TD_RATE] * (L0 - Xs[1])
    s, c = math.sin(est[E_TH]), math.cos(est[E_TH])
    closing = -(est[E_XD] * s + est[E_YD] * c)  # > 0 descending
    return (L_prev - meas[M_L]) / dt >= cg[CG_TD_RATE] * closing


@njit(cache=True, inline="always")  # every tick: scalars, no allocation
def _update_in_phase(est, meas, phase, dt, u_leg, u_hip, cg, p):
    """estimator_update without a contact change: predict one period, correct per channel."""
    yd0 = est[E_YD]
    if phase == STANCE:
        if dt > 0.0:
            (est[E_TH], est[E_L], est[E_LA], est[E_THD], est[E_LD], est[E_LAD]) = rk4_stance(
                est[E_TH], est[E_L], est[E_LA], est[E_THD], est[E_LD], est[E_LAD], u_leg, u_hip, dt, p)
        # (the hip follows from the joints once they are corrected, below)
    elif dt > 0.0:
        (est[E_X], est[E_Y], est[E_TH], est[E_LA], est[E_XD], est[E_YD], est[E_THD], est[E_LAD]) = rk4_flight(
            est[E_X], est[E_Y], est[E_TH], est[E_LA], est[E_XD], est[E_YD], est[E_THD], est[E_LAD],
            u_leg, u_hip, dt, p)
    est[E_T] = meas[M_T]
    inv_dt = 1.0 / dt if dt > 0.0 else 0.0
    r = meas[M_TH] - est[E_TH]
    est[E_TH] += cg[CG_EST_A + 0] * r
    est[E_THD] += cg[CG_EST_B + 0] * inv_dt * r
    r = meas[M_LA] - est[E_LA]
    est[E_LA] += cg[CG_EST_A + 2] * r
    est[E_LAD] += cg[CG_EST_B + 2] * inv_dt * r
    if phase == STANCE:
        r = meas[M_L] - est[E_L]
        est[E_L] += cg[CG_EST_A + 1] * r
        est[E_LD] += cg[CG_EST_B + 1] * inv_dt * r
        _stance_hip(est, p)  # refresh the hip from the corrected joints
    else:
        r = meas[M_X] - est[E_X]
        est[E_X] += cg[CG_EST_A + 3] * r
        est[E_XD] += cg[CG_EST_B + 3] * inv_dt * r
        r = meas[M_Y] - est[E_Y]
        est[E_Y] += cg[CG_EST_A + 4] * r
        est[E_YD] += cg[CG_EST_B + 4] * inv_dt * r
        if yd0 > 0.0 >= est[E_YD]:
            # the estimate passed its apex in this period: keep the peak of its parabola, so
            # what the controller learns from does not depend on which tick saw it
            g_eff = (p[P_W_h] + p[P_m_l] * p[P_g]) / (p[P_M_h] + p[P_m_l])
            est[E_APEX_T] = est[E_T] + est[E_YD] / g_eff
            est[E_APEX_Y] = est[E_Y] + est[E_YD] * est[E_YD] / (2.0 * g_eff)
            est[E_APEX_XD] = est[E_XD]
    return 0
