"""Look-ahead on the step's level set (frankctl's, issue 25: ``planner.horizon`` 2 and 3).

The paper's step planner (Sec. V, step iii) takes, on the reachable grid's level set S = S_ref,
the policy whose apex speed is nearest xdot_r. Every point of that level set lands the foot on
the same foothold, but each leaves with a different apex (speed and height), and so with a
different reachable set for the *next* stance. With a horizon N > 1 the point is chosen so that
the next N - 1 steps stay reachable:

1. the level set's crossings of the grid's edges (the same interpolation as the paper's rule),
   up to ``N_CANDIDATES`` of them spread over their apex speeds, and the paper's own point;
2. each candidate's policy evaluated exactly (closed-form stance, take-off), its flight to the
   next foothold integrated under the flight servos (planning/flight.py) and the touch-down map;
3. from that touch-down, the next stance's reachable grid (reachable.py, a coarse
   ``LOOK_GRID``), landing at the foothold after it: the margin is how far the next step lies
   inside the grid's step-length range [S_min, S_max]. Horizon 3 repeats 1-3 once more from up
   to ``N_NEXT`` level-set points of that next grid: a candidate's value is the smaller of its
   next margin and the best margin of the step after;
4. candidates whose apex clears the ground under the coming flight by less than
   ``CLEARANCE_MIN_M`` (foot below the hip by L0 at apex, over the highest ground between the
   two footholds) are dropped unless none clears it (then the one with the most clearance);
   among the rest, those whose value is at least ``MARGIN_ENOUGH_M`` are safe and the paper's
   rule (apex speed nearest xdot_r) chooses among them; if none is, the largest value wins.

Horizon 1 is the paper's rule unchanged (step_length.plan_step_length). Numbers in, numbers
out: the caller (experiments/foothold.py) gives the footholds ahead.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from frankctl.control.reference import R_LEN
from frankctl.layout import CG_LA_FLIGHT, CG_LAND_DY, CG_XDOT_R
from frankctl.model.hybrid import touchdown_map
from frankctl.params import P_L0
from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight
from frankctl.planning.reachable import (RG_LEN, RG_OK, RG_S, RG_TH_NEXT, RG_XD_APEX, RG_Y_APEX, SIGMA_MAX,
                                         SIGMA_MIN, evaluate_policy, la0_bounds, reachable_grid)
from frankctl.planning.slip import SLIP_NODES, SLIP_ORDER, SLIP_T_SUB, WK_USER, new_workspace
from frankctl.planning.step_length import (GRID_SHAPE, INVALID_COST, StepPlan, _policy_cost, _refine_core,
                                           _step_plan, _validate)

LOOK_GRID = (6, 7)        # (L_a0, sigma) of the following stances' grids: their S range only
N_CANDIDATES = 5          # level-set points scored per plan (plus the paper's point)
N_NEXT = 4                # horizon 3: level-set points of the next grid followed one step further
CLEARANCE_MIN_M = 0.04    # [m] apex foot clearance floor over the coming flight's ground
MARGIN_ENOUGH_M = 0.02    # [m] a following step this far inside its reachable range is safe


@dataclass(frozen=True)
class Foothold:
    """A foothold ahead: target foot x [m], its ground height [m], and the highest ground [m]
    between the previous foothold and this one (what the flight's foot must clear)."""

    x: float
    y: float
    y_clear: float


@dataclass(frozen=True)
class LookInfo:
    """What the look-ahead chose and why (steps.csv: lookahead_margin, apex_clearance)."""

    margin: float        # [m] value of the chosen point: min margin of the following steps
    clearance: float     # [m] the chosen apex's foot clearance over the coming flight's ground
    n_candidates: int
    look_ms: float       # wall time of steps 2-4


def level_set_points(out, n_La, n_sig, S_ref):
    """Every crossing of the grid's S = S_ref level set with a grid edge, interpolated as the
    paper's step iii does: rows (u, sigma, u_grid, sigma_grid, xd_apex, y_apex), u the
    normalised L_a0 and (u_grid, sigma_grid) the edge's end nearer in S."""
    S = out[:, RG_S].reshape(n_La, n_sig)
    ok = (out[:, RG_OK] > 0).reshape(n_La, n_sig)
    xd = out[:, RG_XD_APEX].reshape(n_La, n_sig)
    ya = out[:, RG_Y_APEX].reshape(n_La, n_sig)
    d = np.where(ok, S - S_ref, np.nan)
    u_axis = np.linspace(0.0, 1.0, n_La)[:, None] * np.ones((1, n_sig))
    s_axis = np.ones((n_La, 1)) * np.linspace(SIGMA_MIN, SIGMA_MAX, n_sig)[None, :]
    rows = []
    for axis in (0, 1):
        a = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
        b = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
        da, db = d[a], d[b]
        with np.errstate(invalid="ignore"):
            hit = (da * db <= 0.0) & (da != db)
        if not hit.any():
            continue
        f = da[hit] / (da[hit] - db[hit])
        near_a = np.abs(da[hit]) <= np.abs(db[hit])

        def lerp(v):
            return v[a][hit] + f * (v[b][hit] - v[a][hit])

        rows.append(np.column_stack((lerp(u_axis), lerp(s_axis),
                                     np.where(near_a, u_axis[a][hit], u_axis[b][hit]),
                                     np.where(near_a, s_axis[a][hit], s_axis[b][hit]), lerp(xd), lerp(ya))))
    return np.concatenate(rows) if rows else np.zeros((0, 6))


def _spread(points, xd_r, n):
    """Up to n level-set points spread evenly over their apex speeds, and the one nearest xd_r."""
    if len(points) <= n:
        return points
    order = np.argsort(points[:, 4])
    pick = set(order[np.round(np.linspace(0, len(order) - 1, n)).astype(int)].tolist())
    pick.add(int(np.argmin(np.abs(points[:, 4] - xd_r))))
    return points[sorted(pick)]


class _Evaluator:
    """Policies, flights and coarse grids from one touch-down state (scratch kept)."""

    def __init__(self, cg, p):
        self.cg, self.p = cg, p
        self.scratch = np.zeros(R_LEN)
        self.wk = new_workspace()
        self.row = np.zeros(RG_LEN)
        self.grid = np.zeros((LOOK_GRID[0] * LOOK_GRID[1], RG_LEN))

    def takeoff(self, Xs_td, foot_x, foot_y, lo, span, u, sigma):
        """(row copy, flight state after take-off) of policy (u, sigma), or None if it does not fly."""
        ok = evaluate_policy(Xs_td, foot_x, foot_y, lo + u * span, sigma, self.cg, self.p, SLIP_ORDER,
                             SLIP_T_SUB, SLIP_NODES, self.scratch, self.wk, self.row)
        if not ok:
            return None
        return self.row.copy(), self.wk[WK_USER + 6:WK_USER + 14].copy()

    def land(self, Xf, theta_next, ground_y):
        """(stance state, foot x) at the touch-down the flight from Xf makes on ground_y, or None."""
        Xtd, _, ok = predict_flight(Xf, theta_next, self.cg[CG_LA_FLIGHT], ground_y, STOP_TOUCHDOWN, 2.5e-3,
                                    3.0, self.cg, self.p)
        if not ok:
            return None
        Xs = np.empty(6)
        foot_x = touchdown_map(Xtd, self.p, Xs)
        if not (0.5 * self.p[P_L0] < Xs[1] and Xs[4] < 0.0):
            return None
        return Xs, foot_x

    def reach(self, Xs, foot_x, foot_y, land_dy):
        """The coarse grid's rows from touch-down Xs on (foot_x, foot_y), landing land_dy higher."""
        cg = self.cg.copy()
        cg[CG_LAND_DY] = land_dy
        lo, hi = la0_bounds(Xs[2], cg, self.p)
        reachable_grid(Xs, foot_x, foot_y, lo, hi, LOOK_GRID[0], LOOK_GRID[1], cg, self.p, SLIP_ORDER,
                       SLIP_T_SUB, SLIP_NODES, self.grid)
        return self.grid, lo, hi - lo, cg


def _margin(grid, S):
    ok = grid[:, RG_OK] > 0
    if not ok.any():
        return -math.inf
    return float(min(S - grid[ok, RG_S].min(), grid[ok, RG_S].max() - S))


def _value(ev, row, Xf, ahead, depth):
    """The smallest reachability margin [m] of the next ``depth`` steps after the take-off (row, Xf)."""
    f1 = ahead[0]
    landed = ev.land(Xf, row[RG_TH_NEXT], f1.y)
    if landed is None:
        return -math.inf
    Xs1, foot1 = landed
    f2 = ahead[1]
    S1 = f2.x - foot1
    grid, lo, span, cg = ev.reach(Xs1, foot1, f1.y, f2.y - f1.y)
    m1 = _margin(grid, S1)
    if depth <= 1 or len(ahead) < 3 or m1 < 0.0:
        return m1
    pts = _spread(level_set_points(grid, LOOK_GRID[0], LOOK_GRID[1], S1), cg[CG_XDOT_R], N_NEXT)
    grid_rows = [(u, s) for u, s, *_ in pts]
    best = -math.inf
    ev2 = _Evaluator(cg, ev.p)
    for u, s in grid_rows:
        took = ev2.takeoff(Xs1, foot1, f1.y, lo, span, u, s)
        if took is None:
            continue
        best = max(best, _value(ev2, took[0], took[1], ahead[1:], depth - 1))
    return min(m1, best)


def plan_step_lookahead(Xs_td, foot_x, foot_y, S_ref, cg, p, ref, ahead: list[Foothold], horizon: int, *,
                        Ldd_td=math.nan, Lddd_td=math.nan, grid=GRID_SHAPE) -> tuple[StepPlan, LookInfo]:
    """step_length.plan_step_length's full plan (steps ii-v), with step iii's choice on the level
    set made by the look-ahead (module doc) over ``ahead``: the foothold this stance lands on
    (ahead[0], at S_ref), then the ones after it, as many as the horizon uses.

    ``cg``'s landing height (CG_LAND_DY) is this stance's; each following stance's is the
    difference of its footholds' heights. Fills ``ref`` and returns (plan, what was chosen).
    """
    _validate(Xs_td, foot_x, foot_y, S_ref, cg, p, ref)
    t0 = time.perf_counter()
    lo, hi = la0_bounds(Xs_td[2], cg, p)
    span = hi - lo
    n_La, n_sig = grid
    out = np.zeros((n_La * n_sig, RG_LEN))
    n_ok = reachable_grid(Xs_td, foot_x, foot_y, lo, hi, n_La, n_sig, cg, p, SLIP_ORDER, SLIP_T_SUB, SLIP_NODES,
                          out)
    if n_ok == 0:
        raise RuntimeError("no actuator policy of the grid takes off from this touch-down state")
    okg = out[:, RG_OK] > 0
    S_min, S_max = float(out[okg, RG_S].min()), float(out[okg, RG_S].max())
    t_grid = time.perf_counter()

    xd_r = cg[CG_XDOT_R]
    pts = _spread(level_set_points(out, n_La, n_sig, S_ref), xd_r, N_CANDIDATES)
    ev = _Evaluator(cg, p)
    L0 = p[P_L0]
    scored = []  # (u, sigma, u_grid, sigma_grid, value, clearance, |xd - xd_r|)
    for u, s, ug, sg, xd, _ in pts:
        took = ev.takeoff(Xs_td, foot_x, foot_y, lo, span, u, s)
        if took is None:
            continue
        row, Xf = took
        clear = row[RG_Y_APEX] - L0 - ahead[0].y_clear
        value = _value(ev, row, Xf, ahead, horizon - 1) if len(ahead) > 1 else math.inf
        scored.append((u, s, ug, sg, value, clear, abs(row[RG_XD_APEX] - xd_r)))
    t_look = time.perf_counter()

    if scored:
        clear_ok = [c for c in scored if c[5] >= CLEARANCE_MIN_M]
        pool = clear_ok or [max(scored, key=lambda c: c[5])]
        safe = [c for c in pool if c[4] >= MARGIN_ENOUGH_M]
        best = min(safe, key=lambda c: c[6]) if safe else max(pool, key=lambda c: c[4])
        x0 = np.array([best[0], best[1]])
        info = (best[4], best[5])
    else:  # no level set (or none flies): the paper's fallback, the grid point nearest in S
        miss = np.where(okg, np.abs(out[:, RG_S] - S_ref), np.inf)
        k = int(np.argmin(miss))
        x0 = np.array([k // n_sig / max(n_La - 1, 1), SIGMA_MIN + (SIGMA_MAX - SIGMA_MIN) * (k % n_sig) / max(n_sig - 1, 1)])
        info = (math.nan, math.nan)
        best = None

    scratch = np.zeros(R_LEN)
    wk = new_workspace()
    rowb = np.zeros(RG_LEN)
    counter = np.zeros(1, dtype=np.int64)
    f0 = _policy_cost(x0, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, SLIP_ORDER, SLIP_T_SUB, SLIP_NODES,
                      scratch, wk, rowb)
    if f0 >= INVALID_COST and best is not None:
        x0 = np.array([best[2], best[3]])
        f0 = _policy_cost(x0, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, SLIP_ORDER, SLIP_T_SUB, SLIP_NODES,
                          scratch, wk, rowb)
    du, ds = 0.5 / max(n_La - 1, 1), 0.5 * (SIGMA_MAX - SIGMA_MIN) / max(n_sig - 1, 1)
    _refine_core(x0, f0, du, ds, Xs_td, foot_x, foot_y, S_ref, cg, p, ref, Ldd_td, Lddd_td, lo, span,
                 SLIP_ORDER, SLIP_T_SUB, SLIP_NODES, scratch, wk, rowb, counter, False)
    t_end = time.perf_counter()
    plan = _step_plan(rowb, S_ref, S_min, S_max, abs(rowb[RG_S] - S_ref), 1e3 * (t_grid - t0),
                      1e3 * (t_end - t_look), int(counter[0]), False)
    return plan, LookInfo(margin=info[0], clearance=info[1], n_candidates=len(scored),
                          look_ms=1e3 * (t_look - t_grid))

