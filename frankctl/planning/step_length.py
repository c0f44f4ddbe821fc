"""Step-length planning (paper Sec. V.B, steps i-v): one stance's policy for a commanded step.

i.   The touch-down angle of the coming stance comes from eq. 6 at the previous take-off
     (``touchdown_prediction``, also the flight prediction to that touch-down).
ii.  The reachable set of the stance on an (L_a0, t_s) grid, from the closed form
     (``reachable.reachable_grid``).
iii. The grid's level set S = S_ref, interpolated along grid edges, and on it the point whose
     apex forward speed is nearest xdot_r.
iv.  A bounded Nelder-Mead refinement of |S - S_ref| from that point.
v.   The policy's profile written into ``ref`` for the 4th-order PFL.

A command outside the reachable set is not an error: the plan takes the nearest reachable step
length (Nelder-Mead from the grid point nearest to it) and says so (``feasible=False`` and the
distance). Steps ii-v run in two compiled calls (``_grid_core``, ``_refine_core``: the Nelder-Mead
is scipy's, written out); the Python path with ``scipy.optimize.minimize`` stays as their reference.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numba import njit
from scipy.optimize import minimize

from frankctl.layout import (CG_K_RAIBERT, CG_LA_ACCEL, CG_LA_FLIGHT, CG_LA_MAX, CG_LA_MIN,
                                     CG_LA_SPEED, CG_LEN, CG_T_BLEND, CG_TH_MAX, CG_TH_MIN,
                                     CG_THETA0, CG_XDOT_R)
from frankctl.control.touchdown import theta_td_raibert
from frankctl.model.hybrid import touchdown_map
from frankctl.params import N_PARAMS, P_L0
from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight
from frankctl.planning.reachable import (RG_LA0, RG_LA_LIMIT, RG_LD_TO, RG_LEN, RG_OK, RG_S, RG_SIGMA,
                                         RG_T_FLIGHT, RG_TAU_TO, RG_TH_NEXT, RG_TH_TO, RG_THD_TO, RG_TS,
                                         RG_X_FOOT, RG_XD_APEX, RG_XD_TO, RG_Y_APEX, SIGMA_MAX, SIGMA_MIN,
                                         evaluate_policy, la0_bounds, reachable_grid)
from frankctl.control.reference import (R_LD_TO, R_LEN, R_TAU_TO, ref_closed_form, ref_set_blend)
from frankctl.planning.slip import (SLIP_NODES, SLIP_ORDER, SLIP_T_SUB, new_workspace, slip_profile)

GRID_SHAPE = (20, 25)        # (L_a0, sigma) points: the paper's "roughly 500"
S_TOL = 1e-4                 # [m] a plan within this of S_ref counts as reaching it
NM_TARGET = 1e-6             # [m] stop refining once this close: far below the plant's own error
NM_XATOL = 1e-6              # normalised policy coordinates
NM_FATOL = 1e-7              # [m] of step length
NM_MAXFEV = 400
INVALID_COST = 1.0           # [m] a policy that never takes off, far above any real miss


@dataclass(frozen=True)
class StepPlan:
    """The stance policy chosen for a commanded step length and what the closed form predicts.

    Times are since touch-down [s]; lengths [m]; angles [rad]; speeds [m/s].
    """

    L_a0: float              # actuator hold position
    t_s: float               # start of the thrust towards a travel limit
    sigma: float             # thrust: |sigma| = 1 right after the first move, 0 none; sign = direction
    S_ref: float             # commanded step length
    S_pred: float            # closed-form step length of the plan
    feasible: bool           # S_pred within S_TOL of S_ref
    infeasible_dist: float   # |S_pred - S_ref| when not feasible, else 0
    tau_to: float            # predicted take-off time
    theta_to: float
    thetad_to: float
    Ld_to: float
    xd_to: float             # hip forward speed just after take-off (eq. 6 input)
    theta_td_next: float     # eq. 6 angle of the next touch-down
    foot_x_next: float
    t_flight: float
    y_apex: float            # predicted apex [y, xdot] of the coming flight
    xd_apex: float
    S_min: float             # reachable step lengths on the grid (NaN for a warm re-plan)
    S_max: float
    grid_ms: float           # steps ii-iii wall time
    refine_ms: float         # steps iv-v wall time
    n_eval: int              # closed-form evaluations in the refinement
    warm: bool               # re-planned from a previous plan without the grid


def _validate(Xs_td, foot_x, foot_y, S_ref, cg, p, ref):
    for name, arr, n in (("Xs_td", Xs_td, 6), ("cg", cg, CG_LEN), ("p", p, N_PARAMS), ("ref", ref, R_LEN)):
        if not isinstance(arr, np.ndarray) or arr.dtype != np.float64 or arr.shape != (n,):
            raise ValueError(f"{name} must be a float64 array of shape ({n},)")
    if not np.all(np.isfinite(Xs_td)):
        raise ValueError(f"touch-down state is not finite: {Xs_td}")
    for name, v in (("foot_x", foot_x), ("foot_y", foot_y), ("S_ref", S_ref)):
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v}")
    L0 = p[P_L0]
    if not 0.5 * L0 < Xs_td[1] <= L0 + 1e-3:
        raise ValueError(f"touch-down leg length {Xs_td[1]:.4f} m is not near L0 = {L0:.4f} m")
    if Xs_td[4] >= 0.0:
        raise ValueError(f"touch-down leg speed {Xs_td[4]:.3f} m/s is not compressing")
    if not (cg[CG_LA_SPEED] > 0.0 and cg[CG_LA_ACCEL] > 0.0):
        raise ValueError("cg: actuator speed and acceleration must be positive")
    if not cg[CG_LA_MIN] < cg[CG_LA_MAX]:
        raise ValueError("cg: La_min must be below La_max")


def touchdown_prediction(Xf_to, ground_y, cg, p, h=2.5e-3):
    """Step i: eq. 6 at the take-off and the flight to the coming touch-down.

    Xf_to is the flight state just after take-off [x, y, theta, La, xd, yd, thetad, Lad]; the
    ground is assumed at ground_y. Returns (theta_td [rad], Xs_td, foot_x [m], t_flight [s], ok).
    """
    th_td = theta_td_raibert(cg[CG_THETA0], cg[CG_K_RAIBERT], cg[CG_XDOT_R], Xf_to[4],
                             cg[CG_TH_MIN], cg[CG_TH_MAX])
    Xf_td, t_fl, ok = predict_flight(Xf_to, th_td, cg[CG_LA_FLIGHT], ground_y, STOP_TOUCHDOWN, h, 3.0, cg, p)
    Xs_td = np.empty(6)
    foot_x = touchdown_map(Xf_td, p, Xs_td)
    return th_td, Xs_td, foot_x, t_fl, bool(ok)


def _crossing_start(out, n_La, n_sig, S_ref, xd_r):
    """Step iii: the point of the grid's S = S_ref level set with apex speed nearest xd_r.

    Returns (u, sigma, u_grid, sigma_grid, reached): the interpolated start in normalised L_a0
    and sigma, and the valid grid point of its edge nearer in S (the fallback should the
    interpolated policy itself not take off). reached is False when S_ref is not bracketed
    anywhere; the start is then the grid point nearest in S.
    """
    S = out[:, RG_S].reshape(n_La, n_sig)
    xd = out[:, RG_XD_APEX].reshape(n_La, n_sig)
    ok = (out[:, RG_OK] > 0).reshape(n_La, n_sig)
    d = np.where(ok, S - S_ref, np.nan)
    u_axis = np.linspace(0.0, 1.0, n_La)[:, None] * np.ones((1, n_sig))
    s_axis = np.ones((n_La, 1)) * np.linspace(SIGMA_MIN, SIGMA_MAX, n_sig)[None, :]
    best = None
    best_cost = np.inf
    for axis in (0, 1):
        sl_a = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
        sl_b = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
        da, db = d[sl_a], d[sl_b]
        with np.errstate(invalid="ignore"):
            hit = (da * db <= 0.0) & (da != db)
        if not hit.any():
            continue
        f = np.where(hit, da / np.where(hit, da - db, 1.0), 0.0)
        xd_c = xd[sl_a] + f * (xd[sl_b] - xd[sl_a])
        cost = np.where(hit, np.abs(xd_c - xd_r), np.inf)
        k = np.unravel_index(np.argmin(cost), cost.shape)
        if cost[k] < best_cost:
            ua, ub = u_axis[sl_a][k], u_axis[sl_b][k]
            sa, sb = s_axis[sl_a][k], s_axis[sl_b][k]
            near_a = abs(da[k]) <= abs(db[k])
            best_cost = cost[k]
            best = (ua + f[k] * (ub - ua), sa + f[k] * (sb - sa), ua if near_a else ub, sa if near_a else sb)
    if best is not None:
        return best[0], best[1], best[2], best[3], True
    # infeasible: the grid point nearest in step length, the one nearest xd_r among equals
    miss = np.where(ok, np.abs(d), np.inf)
    k = np.unravel_index(np.argmin(miss + 1e-9 * np.abs(np.nan_to_num(xd - xd_r))), miss.shape)
    return u_axis[k], s_axis[k], u_axis[k], s_axis[k], False


@njit(cache=True)
def _fill_ref(ref, Xs_td, row, Ldd_td, Lddd_td, cg, p):
    """Step v: the evaluated policy's profile in ``ref`` for PFL, with the apex planner's start blend."""
    tau_to = row[RG_TAU_TO]
    slip_profile(ref, Xs_td[1], Xs_td[4], Xs_td[2], row[RG_LA0], row[RG_TS], cg[CG_LA_SPEED],
                 cg[CG_LA_ACCEL], row[RG_LA_LIMIT], p)
    if math.isfinite(Ldd_td) and math.isfinite(Lddd_td):
        _, _, Ldd0, Lddd0, _ = ref_closed_form(ref, 0.0)
        # the blend must be over well before take-off, where the plan's take-off state is read
        ref_set_blend(ref, min(cg[CG_T_BLEND], 0.6 * tau_to), 0.0, 0.0, Ldd_td - Ldd0, Lddd_td - Lddd0)
    ref[R_TAU_TO] = tau_to
    ref[R_LD_TO] = row[RG_LD_TO]


def plan_step_length(Xs_td, foot_x, foot_y, S_ref, cg, p, ref, *, Ldd_td=math.nan, Lddd_td=math.nan,
                     warm: StepPlan | None = None, grid=GRID_SHAPE, order=SLIP_ORDER,
                     t_sub=SLIP_T_SUB, n_nodes=SLIP_NODES, compiled: bool = True) -> StepPlan:
    """Plan the stance from touch-down state Xs_td on the foot (foot_x, foot_y) for step S_ref [m].

    Fills ``ref`` (reference.py layout) with the chosen L_lin and returns the plan. Ldd_td and
    Lddd_td (the estimated state's leg acceleration and jerk at touch-down) switch on the
    reference's start blend, as in the apex planner; leave them NaN for a pure closed form.
    ``warm`` re-plans from a previous plan's policy without the grid (for the re-plan at the
    measured touch-down); the full plan runs instead if the old policy no longer takes off, or
    if it was feasible and no longer reaches S_ref. The next foothold is assumed at foot_y.
    ``compiled=False`` runs the Python path (scipy's Nelder-Mead): the reference the compiled
    one is tested and benchmarked against.
    """
    _validate(Xs_td, foot_x, foot_y, S_ref, cg, p, ref)
    t0 = time.perf_counter()
    args = (Xs_td, foot_x, foot_y, S_ref, cg, p, ref, Ldd_td, Lddd_td, grid, order, t_sub, n_nodes)
    plan_fn = _plan_compiled if compiled else _plan
    plan = plan_fn(*args, warm) if warm is not None else None
    if plan is None:
        spent = 1e3 * (time.perf_counter() - t0)
        plan = plan_fn(*args, None)
        if warm is not None:  # the failed warm attempt counts as refinement time
            plan = replace(plan, refine_ms=plan.refine_ms + spent)
    return plan


def _plan(Xs_td, foot_x, foot_y, S_ref, cg, p, ref, Ldd_td, Lddd_td, grid, order, t_sub, n_nodes, warm):
    """One attempt at steps ii-v; None when a warm start does not serve (see plan_step_length)."""
    t0 = time.perf_counter()
    lo, hi = la0_bounds(Xs_td[2], cg, p)
    span = hi - lo
    n_La, n_sig = grid
    scratch = np.zeros(R_LEN)
    wk = new_workspace()
    row = np.zeros(RG_LEN)
    n_eval = 0

    def cost(x):
        nonlocal n_eval
        n_eval += 1
        ok = evaluate_policy(Xs_td, foot_x, foot_y, lo + x[0] * span, x[1], cg, p, order, t_sub, n_nodes,
                             scratch, wk, row)
        return abs(row[RG_S] - S_ref) if ok else INVALID_COST

    S_min = S_max = math.nan
    if warm is None:
        out = np.zeros((n_La * n_sig, RG_LEN))
        reachable_grid(Xs_td, foot_x, foot_y, lo, hi, n_La, n_sig, cg, p, order, t_sub, n_nodes, out)
        okg = out[:, RG_OK] > 0
        if not okg.any():
            raise RuntimeError("no actuator policy of the grid takes off from this touch-down state")
        S_min, S_max = float(out[okg, RG_S].min()), float(out[okg, RG_S].max())
        u0, s0, u_g, s_g, _ = _crossing_start(out, n_La, n_sig, S_ref, cg[CG_XDOT_R])
        x0 = np.array([u0, s0])
        f0 = cost(x0)
        if f0 >= INVALID_COST:  # the interpolated start falls where the profile does not fit
            x0 = np.array([u_g, s_g])
            f0 = cost(x0)
        du, ds = 0.5 / max(n_La - 1, 1), 0.5 * (SIGMA_MAX - SIGMA_MIN) / max(n_sig - 1, 1)
    else:
        x0 = np.array([min(max((warm.L_a0 - lo) / span, 0.0), 1.0) if span > 0 else 0.0, warm.sigma])
        f0 = cost(x0)
        if f0 >= INVALID_COST:
            return None
        du, ds = 0.1 / max(n_La - 1, 1), 0.1 * (SIGMA_MAX - SIGMA_MIN) / max(n_sig - 1, 1)
    t1 = time.perf_counter()

    x = x0
    if f0 >= NM_TARGET:
        # the first simplex spans about half a grid cell (a tenth when warm), stepping inwards
        # at the bounds
        simplex = np.array([x0, x0 + [du if x0[0] + du <= 1.0 else -du, 0.0],
                            x0 + [0.0, ds if x0[1] + ds <= SIGMA_MAX else -ds]])
        if span <= 0.0:
            simplex[1] = [x0[0], min(max(x0[1] + 0.5 * ds, SIGMA_MIN), SIGMA_MAX)]

        def reached(intermediate_result):
            # J = |S - S_ref| has a whole curve of minima; any point of it within NM_TARGET will do
            if intermediate_result.fun < NM_TARGET:
                raise StopIteration

        res = minimize(cost, x0, method="Nelder-Mead", bounds=[(0.0, 1.0), (SIGMA_MIN, SIGMA_MAX)],
                       callback=reached, options=dict(initial_simplex=simplex, xatol=NM_XATOL,
                                                      fatol=NM_FATOL, maxfev=NM_MAXFEV))
        if res.fun <= f0:
            x = res.x
    ok = evaluate_policy(Xs_td, foot_x, foot_y, lo + x[0] * span, x[1], cg, p, order, t_sub, n_nodes,
                         scratch, wk, row)
    if not ok:
        if warm is None:
            raise RuntimeError("the refined step-length policy does not take off")
        return None
    miss = abs(row[RG_S] - S_ref)
    if warm is not None and warm.feasible and miss > S_TOL:
        return None
    _fill_ref(ref, Xs_td, row, Ldd_td, Lddd_td, cg, p)
    t2 = time.perf_counter()
    return _step_plan(row, S_ref, S_min, S_max, miss, 1e3 * (t1 - t0), 1e3 * (t2 - t1), n_eval, warm is not None)


# --------------------------------------------------------------------------- compiled path
# Steps ii-v without leaving compiled code: the grid's level-set start (``_crossing_start``)
# and the Nelder-Mead refinement (scipy's bounded, non-adaptive algorithm, operation for
# operation, so the compiled plan chooses the same policy; tests/planning/test_step_length_compiled.py
# holds it to the Python path). The Python path above stays as the reference.

@njit(cache=True)
def _crossing_start_nb(out, n_La, n_sig, S_ref, xd_r, u_lin, s_lin):
    """``_crossing_start`` compiled: (u, sigma, u_grid, sigma_grid, reached).

    u_lin, s_lin are np.linspace's axes (passed in so the values are numpy's own).
    """
    best_cost = np.inf
    bu = bs = bug = bsg = 0.0
    found = False
    for axis in range(2):
        na = n_La - 1 if axis == 0 else n_La
        ns = n_sig if axis == 0 else n_sig - 1
        c_best = np.inf
        kb_a = kb_b = -1
        f_best = 0.0
        # argmin over the C-ordered sliced array: the first strict minimum wins
        for i in range(na):
            for j in range(ns):
                ia = i * n_sig + j
                ib = (i + 1) * n_sig + j if axis == 0 else i * n_sig + j + 1
                if not (out[ia, RG_OK] > 0 and out[ib, RG_OK] > 0):
                    continue
                da = out[ia, RG_S] - S_ref
                db = out[ib, RG_S] - S_ref
                if not (da * db <= 0.0 and da != db):
                    continue
                f = da / (da - db)
                xa, xb = out[ia, RG_XD_APEX], out[ib, RG_XD_APEX]
                c = abs(xa + f * (xb - xa) - xd_r)
                if c < c_best:
                    c_best, kb_a, kb_b, f_best = c, ia, ib, f
        if kb_a < 0:
            continue
        if c_best < best_cost:
            ia, ib, f = kb_a, kb_b, f_best
            ua, ub = u_lin[ia // n_sig], u_lin[ib // n_sig]
            sa, sb = s_lin[ia % n_sig], s_lin[ib % n_sig]
            da = out[ia, RG_S] - S_ref
            db = out[ib, RG_S] - S_ref
            near_a = abs(da) <= abs(db)
            best_cost = c_best
            bu, bs = ua + f * (ub - ua), sa + f * (sb - sa)
            bug, bsg = (ua, sa) if near_a else (ub, sb)
            found = True
    if found:
        return bu, bs, bug, bsg, True
    # ties keep the first index, as np.argmin does
    k = 0
    m_best = np.inf
    for i in range(n_La * n_sig):
        if out[i, RG_OK] > 0:
            e = out[i, RG_XD_APEX] - xd_r
            e = 0.0 if e != e else e
            v = abs(out[i, RG_S] - S_ref) + 1e-9 * abs(e)
            if v < m_best:
                m_best, k = v, i
    return u_lin[k // n_sig], s_lin[k % n_sig], u_lin[k // n_sig], s_lin[k % n_sig], False


@njit(cache=True)
def _policy_cost(x, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub, n_nodes, scratch, wk, row):
    ok = evaluate_policy(Xs_td, foot_x, foot_y, lo + x[0] * span, x[1], cg, p, order, t_sub, n_nodes,
                         scratch, wk, row)
    return abs(row[RG_S] - S_ref) if ok else INVALID_COST


@njit(cache=True)
def _clip2(x, lb0, ub0, lb1, ub1):
    x[0] = min(max(x[0], lb0), ub0)
    x[1] = min(max(x[1], lb1), ub1)


@njit(cache=True)
def _sort3(sim, fsim):
    """Stable sort of the simplex by value (numpy's argsort of 3 items is an insertion sort)."""
    for i in range(1, 3):
        j = i
        while j > 0 and fsim[j] < fsim[j - 1]:
            fsim[j], fsim[j - 1] = fsim[j - 1], fsim[j]
            for c in range(2):
                sim[j, c], sim[j - 1, c] = sim[j - 1, c], sim[j, c]
            j -= 1


@njit(cache=True)
def _nelder_mead(sim0, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub, n_nodes,
                 scratch, wk, row, counter):
    """scipy.optimize.minimize(method="Nelder-Mead", bounds=[(0, 1), (SIGMA_MIN, SIGMA_MAX)]) with
    the callback that stops below NM_TARGET, on the policy cost; returns (x, fun).

    ``counter[0]`` counts cost evaluations (the Python path's n_eval).
    """
    lb0, ub0, lb1, ub1 = 0.0, 1.0, SIGMA_MIN, SIGMA_MAX
    sim = sim0.copy()
    for k in range(3):
        if sim[k, 0] > ub0:
            sim[k, 0] = 2.0 * ub0 - sim[k, 0]
        if sim[k, 1] > ub1:
            sim[k, 1] = 2.0 * ub1 - sim[k, 1]
        _clip2(sim[k], lb0, ub0, lb1, ub1)
    fsim = np.full(3, np.inf)
    fcalls = 0
    for k in range(3):
        if fcalls >= NM_MAXFEV:
            break
        fcalls += 1
        fsim[k] = _policy_cost(sim[k], Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub,
                               n_nodes, scratch, wk, row)
    _sort3(sim, fsim)
    xr = np.empty(2)
    xe = np.empty(2)
    xc = np.empty(2)
    xbar = np.empty(2)
    while fcalls < NM_MAXFEV:
        dx = 0.0
        df = 0.0
        for k in range(1, 3):
            for c in range(2):
                dx = max(dx, abs(sim[k, c] - sim[0, c]))
            df = max(df, abs(fsim[0] - fsim[k]))
        if dx <= NM_XATOL and df <= NM_FATOL:
            break
        for c in range(2):
            xbar[c] = (sim[0, c] + sim[1, c]) / 2.0
            xr[c] = 2.0 * xbar[c] - 1.0 * sim[2, c]
        _clip2(xr, lb0, ub0, lb1, ub1)
        # every evaluation first checks the budget, as scipy's wrapper does (then skips the rest)
        while True:
            if fcalls >= NM_MAXFEV:
                break
            fcalls += 1
            fxr = _policy_cost(xr, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub, n_nodes,
                               scratch, wk, row)
            if fxr < fsim[0]:
                for c in range(2):
                    xe[c] = 3.0 * xbar[c] - 2.0 * sim[2, c]
                _clip2(xe, lb0, ub0, lb1, ub1)
                if fcalls >= NM_MAXFEV:
                    break
                fcalls += 1
                fxe = _policy_cost(xe, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub,
                                   n_nodes, scratch, wk, row)
                if fxe < fxr:
                    sim[2, 0], sim[2, 1], fsim[2] = xe[0], xe[1], fxe
                else:
                    sim[2, 0], sim[2, 1], fsim[2] = xr[0], xr[1], fxr
            elif fxr < fsim[1]:
                sim[2, 0], sim[2, 1], fsim[2] = xr[0], xr[1], fxr
            else:
                doshrink = False
                if fxr < fsim[2]:
                    for c in range(2):
                        xc[c] = 1.5 * xbar[c] - 0.5 * sim[2, c]
                    _clip2(xc, lb0, ub0, lb1, ub1)
                    if fcalls >= NM_MAXFEV:
                        break
                    fcalls += 1
                    fxc = _policy_cost(xc, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub,
                                       n_nodes, scratch, wk, row)
                    if fxc <= fxr:
                        sim[2, 0], sim[2, 1], fsim[2] = xc[0], xc[1], fxc
                    else:
                        doshrink = True
                else:
                    for c in range(2):
                        xc[c] = 0.5 * xbar[c] + 0.5 * sim[2, c]
                    _clip2(xc, lb0, ub0, lb1, ub1)
                    if fcalls >= NM_MAXFEV:
                        break
                    fcalls += 1
                    fxcc = _policy_cost(xc, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub,
                                        n_nodes, scratch, wk, row)
                    if fxcc < fsim[2]:
                        sim[2, 0], sim[2, 1], fsim[2] = xc[0], xc[1], fxcc
                    else:
                        doshrink = True
                if doshrink:
                    for j in range(1, 3):
                        for c in range(2):
                            sim[j, c] = sim[0, c] + 0.5 * (sim[j, c] - sim[0, c])
                        _clip2(sim[j], lb0, ub0, lb1, ub1)
                        if fcalls >= NM_MAXFEV:
                            break
                        fcalls += 1
                        fsim[j] = _policy_cost(sim[j], Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order,
                                               t_sub, n_nodes, scratch, wk, row)
            break
        _sort3(sim, fsim)
        if fsim[0] < NM_TARGET:  # the callback's stop
            break
    counter[0] += fcalls
    return sim[0].copy(), fsim[0]


@njit(cache=True)
def _grid_core(Xs_td, foot_x, foot_y, S_ref, cg, p, lo, hi, n_La, n_sig, order, t_sub, n_nodes, out,
               u_lin, s_lin, scratch, wk, row, counter, x0):
    """Steps ii-iii compiled: the grid into ``out`` and the refinement's start into x0.

    Returns (n_valid, S_min, S_max, f0); f0 is the cost at x0 (the level-set start, or its grid
    point when the interpolated policy does not take off)."""
    n_ok = reachable_grid(Xs_td, foot_x, foot_y, lo, hi, n_La, n_sig, cg, p, order, t_sub, n_nodes, out)
    if n_ok == 0:
        return 0, np.nan, np.nan, np.nan
    S_min, S_max = np.inf, -np.inf
    for i in range(n_La * n_sig):
        if out[i, RG_OK] > 0:
            S_min = min(S_min, out[i, RG_S])
            S_max = max(S_max, out[i, RG_S])
    u0, s0, u_g, s_g, _ = _crossing_start_nb(out, n_La, n_sig, S_ref, cg[CG_XDOT_R], u_lin, s_lin)
    span = hi - lo
    x0[0], x0[1] = u0, s0
    counter[0] += 1
    f0 = _policy_cost(x0, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub, n_nodes, scratch, wk, row)
    if f0 >= INVALID_COST:  # the interpolated start falls where the profile does not fit
        x0[0], x0[1] = u_g, s_g
        counter[0] += 1
        f0 = _policy_cost(x0, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub, n_nodes,
                          scratch, wk, row)
    return n_ok, S_min, S_max, f0


@njit(cache=True)
def _refine_core(x0, f0, du, ds, Xs_td, foot_x, foot_y, S_ref, cg, p, ref, Ldd_td, Lddd_td, lo, span,
                 order, t_sub, n_nodes, scratch, wk, row, counter, warm_feasible):
    """Steps iv-v compiled: Nelder-Mead from x0 (cost f0), the final policy into ``row`` and ``ref``.

    Returns False (ref untouched) when a warm start that was feasible no longer reaches S_ref."""
    x = x0
    if f0 >= NM_TARGET:
        # the first simplex spans about half a grid cell (a tenth when warm), stepping inwards
        # at the bounds
        sim = np.empty((3, 2))
        sim[0, 0], sim[0, 1] = x0[0], x0[1]
        sim[1, 0], sim[1, 1] = x0[0] + (du if x0[0] + du <= 1.0 else -du), x0[1] + 0.0
        sim[2, 0], sim[2, 1] = x0[0] + 0.0, x0[1] + (ds if x0[1] + ds <= SIGMA_MAX else -ds)
        if span <= 0.0:
            sim[1, 0], sim[1, 1] = x0[0], min(max(x0[1] + 0.5 * ds, SIGMA_MIN), SIGMA_MAX)
        xm, fm = _nelder_mead(sim, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub, n_nodes,
                              scratch, wk, row, counter)
        if fm <= f0:
            x = xm
    if not evaluate_policy(Xs_td, foot_x, foot_y, lo + x[0] * span, x[1], cg, p, order, t_sub, n_nodes,
                           scratch, wk, row):
        return False  # a policy that no longer takes off is no plan (cold: _plan_compiled raises)
    miss = abs(row[RG_S] - S_ref)
    if warm_feasible and miss > S_TOL:
        return False
    _fill_ref(ref, Xs_td, row, Ldd_td, Lddd_td, cg, p)
    return True


def _plan_compiled(Xs_td, foot_x, foot_y, S_ref, cg, p, ref, Ldd_td, Lddd_td, grid, order, t_sub, n_nodes,
                   warm):
    """``_plan`` with steps ii-v in two compiled calls (one per timed part); the same plan."""
    t0 = time.perf_counter()
    lo, hi = la0_bounds(Xs_td[2], cg, p)
    span = hi - lo
    n_La, n_sig = grid
    scratch = np.zeros(R_LEN)
    wk = new_workspace()
    row = np.zeros(RG_LEN)
    counter = np.zeros(1, dtype=np.int64)
    x0 = np.zeros(2)
    S_min = S_max = math.nan
    if warm is None:
        out = np.zeros((n_La * n_sig, RG_LEN))
        n_ok, S_min, S_max, f0 = _grid_core(Xs_td, foot_x, foot_y, S_ref, cg, p, lo, hi, n_La, n_sig, order,
                                            t_sub, n_nodes, out, np.linspace(0.0, 1.0, n_La),
                                            np.linspace(SIGMA_MIN, SIGMA_MAX, n_sig), scratch, wk, row,
                                            counter, x0)
        if n_ok == 0:
            raise RuntimeError("no actuator policy of the grid takes off from this touch-down state")
        S_min, S_max = float(S_min), float(S_max)
        du, ds = 0.5 / max(n_La - 1, 1), 0.5 * (SIGMA_MAX - SIGMA_MIN) / max(n_sig - 1, 1)
    else:
        x0[0] = min(max((warm.L_a0 - lo) / span, 0.0), 1.0) if span > 0 else 0.0
        x0[1] = warm.sigma
        counter[0] += 1
        f0 = _policy_cost(x0, Xs_td, foot_x, foot_y, S_ref, lo, span, cg, p, order, t_sub, n_nodes, scratch,
                          wk, row)
        if f0 >= INVALID_COST:
            return None
        du, ds = 0.1 / max(n_La - 1, 1), 0.1 * (SIGMA_MAX - SIGMA_MIN) / max(n_sig - 1, 1)
    t1 = time.perf_counter()
    if not _refine_core(x0, f0, du, ds, Xs_td, foot_x, foot_y, S_ref, cg, p, ref, Ldd_td, Lddd_td, lo, span,
                        order, t_sub, n_nodes, scratch, wk, row, counter, warm is not None and warm.feasible):
        if warm is None:
            # (cold, the only False is a policy that does not take off) the refinement starts at a
            # grid point that takes off and keeps only lower costs, so this is a bug, not a robot
            # state: say so rather than plan on a stale row
            raise RuntimeError("the refined step-length policy does not take off")
        return None
    t2 = time.perf_counter()
    return _step_plan(row, S_ref, S_min, S_max, abs(row[RG_S] - S_ref), 1e3 * (t1 - t0), 1e3 * (t2 - t1),
                      int(counter[0]), warm is not None)


def _step_plan(row, S_ref, S_min, S_max, miss, grid_ms, refine_ms, n_eval, warm) -> StepPlan:
    """The StepPlan of a refined grid row (both paths, Python and compiled, end here)."""
    feasible = miss <= S_TOL
    return StepPlan(
        L_a0=float(row[RG_LA0]), t_s=float(row[RG_TS]), sigma=float(row[RG_SIGMA]),
        S_ref=float(S_ref), S_pred=float(row[RG_S]), feasible=bool(feasible),
        infeasible_dist=0.0 if feasible else float(miss),
        tau_to=float(row[RG_TAU_TO]), theta_to=float(row[RG_TH_TO]), thetad_to=float(row[RG_THD_TO]),
        Ld_to=float(row[RG_LD_TO]), xd_to=float(row[RG_XD_TO]), theta_td_next=float(row[RG_TH_NEXT]),
        foot_x_next=float(row[RG_X_FOOT]), t_flight=float(row[RG_T_FLIGHT]),
        y_apex=float(row[RG_Y_APEX]), xd_apex=float(row[RG_XD_APEX]),
        S_min=S_min, S_max=S_max, grid_ms=grid_ms, refine_ms=refine_ms, n_eval=n_eval, warm=warm)
