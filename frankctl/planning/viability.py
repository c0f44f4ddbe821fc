"""Viable sets of a hop map on a grid (issue 25), pure and compiled.

The hop map sends an apex state and an action to the next apex state, or to failure. Two maps:

- ``slip_hop``: the spring-loaded inverted pendulum of a point mass m on a massless leg of rest
  length L0 and stiffness k under gravity g, touch-down angle alpha from the vertical (foot ahead
  of the hip for alpha > 0), and an energy dE [J] put into the spring at the stance's deepest
  compression (an idealised SEA thrust: the spring's rest length steps there; dE = 0 is the
  conservative SLIP). The ground of the landing may be dy [m] above the take-off's.
- FRANK's template (``frank_params``): the same map with FRANK's boom-reduced hip mass M_h and
  weight W_h (effective gravity W_h/M_h), its spring k and leg L0; the leg's own mass, the hip
  servo and the friction of the full model are left out (a template, not the plant).

Failure (as vibly counts it, Heim & Badri-Sproewitz 2019): the hip at or below the ground, the
forward speed reversing in stance (x' < -1e-5 m/s), the foot below the ground at the apex, no
take-off within the time limit, or a next apex with x' <= 0 or height <= 0. States are measured
from the ground under the robot: after a step of dy the next apex height is y - dy.

The viable set is the largest set of grid state-action pairs whose next state stays in the
viable states (``viable_q``): a pair is dropped once its next state's grid cell has a corner
outside the viable states (a next state beyond the grid is outside), until nothing changes.
Everything here is frankctl's own; tests/planning/test_viability.py compares the plain SLIP's
map with vibly's stored one.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
from numba import njit, prange

FAIL_NONE, FAIL_FOOT_BELOW, FAIL_FELL, FAIL_REVERSED, FAIL_NO_TAKEOFF, FAIL_NEXT = 0, 1, 2, 3, 4, 5

# params vector: mass [kg], weight [N] (m*g for the plain SLIP; W_h on the boom), k [N/m], L0 [m]
HP_M, HP_W, HP_K, HP_L0 = range(4)
HOP_DT = 2.5e-4       # stance RK4 step [s]; events are located inside a step by bisection
STANCE_MAX_S = 2.0


def slip_params(mass: float, stiffness: float, L0: float, g: float = 9.81) -> np.ndarray:
    return np.array([mass, mass * g, stiffness, L0])


def frank_params(robot) -> np.ndarray:
    """FRANK's template: M_h, W_h (boom included when robot.boom), k, L0 of a RobotParams."""
    return np.array([robot.M_h, robot.W_h, robot.k, robot.L0])


@njit(cache=True, inline="always")
def _stance_rhs(x, y, vx, vy, fx, r0, pp):
    # point mass on a spring pinned at (fx, 0); rest length r0 (L0 plus the thrust)
    dx, dy = x - fx, y
    r = math.sqrt(dx * dx + dy * dy)
    f = pp[HP_K] * (r0 - r) / pp[HP_M]
    return vx, vy, f * dx / r, f * dy / r - pp[HP_W] / pp[HP_M]


@njit(cache=True, inline="always")
def _rk4(s, fx, r0, pp, h):
    x, y, vx, vy = s
    a1, b1, c1, d1 = _stance_rhs(x, y, vx, vy, fx, r0, pp)
    a2, b2, c2, d2 = _stance_rhs(x + 0.5 * h * a1, y + 0.5 * h * b1, vx + 0.5 * h * c1, vy + 0.5 * h * d1, fx, r0, pp)
    a3, b3, c3, d3 = _stance_rhs(x + 0.5 * h * a2, y + 0.5 * h * b2, vx + 0.5 * h * c2, vy + 0.5 * h * d2, fx, r0, pp)
    a4, b4, c4, d4 = _stance_rhs(x + h * a3, y + h * b3, vx + h * c3, vy + h * d3, fx, r0, pp)
    return (x + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4), y + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            vx + h / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4), vy + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4))


@njit(cache=True, inline="always")
def _radial(s, fx):
    """(leg length r [m], radial speed r' [m/s]) of stance state s."""
    dx, dy = s[0] - fx, s[1]
    r = math.sqrt(dx * dx + dy * dy)
    return r, (dx * s[2] + dy * s[3]) / r


@njit(cache=True, inline="always")
def _event(z, fx, which, r_lift):
    if which == 0:
        return _radial(z, fx)[1]
    return _radial(z, fx)[0] - r_lift


@njit(cache=True)
def _bisect(s, fx, r0, pp, h, which, r_lift):
    """Sub-step length in (0, h] from s to the event ``which`` (0: r' = 0, deepest compression;
    1: r = r_lift, take-off), whose sign changes over the step; to 2^-50 of the step."""
    a, b = 0.0, h
    ga = _event(s, fx, which, r_lift)
    for _ in range(50):
        m = 0.5 * (a + b)
        gm = _event(_rk4(s, fx, r0, pp, m), fx, which, r_lift)
        if (gm > 0.0) == (ga > 0.0):
            a, ga = m, gm
        else:
            b = m
    return b


