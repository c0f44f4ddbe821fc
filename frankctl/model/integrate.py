"""Fixed-step integration of the hybrid model and event location inside a step (pure, compiled)."""
import math

import numpy as np
from numba import njit

from frankctl.model import _equations as eq
from frankctl.model.hybrid import STANCE, rhs
from frankctl.params import P_L0

GUARD_CONTACT, GUARD_APEX = 0, 1


@njit(cache=True, inline="always")  # the RK4 of every hot loop: scalars, no arrays
def rk4_stance(x0, x1, x2, x3, x4, x5, u_leg, u_hip, h, p):
    """One classical RK4 step of the stance field, on scalars (a tuple of the 6 new states).

    Written on scalars because numba keeps them in registers: the same step on work arrays
    took 2.7 times as long (benchmarks/bench_integrator.py), and this sits in every hot loop.
    The arithmetic is rk4_into_arrays' term for term.
    """
    hh = 0.5 * h
    a1, b1, c1 = eq.stance_accel(x0, x1, x2, x3, x4, x5, u_leg, u_hip, p)
    y0, y1, y2, y3, y4, y5 = x0 + hh * x3, x1 + hh * x4, x2 + hh * x5, x3 + hh * a1, x4 + hh * b1, x5 + hh * c1
    a2, b2, c2 = eq.stance_accel(y0, y1, y2, y3, y4, y5, u_leg, u_hip, p)
    z0, z1, z2, z3, z4, z5 = x0 + hh * y3, x1 + hh * y4, x2 + hh * y5, x3 + hh * a2, x4 + hh * b2, x5 + hh * c2
    a3, b3, c3 = eq.stance_accel(z0, z1, z2, z3, z4, z5, u_leg, u_hip, p)
    w0, w1, w2, w3, w4, w5 = x0 + h * z3, x1 + h * z4, x2 + h * z5, x3 + h * a3, x4 + h * b3, x5 + h * c3
    a4, b4, c4 = eq.stance_accel(w0, w1, w2, w3, w4, w5, u_leg, u_hip, p)
    s = h / 6.0
    return (x0 + s * (x3 + 2.0 * y3 + 2.0 * z3 + w3), x1 + s * (x4 + 2.0 * y4 + 2.0 * z4 + w4),
            x2 + s * (x5 + 2.0 * y5 + 2.0 * z5 + w5), x3 + s * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            x4 + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4), x5 + s * (c1 + 2.0 * c2 + 2.0 * c3 + c4))


@njit(cache=True, inline="always")  # the RK4 of every hot loop: scalars, no arrays
def rk4_flight(x0, x1, x2, x3, x4, x5, x6, x7, u_leg, u_hip, h, p):
    """One classical RK4 step of the flight field on scalars (a tuple of the 8 new states)."""
    hh = 0.5 * h
    a1, b1, c1, d1 = eq.flight_accel(x0, x1, x2, x3, x4, x5, x6, x7, u_leg, u_hip, p)
    y0, y1, y2, y3 = x0 + hh * x4, x1 + hh * x5, x2 + hh * x6, x3 + hh * x7
    y4, y5, y6, y7 = x4 + hh * a1, x5 + hh * b1, x6 + hh * c1, x7 + hh * d1
    a2, b2, c2, d2 = eq.flight_accel(y0, y1, y2, y3, y4, y5, y6, y7, u_leg, u_hip, p)
    z0, z1, z2, z3 = x0 + hh * y4, x1 + hh * y5, x2 + hh * y6, x3 + hh * y7
    z4, z5, z6, z7 = x4 + hh * a2, x5 + hh * b2, x6 + hh * c2, x7 + hh * d2
    a3, b3, c3, d3 = eq.flight_accel(z0, z1, z2, z3, z4, z5, z6, z7, u_leg, u_hip, p)
    w0, w1, w2, w3 = x0 + h * z4, x1 + h * z5, x2 + h * z6, x3 + h * z7
    w4, w5, w6, w7 = x4 + h * a3, x5 + h * b3, x6 + h * c3, x7 + h * d3
    a4, b4, c4, d4 = eq.flight_accel(w0, w1, w2, w3, w4, w5, w6, w7, u_leg, u_hip, p)
    s = h / 6.0
    return (x0 + s * (x4 + 2.0 * y4 + 2.0 * z4 + w4), x1 + s * (x5 + 2.0 * y5 + 2.0 * z5 + w5),
            x2 + s * (x6 + 2.0 * y6 + 2.0 * z6 + w6), x3 + s * (x7 + 2.0 * y7 + 2.0 * z7 + w7),
            x4 + s * (a1 + 2.0 * a2 + 2.0 * a3 + a4), x5 + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            x6 + s * (c1 + 2.0 * c2 + 2.0 * c3 + c4), x7 + s * (d1 + 2.0 * d2 + 2.0 * d3 + d4))


