"""FRANK's hybrid dynamics: phase vector fields, impact maps, guards, energy (pure, compiled).

States (SI, radians):
- stance ``Xs = [theta, L, La, thetad, Ld, Lad]`` with the foot pinned at ``(foot_x, foot_y)``;
- flight ``Xf = [x, y, theta, La, xd, yd, thetad, Lad]`` (hip position), leg on its stop, L = L0.

The vector fields come from the generated ``_equations`` module; the impact maps are the
closed forms of docs/spec/model.md (derivations in docs/model.md).
"""
from __future__ import annotations

import math

from numba import njit

from frankctl.model import _equations as eq
from frankctl.params import P_L0, P_M_h, P_W_h, P_J_l, P_d_l, P_g, P_m_l

STANCE, FLIGHT = 1, 0


@njit(cache=True, inline="always")  # inlined into rk4_into_arrays: a call cost more than the field itself
def stance_rhs(X, u_leg, u_hip, p, out):
    thdd, Ldd, Ladd = eq.stance_accel(X[0], X[1], X[2], X[3], X[4], X[5], u_leg, u_hip, p)
    out[0] = X[3]
    out[1] = X[4]
    out[2] = X[5]
    out[3] = thdd
    out[4] = Ldd
    out[5] = Ladd


@njit(cache=True, inline="always")  # inlined into rk4_into_arrays: a call cost more than the field itself
def flight_rhs(X, u_leg, u_hip, p, out):
    xdd, ydd, thdd, Ladd = eq.flight_accel(X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], u_leg, u_hip, p)
    out[0] = X[4]
    out[1] = X[5]
    out[2] = X[6]
    out[3] = X[7]
    out[4] = xdd
    out[5] = ydd
    out[6] = thdd
    out[7] = Ladd


@njit(cache=True, inline="always")  # inlined into rk4_into_arrays: a call cost more than the field itself
def rhs(phase, X, u_leg, u_hip, p, out):
    if phase == STANCE:
        stance_rhs(X, u_leg, u_hip, p, out)
    else:
        flight_rhs(X, u_leg, u_hip, p, out)


@njit(cache=True)
def touchdown_map(Xf, p, Xs):
    """Flight -> stance at foot strike; returns foot_x. Writes the stance state into Xs.

    The spring passes no impulse, so the body keeps its radial velocity; the prismatic joint
    passes tangential impulse, so angular momentum about the foot is conserved.
    """
    L0, M_h, m_l, J_l, d_l = p[P_L0], p[P_M_h], p[P_m_l], p[P_J_l], p[P_d_l]
    th = Xf[2]
    s, c = math.sin(th), math.cos(th)
    vx, vy, thd = Xf[4], Xf[5], Xf[6]
    v_r = vx * s + vy * c
    v_t = vx * c - vy * s
    # Leg centre of mass sits (L0 - d_l) below the hip along the leg: v_lc = v_h - (L0-d_l)*thd*e_t.
    v_lc_t = v_t - (L0 - d_l) * thd
    J_leg = J_l + m_l * d_l * d_l
    thd_plus = (M_h * L0 * v_t + m_l * d_l * v_lc_t + J_l * thd) / (M_h * L0 * L0 + J_leg)
    Xs[0] = th
    Xs[1] = L0
    Xs[2] = Xf[3]
    Xs[3] = thd_plus
    Xs[4] = v_r
    Xs[5] = Xf[7]
    return Xf[0] - L0 * s


@njit(cache=True)
def takeoff_map(Xs, foot_x, foot_y, p, Xf):
    """Stance -> flight when the body hits the leg stop: body and leg share the radial velocity."""
    L0, M_h, m_l = p[P_L0], p[P_M_h], p[P_m_l]
    th, thd = Xs[0], Xs[3]
    s, c = math.sin(th), math.cos(th)
    v_r = M_h * Xs[4] / (M_h + m_l)
    v_t = L0 * thd
    Xf[0] = foot_x + L0 * s
    Xf[1] = foot_y + L0 * c
    Xf[2] = th
    Xf[3] = Xs[2]
    Xf[4] = v_r * s + v_t * c
    Xf[5] = v_r * c - v_t * s
    Xf[6] = thd
    Xf[7] = Xs[5]


@njit(cache=True, inline="always")  # once or more per tick: no call overhead
def stance_hip(Xs, foot_x, foot_y):
    """Hip position and velocity (x, y, xd, yd) in stance."""
    th, L, thd, Ld = Xs[0], Xs[1], Xs[3], Xs[4]
    s, c = math.sin(th), math.cos(th)
    return (foot_x + L * s, foot_y + L * c, Ld * s + L * thd * c, Ld * c - L * thd * s)


@njit(cache=True)
def stance_energy(Xs, foot_y, p):
    """Mechanical energy in stance [J], potential measured from y = 0 (foot at foot_y)."""
    return eq.stance_energy(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], p) + (p[P_W_h] + p[P_m_l] * p[P_g]) * foot_y


@njit(cache=True)
def flight_energy(Xf, p):
    return eq.flight_energy(Xf[0], Xf[1], Xf[2], Xf[3], Xf[4], Xf[5], Xf[6], Xf[7], p)


@njit(cache=True, inline="always")  # once or more per tick: no call overhead
def stance_grf(Xs, u_leg, u_hip, p):
    """Ground reaction force on the foot (tangential x, normal y) [N]."""
    thdd, Ldd, _ = eq.stance_accel(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], u_leg, u_hip, p)
    return eq.stance_grf(Xs[0], Xs[1], Xs[3], Xs[4], thdd, Ldd, p)