@njit(cache=True)
def slip_hop(y_apex, xd_apex, alpha, dE, dy, pp):
    """One hop apex -> apex: (y_next [m] above the new ground, xd_next [m/s], FAIL_*).

    The hip starts at (0, y_apex) with speed (xd_apex, 0) over ground at 0; the ground of the
    landing is at dy. dE [J] is the energy the take-off has more than the touch-down: at the
    deepest compression r_b the spring's rest length steps to r0; for dE >= 0 the foot leaves at
    the hard stop L0 and r0 = L0 + dE / (k (L0 - r_b)) (the spring energy left at the stop is
    lost to it); for dE < 0, r0 < L0 with k/2 (r0 - r_b)^2 = k/2 (L0 - r_b)^2 + dE and the foot
    leaves where the spring goes slack, r = r0."""
    L0, M, W, k = pp[HP_L0], pp[HP_M], pp[HP_W], pp[HP_K]
    g = W / M
    drop = y_apex - dy - L0 * math.cos(alpha)
    if y_apex - L0 * math.cos(alpha) < 0.0 or drop < 0.0:
        return math.nan, math.nan, FAIL_FOOT_BELOW
    t_fall = math.sqrt(2.0 * drop / g)
    # stance in coordinates of the landing's ground, foot at (fx, 0)
    s = (xd_apex * t_fall, L0 * math.cos(alpha), xd_apex, -g * t_fall)
    fx = s[0] + L0 * math.sin(alpha)
    r0, r_lift = L0, L0
    thrust_done = False
    t = 0.0
    while True:
        sn = _rk4(s, fx, r0, pp, HOP_DT)
        if sn[1] <= 0.0:
            return math.nan, math.nan, FAIL_FELL
        if sn[2] < -1e-5:
            return math.nan, math.nan, FAIL_REVERSED
        if not thrust_done and _radial(sn, fx)[1] >= 0.0:
            m = _bisect(s, fx, r0, pp, HOP_DT, 0, r_lift)
            s = _rk4(s, fx, r0, pp, m)
            r_b = _radial(s, fx)[0]
            if dE >= 0.0:
                r0 = L0 + dE / (k * (L0 - r_b))
            else:
                c2 = (L0 - r_b) ** 2 + 2.0 * dE / k
                if c2 <= 0.0:
                    return math.nan, math.nan, FAIL_NO_TAKEOFF  # more taken than the spring holds
                r0 = r_b + math.sqrt(c2)
            r_lift = min(L0, r0)
            thrust_done = True
            t += m
            continue
        if thrust_done and _radial(sn, fx)[0] >= r_lift:
            m = _bisect(s, fx, r0, pp, HOP_DT, 1, r_lift)
            s = _rk4(s, fx, r0, pp, m)
            break
        s = sn
        t += HOP_DT
        if t > STANCE_MAX_S:
            return math.nan, math.nan, FAIL_NO_TAKEOFF
    if s[2] <= 0.0 or s[3] <= 0.0:
        # backwards, or leaving downwards with no apex above the take-off
        return math.nan, math.nan, FAIL_NEXT
    y_next = s[1] + 0.5 * s[3] * s[3] / g
    return y_next, s[2], FAIL_NONE


@njit(cache=True, parallel=True)
def _map_grid(Y, XD, A, E, dy, pp, out_y, out_xd, out_fail):
    n = Y.shape[0]
    for i in prange(n):
        out_y[i], out_xd[i], out_fail[i] = slip_hop(Y[i], XD[i], A[i], E[i], dy, pp)


def hop_map(h_grid, xd_grid, alpha_grid, dE_grid, dy, pp):
    """The hop map on the 4-D grid (h, xd, alpha, dE): (next h, next xd, fail code) arrays of
    shape (n_h, n_xd, n_alpha, n_dE)."""
    H, XD, A, E = np.meshgrid(h_grid, xd_grid, alpha_grid, dE_grid, indexing="ij")
    shape = H.shape
    out_y, out_xd = np.empty(H.size), np.empty(H.size)
    out_fail = np.empty(H.size, dtype=np.int64)
    _map_grid(H.ravel(), XD.ravel(), A.ravel(), E.ravel(), float(dy), pp, out_y, out_xd, out_fail)
    return out_y.reshape(shape), out_xd.reshape(shape), out_fail.reshape(shape)


def _cell_corners(values: np.ndarray, grid: np.ndarray, beyond: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per value: the two grid indices around it (clipped to the grid) and whether it counts."""
    i = np.searchsorted(grid, values, side="right")
    inside = np.isfinite(values)
    if beyond == "outside":
        inside &= (values >= grid[0]) & (values <= grid[-1])
    hi = np.clip(i, 0, len(grid) - 1)
    lo = np.clip(i - 1, 0, len(grid) - 1)
    return lo, hi, inside


def viable_q(next_states: list[np.ndarray], fail: np.ndarray, state_grids: list[np.ndarray],
             beyond: str = "outside"):
    """(Q_V, S_V): the viable state-action pairs (shape of ``fail``) and viable states.

    ``next_states[d]`` is the next state's coordinate d for every pair (state axes first, then
    action axes); a pair stays viable while every corner of the grid cell its next state falls
    in is a viable state. A next state beyond the grid: ``beyond="outside"`` (frankctl's
    default) counts it as not viable; ``"edge"`` checks the grid's edge points instead, the
    rule of vibly's ``is_outside`` (with it the plain SLIP's map is vibly's, cell for cell)."""
    n_s = len(state_grids)
    s_shape = tuple(len(g) for g in state_grids)
    ok = fail == FAIL_NONE
    cells = [_cell_corners(np.where(ok, v, np.nan), g, beyond) for v, g in zip(next_states, state_grids)]
    for _, _, inside in cells:
        ok &= inside
    corners = []
    for choice in itertools.product((0, 1), repeat=n_s):
        corners.append(tuple(np.where(ok, cells[d][choice[d]], 0) for d in range(n_s)))
    q_v = ok.copy()
    act_axes = tuple(range(n_s, fail.ndim))
    s_v = q_v.any(axis=act_axes) if act_axes else q_v
    while True:
        keep = q_v.copy()
        for idx in corners:
            keep &= s_v[idx]
        s_new = keep.any(axis=act_axes) if act_axes else keep
        q_v = keep
        if np.array_equal(s_new, s_v):
            break
        s_v = s_new
    assert s_v.shape == s_shape
    return q_v, s_v
