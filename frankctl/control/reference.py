"""Stance leg-length references: the closed-form 1D spring-mass solution (pure, compiled).

With the leg held vertical and friction cancelled by PFL, the 1D stance is
M_h*L'' = -W_h + k*(La(t) - L + L0 + c_main), so for an actuator profile that is a polynomial
La(t) = La0 + La1*s + La2*s^2 on each segment (s = time since the segment start) the leg length is
L = La(s) + C - 2*La2/w^2 + A*cos(w*s) + B*sin(w*s), w = sqrt(k/M_h), C = L0 + c_main - W_h/k.
The planners use a piecewise-linear profile (hold, move at maximum speed, hold) whose corners are
rounded by constant-acceleration segments: a corner of a linear profile is a step in the
reference's jerk, which PFL can only follow by saturating the current.
The reference is stored in a flat array ``ref`` (layout constants below) so the controller and
the planners evaluate it without Python objects.

A touch-down state generally does not match the closed form beyond L and Ld (theta terms,
friction, actuator speed), so a 7th-order blend polynomial over the first ``T_blend`` seconds
absorbs the initial mismatch in Ldd and Lddd: the PFL error starts at zero and the current does
not spike at touch-down (docs/spec/model.md warns of exactly that saturation).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from frankctl.params import P_L0, P_M_h, P_W_h, P_c_main, P_k

R_OMEGA, R_C, R_NSEG, R_TBLEND = 0, 1, 2, 3
# Per segment: tau_start, La0, La1, La2, A, B. The planners' profiles are at most two rounded
# moves: a move takes 4 segments (accelerate, cruise, decelerate, hold) and the first one, at
# tau = 0, replaces the touch-down hold, so 8 holds every profile of the family (the step-length
# planner's drop that reaches its travel limit before take-off included: docs/slip.md §2).
R_SEG0, SEG_W, MAX_SEG = 4, 6, 8
R_BLEND = R_SEG0 + SEG_W * MAX_SEG        # 8 blend polynomial coefficients in s = tau/T
R_TAU_TO = R_BLEND + 8                    # planned take-off time since touch-down [s]
R_LD_TO = R_TAU_TO + 1                    # planned take-off leg speed [m/s]
R_LEN = R_LD_TO + 1
# A reference may carry a pending plan behind the active one (planner.replan_delay_ticks):
# a flag, the tau at which it takes over [s], then R_LEN values. Only refs made with
# new_ref(pending=True) have the tail; ref_init clears the flag with the rest.
R_PEND_FLAG = R_LEN
R_PEND_TAU = R_LEN + 1
R_PEND0 = R_LEN + 2
R_LEN_PENDING = R_PEND0 + R_LEN


def new_ref(pending: bool = False) -> np.ndarray:
    ref = np.zeros(R_LEN_PENDING if pending else R_LEN)
    ref[R_TAU_TO] = np.nan
    ref[R_LD_TO] = np.nan
    return ref


def ref_set_pending(ref: np.ndarray, plan: np.ndarray, tau_switch: float) -> None:
    """Queue ``plan`` (a ref of R_LEN values) to replace the active reference at tau_switch [s]."""
    ref[R_PEND0:R_PEND0 + R_LEN] = plan[:R_LEN]
    ref[R_PEND_TAU] = tau_switch
    ref[R_PEND_FLAG] = 1.0


@njit(cache=True)
def ref_apply_pending(ref, tau):
    """Switch to the queued plan once tau [s since touch-down] reaches its time (planning latency)."""
    if ref.shape[0] >= R_LEN_PENDING and ref[R_PEND_FLAG] == 1.0 and tau >= ref[R_PEND_TAU]:
        ref[:R_LEN] = ref[R_PEND0:R_PEND0 + R_LEN]
        ref[R_PEND_FLAG] = 0.0


@njit(cache=True)
def ref_init(ref, p):
    ref[:] = 0.0
    ref[R_OMEGA] = math.sqrt(p[P_k] / p[P_M_h])
    ref[R_C] = p[P_L0] + p[P_c_main] - p[P_W_h] / p[P_k]
    ref[R_TAU_TO] = np.nan
    ref[R_LD_TO] = np.nan


@njit(cache=True, inline="always")  # hot and small: no call overhead
def _seg_eval(ref, j, s):
    """(L, Ld, Ldd, Lddd, Ldddd) of segment j at local time s, closed form only."""
    w = ref[R_OMEGA]
    b = R_SEG0 + SEG_W * j
    La0, La1, La2, A, B = ref[b + 1], ref[b + 2], ref[b + 3], ref[b + 4], ref[b + 5]
    c, sn = math.cos(w * s), math.sin(w * s)
    h = A * c + B * sn
    hd = w * (B * c - A * sn)
    return (La0 + (La1 + La2 * s) * s + ref[R_C] - 2.0 * La2 / (w * w) + h, La1 + 2.0 * La2 * s + hd,
            2.0 * La2 - w * w * h, -w * w * hd, w ** 4 * h)


@njit(cache=True)
def _set_segment(ref, j, tau_start, L, Ld, La0, La1, La2):
    w = ref[R_OMEGA]
    b = R_SEG0 + SEG_W * j
    ref[b] = tau_start
    ref[b + 1] = La0
    ref[b + 2] = La1
    ref[b + 3] = La2
    ref[b + 4] = L - La0 - ref[R_C] + 2.0 * La2 / (w * w)
    ref[b + 5] = (Ld - La1) / w


@njit(cache=True)
def ref_push_segment(ref, tau, La2):
    """Start a segment at tau with actuator half-acceleration La2 [m/s^2]; L, Ld, La, Lad continuous.

    A segment starting where the last one starts replaces it, so zero-length holds never use a
    slot. Returns False when the reference has no slot left.
    """
    n = int(ref[R_NSEG])
    b = R_SEG0 + SEG_W * (n - 1)
    if tau <= ref[b] + 1e-12:
        L, Ld, _, _, _ = _seg_eval(ref, n - 1, 0.0)
        _set_segment(ref, n - 1, ref[b], L, Ld, ref[b + 1], ref[b + 2], La2)
        return True
    if n >= MAX_SEG:
        return False
    s = tau - ref[b]
    L, Ld, _, _, _ = _seg_eval(ref, n - 1, s)
    La = ref[b + 1] + (ref[b + 2] + ref[b + 3] * s) * s
    Lad = ref[b + 2] + 2.0 * ref[b + 3] * s
    _set_segment(ref, n, tau, L, Ld, La, Lad, La2)
    ref[R_NSEG] = n + 1
    return True


@njit(cache=True)
def ref_add_move(ref, t1, dist, v_max, a_max):
    """Move the actuator by dist [m] from t1 (accelerate, cruise at v_max, decelerate, hold).

    Returns (end time [s], start time of the first segment that did not fit, or inf).
    """
    d = abs(dist)
    if d <= 0.0:
        return t1, np.inf
    sgn = 1.0 if dist > 0.0 else -1.0
    if d >= v_max * v_max / a_max:
        t_acc = v_max / a_max
        t_cr = (d - v_max * v_max / a_max) / v_max
    else:  # too short to reach v_max: triangular speed profile
        t_acc = math.sqrt(d / a_max)
        t_cr = 0.0
    if not ref_push_segment(ref, t1, 0.5 * sgn * a_max):
        return t1 + 2.0 * t_acc + t_cr, t1
    if t_cr > 0.0 and not ref_push_segment(ref, t1 + t_acc, 0.0):
        return t1 + 2.0 * t_acc + t_cr, t1 + t_acc
    if not ref_push_segment(ref, t1 + t_acc + t_cr, -0.5 * sgn * a_max):
        return t1 + 2.0 * t_acc + t_cr, t1 + t_acc + t_cr
    if not ref_push_segment(ref, t1 + 2.0 * t_acc + t_cr, 0.0):
        return t1 + 2.0 * t_acc + t_cr, t1 + 2.0 * t_acc + t_cr
    return t1 + 2.0 * t_acc + t_cr, np.inf


@njit(cache=True)
def move_duration(dist, v_max, a_max):
    """Duration [s] of an actuator move by dist [m] under the speed and acceleration limits."""
    d = abs(dist)
    if d >= v_max * v_max / a_max:
        return v_max / a_max + d / v_max
    return 2.0 * math.sqrt(d / a_max)


@njit(cache=True)
def ref_start(ref, L, Ld, La):
    """First segment at tau = 0: the touch-down state (L, Ld), actuator held at La."""
    _set_segment(ref, 0, 0.0, L, Ld, La, 0.0, 0.0)
    ref[R_NSEG] = 1
    for i in range(8):
        ref[R_BLEND + i] = 0.0
    ref[R_TBLEND] = 0.0


@njit(cache=True, inline="always")  # hot and small: no call overhead
def _segment_index(ref, tau):
    n = int(ref[R_NSEG])
    j = 0
    for i in range(1, n):
        if tau >= ref[R_SEG0 + SEG_W * i]:
            j = i
    return j


@njit(cache=True, inline="always")  # hot and small: no call overhead
def ref_closed_form(ref, tau):
    j = _segment_index(ref, tau)
    return _seg_eval(ref, j, tau - ref[R_SEG0 + SEG_W * j])


@njit(cache=True, inline="always")  # hot and small: no call overhead
def ref_La(ref, tau):
    """The planned piecewise-linear actuator profile L_lin(tau) [m]."""
    j = _segment_index(ref, tau)
    b = R_SEG0 + SEG_W * j
    s = tau - ref[b]
    return ref[b + 1] + (ref[b + 2] + ref[b + 3] * s) * s


@njit(cache=True)
def ref_set_blend(ref, T, d0, d1, d2, d3):
    """Blend over [0, T] matching offsets (d0..d3) of value and three derivatives at tau = 0."""
    ref[R_TBLEND] = T
    if T <= 0.0:
        return
    c0, c1, c2, c3 = d0, d1 * T, d2 * T * T / 2.0, d3 * T ** 3 / 6.0
    # End conditions at s = 1: value and first three derivatives vanish.
    M = np.empty((4, 4))
    rhs = np.empty(4)
    low = (c0, c1, c2, c3)
    for r in range(4):
        acc = 0.0
        for i in range(4):
            f = 1.0
            for q in range(r):
                f *= (i - q)
            acc += f * low[i]
        rhs[r] = -acc
        for i in range(4, 8):
            f = 1.0
            for q in range(r):
                f *= (i - q)
            M[r, i - 4] = f
    hi = np.linalg.solve(M, rhs)
    ref[R_BLEND + 0] = c0
    ref[R_BLEND + 1] = c1
    ref[R_BLEND + 2] = c2
    ref[R_BLEND + 3] = c3
    for i in range(4):
        ref[R_BLEND + 4 + i] = hi[i]


@njit(cache=True, inline="always")  # hot and small: no call overhead
def ref_eval(ref, tau):
    """(L_ref, Ld_ref, Ldd_ref, Lddd_ref, Ldddd_ref) at tau seconds after touch-down."""
    L, Ld, Ldd, Lddd, Ldddd = ref_closed_form(ref, tau)
    T = ref[R_TBLEND]
    if T > 0.0 and tau < T:
        # Horner on the blend polynomial and its first four derivatives in s = tau/T
        s = tau / T
        d0 = d1 = d2 = d3 = d4 = 0.0
        for i in range(7, -1, -1):
            c = ref[R_BLEND + i]
            d4 = d4 * s + (i * (i - 1) * (i - 2) * (i - 3)) * c if i >= 4 else d4
            d3 = d3 * s + (i * (i - 1) * (i - 2)) * c if i >= 3 else d3
            d2 = d2 * s + (i * (i - 1)) * c if i >= 2 else d2
            d1 = d1 * s + i * c if i >= 1 else d1
            d0 = d0 * s + c
        L += d0
        Ld += d1 / T
        Ldd += d2 / T ** 2
        Lddd += d3 / T ** 3
        Ldddd += d4 / T ** 4
    return L, Ld, Ldd, Lddd, Ldddd


@njit(cache=True)
def ref_find_takeoff(ref, L0, tau_min, tau_max):
    """First tau >= tau_min where the closed-form L rises through L0; NaN if none before tau_max.

    The search starts at the first segment's compression bottom (no take-off can come before
    it) and steps 2 ms, well under a quarter of the spring period, before bisecting.
    """
    dt = 2e-3
    tau = max(tau_min, ref_bottom_time(ref) - dt)
    L_prev, _, _, _, _ = ref_closed_form(ref, tau)
    while tau < tau_max:
        t2 = tau + dt
        L2, Ld2, _, _, _ = ref_closed_form(ref, t2)
        if L_prev < L0 <= L2 and Ld2 > 0.0:
            a, b = tau, t2
            for _ in range(60):
                m = 0.5 * (a + b)
                Lm, _, _, _, _ = ref_closed_form(ref, m)
                if Lm < L0:
                    a = m
                else:
                    b = m
                if b - a < 1e-11:
                    break
            return 0.5 * (a + b)
        tau, L_prev = t2, L2
    return np.nan


@njit(cache=True)
def ref_bottom_time(ref):
    """Time of maximum compression of the first segment (a hold), or 0 if it is not a hold."""
    w = ref[R_OMEGA]
    A, B = ref[R_SEG0 + 4], ref[R_SEG0 + 5]
    phi = math.atan2(B, A)
    ws = phi + math.pi
    while ws < 0.0:
        ws += 2 * math.pi
    while ws > 2 * math.pi:
        ws -= 2 * math.pi
    return ws / w