@njit(cache=True, inline="always")  # hot and small: no call overhead
def rk4_to(phase, X, u_leg, u_hip, h, p, out):
    """One RK4 step of the phase's field from X into ``out`` (which may be X itself)."""
    if phase == STANCE:
        r = rk4_stance(X[0], X[1], X[2], X[3], X[4], X[5], u_leg, u_hip, h, p)
        out[0], out[1], out[2], out[3], out[4], out[5] = r
    else:
        r8 = rk4_flight(X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], u_leg, u_hip, h, p)
        out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = r8


@njit(cache=True)
def rk4_into_arrays(phase, X, u_leg, u_hip, h, p, k1, k2, k3, k4, tmp, out):
    """The same step on work arrays (k1..k4, tmp), the form rk4_stance/rk4_flight replaced: kept
    as the reference they are tested against (tests/model/test_rk4_scalar.py)."""
    n = X.shape[0]
    rhs(phase, X, u_leg, u_hip, p, k1)
    for i in range(n):
        tmp[i] = X[i] + 0.5 * h * k1[i]
    rhs(phase, tmp, u_leg, u_hip, p, k2)
    for i in range(n):
        tmp[i] = X[i] + 0.5 * h * k2[i]
    rhs(phase, tmp, u_leg, u_hip, p, k3)
    for i in range(n):
        tmp[i] = X[i] + h * k3[i]
    rhs(phase, tmp, u_leg, u_hip, p, k4)
    for i in range(n):
        out[i] = X[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def rk4_step(phase, X, u_leg, u_hip, h, p):
    """One classical RK4 step (new array)."""
    out = np.empty(X.shape[0])
    rk4_to(phase, X, u_leg, u_hip, h, p, out)
    return out


@njit(cache=True, inline="always")  # hot and small: no call overhead
def guard(phase, X, which, ground_y, p):
    """Guard value: contact change (stance: L - L0; flight: foot height above ground) or apex (ydot)."""
    if which == GUARD_APEX:
        return X[5]
    if phase == STANCE:
        return X[1] - p[P_L0]
    return X[1] - p[P_L0] * math.cos(X[2]) - ground_y


@njit(cache=True)
def locate_event(phase, X, u_leg, u_hip, h, g0, g1, which, ground_y, p):
    """Step length m in (0, h] at which ``guard`` crosses zero between X (g0) and its RK4 step (g1).

    Regula falsi with bisection safeguard on the step length, re-integrating from X each time,
    so the state at the event is as accurate as the integrator itself; converges to 1e-12 s.
    """
    a, b, ga, gb = 0.0, h, g0, g1
    m = h
    Xm = np.empty(X.shape[0])
    for _ in range(40):
        m = a - ga * (b - a) / (gb - ga)
        if not (a < m < b):
            m = 0.5 * (a + b)
        rk4_to(phase, X, u_leg, u_hip, m, p, Xm)
        gm = guard(phase, Xm, which, ground_y, p)
        if gm == 0.0 or b - a < 1e-12:
            break
        if (gm > 0.0) == (ga > 0.0):
            a, ga = m, gm
        else:
            b, gb = m, gm
    return m
