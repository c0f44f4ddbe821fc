"""Fixed-step integration of the hybrid model and event location inside a step (pure, compiled)."""
import math

import numpy as np
from numba import njit

from frankctl.model.hybrid import STANCE, rhs
from frankctl.params import P_L0

GUARD_CONTACT, GUARD_APEX = 0, 1


@njit(cache=True)
def rk4_into(phase, X, u_leg, u_hip, h, p, k1, k2, k3, k4, tmp, out):
    """One classical RK4 step of the phase's vector field under held currents, into ``out``
    (which may be X itself), using caller-owned work arrays: no allocation."""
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
    n = X.shape[0]
    w = np.empty((5, n))  # one allocation: this sits in every hot loop
    out = np.empty(n)
    rk4_into(phase, X, u_leg, u_hip, h, p, w[0], w[1], w[2], w[3], w[4], out)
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
    for _ in range(40):
        m = a - ga * (b - a) / (gb - ga)
        if not (a < m < b):
            m = 0.5 * (a + b)
        gm = guard(phase, rk4_step(phase, X, u_leg, u_hip, m, p), which, ground_y, p)
        if gm == 0.0 or b - a < 1e-12:
            break
        if (gm > 0.0) == (ga > 0.0):
            a, ga = m, gm
        else:
            b, gb = m, gm
    return m
