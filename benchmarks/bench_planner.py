"""Planner speed (apex plan, paper Sec. IV; step-length plan, Sec. V) and the closed form's accuracy.

    python benchmarks/bench_planner.py [--repeat 50] [--rounds 3] [--ivp-rtol 1e-8] [--accuracy]
                                       [--baseline 6be09a3 | --no-baseline]

First the targets of issue 15, this tree beside the previous code path (frankctl at
--baseline, from its own git archive in a fresh interpreter, timed by the same snippet; the two
trees take turns for --rounds rounds and each figure is the median over the rounds of the
round's median, so a burst of load from other work on a shared machine moves one round, not
the table): the apex plan (plan_apex from the predicted touch-down, model_exact
energy, cold and warm-started), one candidate of the model touch-down law (flight prediction +
apex plan + apex speed), the 500-point grid, and the whole step-length plan; and the
step-length plan's Python path (scipy's Nelder-Mead) beside its compiled path in this process.

Scenario: Fig. 7 (theta0 = -3 deg, xdot_r = 0.4 m/s, configs/apex_height.yaml otherwise), the
touch-down after an apex of 0.62 m at 0.4 m/s. Prints, warm (numba compiled or loaded from its
cache before any timing; median and best of --repeat runs):

- the 500-point (L_a0, t_s) reachable grid from the closed form (target < 2.5 ms);
- the whole plan, grid + Nelder-Mead + reference, for feasible commands (target < 20 ms),
  and the warm re-plan the loop runs at the measured touch-down;
- the same grid with the stance integrated point by point by solve_ivp (the template at
  --ivp-rtol; the same closed-form flight), and the ratio.

--accuracy adds the tables of docs/slip.md: take-off angle and rate of the closed form against
the template integrated at rtol 1e-10 over the whole grid, for series orders 0-3, three
touch-down states; and the flight back-solve against predict_flight.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _baseline  # noqa: E402

from frankctl.config.load import load_experiment
from frankctl.layout import CG_LA_ACCEL, CG_LA_FLIGHT, CG_LA_SPEED
from frankctl.build import controller_array
from frankctl.model.hybrid import takeoff_map, touchdown_map
from frankctl.params import P_L0
from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight
from frankctl.planning.reachable import (PT_NO_ROOM, PT_NO_TAKEOFF, RG_LA0, RG_LA_LIMIT, RG_LD_TO, RG_LEN,
                                         RG_OK, RG_S, RG_TH_NEXT, RG_TH_TO, RG_THD_TO, RG_TS, RG_X_FOOT,
                                         flight_backsolve, integrate_flight, la0_bounds,
                                         reachable_grid_default)
from frankctl.control.reference import MAX_SEG, new_ref
from frankctl.planning.slip import (SLIP_NODES, SLIP_T_SUB, integrate_template, new_workspace, slip_profile,
                                    slip_stance)
from frankctl.planning.step_length import GRID_SHAPE, plan_step_length

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "apex_height.yaml"
FIG7 = ["touchdown.theta0_deg=-3", "touchdown.xdot_r=0.4", "initial.xdot=0.4"]


def scenario(y_apex=0.62, xd=0.4, theta_td_deg=-3.0):
    """(cg, p, Xs_td, foot_x): the touch-down after a flight from the apex (0, y_apex) at xd."""
    cfg, _ = load_experiment(CONFIG, FIG7)
    cg, p = controller_array(cfg), cfg.robot.to_array()
    th = math.radians(theta_td_deg)
    Xf = np.array([0.0, y_apex, th, cg[CG_LA_FLIGHT], xd, 0.0, 0.0, 0.0])
    Xf_td, _, _ = predict_flight(Xf, th, cg[CG_LA_FLIGHT], 0.0, STOP_TOUCHDOWN, 2.5e-4, 3.0, cg, p)
    Xs = np.empty(6)
    foot_x = touchdown_map(Xf_td, p, Xs)
    return cg, p, Xs, foot_x


def _timed(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts)), 1e3 * min(ts)


def ivp_grid(out, Xs, foot_x, cg, p, rtol):
    """The grid's stances integrated by solve_ivp (template), flights by the same back-solve.

    Returns rows (tau_TO, theta_TO, thetad_TO, Ld_TO, S) for the closed form's valid points.
    """
    ref = new_ref()
    atol = 1e-12 if rtol < 1e-9 else 1e-3 * rtol
    rows = []
    for r in out[out[:, RG_OK] > 0]:
        slip_profile(ref, Xs[1], Xs[4], Xs[2], r[RG_LA0], r[RG_TS], cg[CG_LA_SPEED], cg[CG_LA_ACCEL],
                     r[RG_LA_LIMIT], p)
        tau, th, thd, Ld = integrate_template(ref, Xs, p, rtol=rtol, atol=atol)
        Xf = np.empty(8)
        takeoff_map(np.array([th, p[P_L0], 0.0, thd, Ld, 0.0]), foot_x, 0.0, p, Xf)
        x_foot = flight_backsolve(Xf, 0.0, r[RG_TH_NEXT], cg, p)[0]
        rows.append((tau, th, thd, Ld, x_foot - foot_x))
    return np.array(rows)


def accuracy_tables(n_La, n_sig):
    print("\nClosed form vs the template integrated by solve_ivp (rtol 1e-10), whole grid:")
    print("| touch-down | order | theta_TO err median / max [deg] | thetad_TO err median / max [rad/s] |")
    print("|---|---|---|---|")
    for y_apex, xd, th_deg in ((0.62, 0.4, -3.0), (0.66, 0.5, -6.0), (0.60, 0.3, -1.5)):
        cg, p, Xs, foot_x = scenario(y_apex, xd, th_deg)
        lo, hi = la0_bounds(Xs[2], cg, p)
        out = np.zeros((n_La * n_sig, RG_LEN))
        reachable_grid_default(Xs, foot_x, 0.0, lo, hi, n_La, n_sig, cg, p, out)
        ok = out[:, RG_OK] > 0
        ex = ivp_grid(out, Xs, foot_x, cg, p, 1e-10)
        ref, wk = new_ref(), new_workspace()
        for order in (0, 1, 2, 3):
            e = []
            for r, x in zip(out[ok], ex):
                res = slip_stance(ref, Xs[1], Xs[4], Xs[2], Xs[0], Xs[3], r[RG_LA0], r[RG_TS], cg[CG_LA_SPEED],
                                  cg[CG_LA_ACCEL], r[RG_LA_LIMIT], 0.4, order, SLIP_T_SUB, SLIP_NODES, p, wk)
                e.append((math.degrees(abs(res[1] - x[1])), abs(res[2] - x[2])))
            e = np.array(e)
            label = f"apex {y_apex} m, {xd} m/s, theta_TD {th_deg} deg ({ok.sum()} pts)"
            print(f"| {label} | {order} | {np.median(e[:, 0]):.4f} / {e[:, 0].max():.4f} | "
                  f"{np.median(e[:, 1]):.5f} / {e[:, 1].max():.5f} |")
    print("\nFlight back-solve (closed form) vs the flight integrated numerically, nominal grid:")
    cg, p, Xs, foot_x = scenario()
    lo, hi = la0_bounds(Xs[2], cg, p)
    out = np.zeros((n_La * n_sig, RG_LEN))
    reachable_grid_default(Xs, foot_x, 0.0, lo, hi, n_La, n_sig, cg, p, out)
    keys = ("solve_ivp, continuous servo", "predict_flight, 1 ms hold", "predict_flight, 0.25 ms hold")
    err = {k: [] for k in keys}
    for r in out[out[:, RG_OK] > 0]:
        Xf = np.empty(8)
        takeoff_map(np.array([r[RG_TH_TO], p[P_L0], 0.0, r[RG_THD_TO], r[RG_LD_TO], 0.0]), foot_x, 0.0, p, Xf)
        err[keys[0]].append(abs(r[RG_X_FOOT] - integrate_flight(Xf, r[RG_TH_NEXT], 0.0, cg, p)))
        for h, key in ((1e-3, keys[1]), (2.5e-4, keys[2])):
            Xf_td, _, _ = predict_flight(Xf, r[RG_TH_NEXT], cg[CG_LA_FLIGHT], 0.0, STOP_TOUCHDOWN, h, 3.0,
                                         cg, p)
            err[key].append(abs(r[RG_X_FOOT] - touchdown_map(Xf_td, p, np.empty(6))))
    for key, e in err.items():
        e = 1e3 * np.array(e)
        print(f"  next foothold vs {key}: median {np.median(e):.5f} mm, max {e.max():.5f} mm ({len(e)} points)")


# Runs in either tree: only APIs both have.
TARGETS = r'''
import json, math, time
import numpy as np
from frankctl.config.load import load_experiment
from frankctl import layout as lay
from frankctl.control.pfl import pfl_terms
from frankctl.build import controller_array
from frankctl.model.hybrid import touchdown_map
from frankctl.planning.apex import plan_apex
from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight
from frankctl.planning.hop import plan_for_theta
from frankctl.planning.reachable import RG_LEN, RG_OK, RG_S, la0_bounds, reachable_grid_default
from frankctl.control.reference import new_ref
from frankctl.planning.step_length import plan_step_length
R = %(repeat)d
def timed(fn):
    fn()
    ts = []
    for _ in range(R):
        t0 = time.perf_counter(); fn(); ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))
out = {}
# apex plan: the nominal config's predicted touch-down from the start apex
cfg, _ = load_experiment("configs/apex_height.yaml", [])
cg, p = controller_array(cfg), cfg.robot.to_array()
th = -0.07
Xf = np.array([0.0, 0.62, th, cg[lay.CG_LA_FLIGHT], 0.42, 0.0, 0.0, 0.0])
Xf_td, _, _ = predict_flight(Xf, th, cg[lay.CG_LA_FLIGHT], 0.0, STOP_TOUCHDOWN, 2.5e-3, 3.0, cg, p)
Xs = np.empty(6); fx = touchdown_map(Xf_td, p, Xs)
_, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], cg, p)
ref = new_ref()
dLa, _, slope = plan_apex(ref, Xs, fx, 0.0, 0.62, 0.0, 0.0, Ldd, Lddd, cg, p)
out["apex_cold"] = timed(lambda: plan_apex(ref, Xs, fx, 0.0, 0.62, 0.0, 0.0, Ldd, Lddd, cg, p))
out["apex_warm"] = timed(lambda: plan_apex(ref, Xs, fx, 0.0, 0.64, dLa, slope, Ldd, Lddd, cg, p))
est = np.zeros(lay.E_LEN)
from frankctl.estimation import estimator_init
estimator_init(est, Xf, 0.0, p)
out["law_candidate"] = timed(lambda: plan_for_theta(est, ref, cg, p, th, 0.64, dLa, slope, True))
# step-length plan: Fig. 7's touch-down (benchmarks/bench_planner.py scenario)
cfg, _ = load_experiment("configs/apex_height.yaml", ["touchdown.theta0_deg=-3", "touchdown.xdot_r=0.4",
                                                     "initial.xdot=0.4"])
cg, p = controller_array(cfg), cfg.robot.to_array()
th = math.radians(-3.0)
Xf = np.array([0.0, 0.62, th, cg[lay.CG_LA_FLIGHT], 0.4, 0.0, 0.0, 0.0])
Xf_td, _, _ = predict_flight(Xf, th, cg[lay.CG_LA_FLIGHT], 0.0, STOP_TOUCHDOWN, 2.5e-4, 3.0, cg, p)
Xs = np.empty(6); fx = touchdown_map(Xf_td, p, Xs)
lo, hi = la0_bounds(Xs[2], cg, p)
g = np.zeros((500, RG_LEN))
out["grid"] = timed(lambda: reachable_grid_default(Xs, fx, 0.0, lo, hi, 20, 25, cg, p, g))
ok = g[:, RG_OK] > 0
S_lo, S_hi = g[ok, RG_S].min(), g[ok, RG_S].max()
cmds = np.linspace(S_lo + 0.1 * (S_hi - S_lo), S_hi - 0.1 * (S_hi - S_lo), 7)
out["plan"] = float(np.median([timed(lambda: plan_step_length(Xs, fx, 0.0, float(S), cg, p, ref)) for S in cmds]))
print(json.dumps(out))
'''
TARGET_MS = {"apex_cold": 0.2, "apex_warm": 0.2, "grid": 1.0, "plan": 1.5}
LABELS = {"apex_cold": "apex plan (model_exact), no warm start", "apex_warm": "apex plan, warm-started",
          "law_candidate": "model law candidate (flight + apex plan + speed)", "grid": "reachable grid, 500 points",
          "plan": "whole step-length plan (grid + refine + ref)"}


def targets_table(repeat: int, baseline: str | None, rounds: int) -> None:
    code = TARGETS % dict(repeat=repeat)
    root = Path(__file__).resolve().parents[1]
    print(f"issue 15 targets: median [ms] of {repeat} runs, warm; median of {rounds} rounds, the trees taking "
          "turns", flush=True)
    old_tree = _baseline.export(baseline) if baseline else None
    olds, news = [], []
    for i in range(rounds):
        print(f"  round {i + 1}/{rounds}", flush=True)
        if old_tree is not None:
            olds.append(_baseline.run(old_tree, code))
        news.append(_baseline.run(root, code))
    old = {k: float(np.median([o[k] for o in olds])) for k in olds[0]} if olds else {}
    new = {k: float(np.median([n[k] for n in news])) for k in news[0]}
    print(f"| plan | previous code path ({baseline}) | this tree | speed-up | target |")
    print("|---|---|---|---|---|")
    for k, label in LABELS.items():
        o = f"{old[k]:.3f}" if k in old else "-"
        r = f"{old[k] / new[k]:.2f}x" if k in old else ""
        t = f"<= {TARGET_MS[k]} ms" if k in TARGET_MS else ""
        print(f"| {label} | {o} | {new[k]:.3f} | {r} | {t} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--rounds", type=int, default=3, help="turns of the two trees in the targets table")
    ap.add_argument("--baseline", default=_baseline.BEFORE, help="git revision of the previous code path")
    ap.add_argument("--no-baseline", action="store_true", help="skip the previous code path")
    ap.add_argument("--ivp-rtol", type=float, default=1e-8)
    ap.add_argument("--accuracy", action="store_true", help="also print the accuracy tables (about a minute)")
    a = ap.parse_args()
    if a.repeat < 1 or a.rounds < 1:
        ap.error(f"--repeat {a.repeat} and --rounds {a.rounds} must be at least 1")
    targets_table(a.repeat, None if a.no_baseline else a.baseline, a.rounds)
    print()
    n_La, n_sig = GRID_SHAPE

    cg, p, Xs, foot_x = scenario()
    lo, hi = la0_bounds(Xs[2], cg, p)
    out = np.zeros((n_La * n_sig, RG_LEN))
    ref = new_ref()
    # warm-up: compile, or load numba's cache, before any timing
    reachable_grid_default(Xs, foot_x, 0.0, lo, hi, n_La, n_sig, cg, p, out)
    plan_step_length(Xs, foot_x, 0.0, 0.2, cg, p, ref)

    med, best = _timed(lambda: reachable_grid_default(Xs, foot_x, 0.0, lo, hi, n_La, n_sig, cg, p, out),
                       a.repeat)
    ok = out[:, RG_OK] > 0
    S_lo, S_hi = out[ok, RG_S].min(), out[ok, RG_S].max()
    print(f"reachable grid {n_La}x{n_sig} = {n_La * n_sig} points, closed form: "
          f"median {med:.2f} ms, best {best:.2f} ms  (target < 2.5 ms)")
    print(f"  {ok.sum()} valid, {(out[:, RG_OK] == PT_NO_ROOM).sum()} need more reference segments than "
          f"it holds (MAX_SEG = {MAX_SEG}), {(out[:, RG_OK] == PT_NO_TAKEOFF).sum()} never take off")
    print(f"  reachable step lengths {S_lo:.3f}-{S_hi:.3f} m")

    cmds = np.linspace(S_lo + 0.1 * (S_hi - S_lo), S_hi - 0.1 * (S_hi - S_lo), 7)
    plans, times = [], []
    for S_ref in cmds:
        for _ in range(max(a.repeat // 5, 1)):
            t0 = time.perf_counter()
            pl = plan_step_length(Xs, foot_x, 0.0, float(S_ref), cg, p, ref)
            times.append(time.perf_counter() - t0)
        plans.append(pl)
    times = 1e3 * np.array(times)
    print(f"whole plan (grid + Nelder-Mead + ref), {len(cmds)} feasible commands: "
          f"median {np.median(times):.2f} ms, max {times.max():.2f} ms  (target < 20 ms)")
    py = []
    for S_ref in cmds:
        plan_step_length(Xs, foot_x, 0.0, float(S_ref), cg, p, ref, compiled=False)
        for _ in range(max(a.repeat // 5, 1)):
            t0 = time.perf_counter()
            plan_step_length(Xs, foot_x, 0.0, float(S_ref), cg, p, ref, compiled=False)
            py.append(time.perf_counter() - t0)
    print(f"  the Python path (scipy Nelder-Mead, numpy level set), same plans: median "
          f"{1e3 * np.median(py):.2f} ms -> compiled is {np.median(py) / np.median(times / 1e3):.1f}x faster")
    print(f"  split: grid {np.median([q.grid_ms for q in plans]):.2f} ms, refine "
          f"{np.median([q.refine_ms for q in plans]):.2f} ms, {np.median([q.n_eval for q in plans]):.0f} "
          f"evaluations; |S_pred - S_ref| max {1e3 * max(abs(q.S_pred - q.S_ref) for q in plans):.4f} mm")
    Xs_m = Xs.copy()
    Xs_m[3] += 0.02
    Xs_m[4] *= 1.01  # a measured touch-down a little off the prediction
    wt = []
    for pl in plans:
        t0 = time.perf_counter()
        plan_step_length(Xs_m, foot_x, 0.0, pl.S_ref, cg, p, ref, warm=pl)
        wt.append(time.perf_counter() - t0)
    print(f"warm re-plan at the measured touch-down: median {1e3 * np.median(wt):.2f} ms")

    t0 = time.perf_counter()
    ex = ivp_grid(out, Xs, foot_x, cg, p, a.ivp_rtol)
    t_ivp = 1e3 * (time.perf_counter() - t0)
    dS = 1e3 * np.abs(ex[:, 4] - out[ok, RG_S])
    print(f"same grid, stance by solve_ivp (DOP853, rtol {a.ivp_rtol:g}) point by point: {t_ivp:.0f} ms "
          f"-> closed form is {t_ivp / med:.0f}x faster; step lengths agree to {np.median(dS):.4f} mm "
          f"median, {dS.max():.4f} mm max")
    if a.accuracy:
        accuracy_tables(n_La, n_sig)


if __name__ == "__main__":
    main()
