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
distance). Python level, since step iv is ``scipy.optimize.minimize``; everything it evaluates
is compiled.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from frankctl.control.layout import (CG_K_RAIBERT, CG_LA_ACCEL, CG_LA_FLIGHT, CG_LA_MAX, CG_LA_MIN,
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
from frankctl.planning.reference import (R_LD_TO, R_LEN, R_TAU_TO, ref_closed_form, ref_set_blend)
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
                     t_sub=SLIP_T_SUB, n_nodes=SLIP_NODES) -> StepPlan:
    """Plan the stance from touch-down state Xs_td on the foot (foot_x, foot_y) for step S_ref [m].

    Fills ``ref`` (reference.py layout) with the chosen L_lin and returns the plan. Ldd_td and
    Lddd_td (the estimated state's leg acceleration and jerk at touch-down) switch on the
    reference's start blend, as in the apex planner; leave them NaN for a pure closed form.
    ``warm`` re-plans from a previous plan's policy without the grid (for the re-plan at the
    measured touch-down); the full plan runs instead if the old policy no longer takes off, or
    if it was feasible and no longer reaches S_ref. The next foothold is assumed at foot_y.
    """
    _validate(Xs_td, foot_x, foot_y, S_ref, cg, p, ref)
    t0 = time.perf_counter()
    args = (Xs_td, foot_x, foot_y, S_ref, cg, p, ref, Ldd_td, Lddd_td, grid, order, t_sub, n_nodes)
    plan = _plan(*args, warm) if warm is not None else None
    if plan is None:
        spent = 1e3 * (time.perf_counter() - t0)
        plan = _plan(*args, None)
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
    miss = abs(row[RG_S] - S_ref)
    if warm is not None and warm.feasible and miss > S_TOL:
        return None
    _fill_ref(ref, Xs_td, row, Ldd_td, Lddd_td, cg, p)
    t2 = time.perf_counter()
    feasible = miss <= S_TOL
    return StepPlan(
        L_a0=float(row[RG_LA0]), t_s=float(row[RG_TS]), sigma=float(row[RG_SIGMA]),
        S_ref=float(S_ref), S_pred=float(row[RG_S]), feasible=bool(feasible),
        infeasible_dist=0.0 if feasible else float(miss),
        tau_to=float(row[RG_TAU_TO]), theta_to=float(row[RG_TH_TO]), thetad_to=float(row[RG_THD_TO]),
        Ld_to=float(row[RG_LD_TO]), xd_to=float(row[RG_XD_TO]), theta_td_next=float(row[RG_TH_NEXT]),
        foot_x_next=float(row[RG_X_FOOT]), t_flight=float(row[RG_T_FLIGHT]),
        y_apex=float(row[RG_Y_APEX]), xd_apex=float(row[RG_XD_APEX]),
        S_min=S_min, S_max=S_max, grid_ms=1e3 * (t1 - t0), refine_ms=1e3 * (t2 - t1),
        n_eval=n_eval, warm=warm is not None)
