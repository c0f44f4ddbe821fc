"""Run summaries (pure): the figures summary.json and the CLI table report."""
from __future__ import annotations

import math

import numpy as np

from frankctl.config.schema import ExperimentConfig


def _stats(values: list[float]) -> tuple[float, float, float]:
    a = np.array([v for v in values if v == v], dtype=float)
    if a.size == 0:
        return math.nan, math.nan, math.nan
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0, float(a.max())


def _pct(values: list[float], q: float) -> float:
    a = np.array([v for v in values if v == v], dtype=float)
    return float(np.percentile(a, q)) if a.size else math.nan


SETTLED_APEX_HOP = 3   # apex_error_pct_mean_hop3on: hops 3 and later (the "settled" apex figure)
SETTLED_SPEED_HOP = 5  # xdot_error_pct_*_hop5on: hops 5 and later


def summarize(cfg: ExperimentConfig, res) -> dict:
    steps = res.steps
    err_mean, err_std, err_max = _stats([s["apex_error_pct"] for s in steps])
    # the same errors per metre of commanded apex height instead of clearance (docs/paper.md)
    h_mean, h_std, h_max = _stats([s.get("apex_error_height_pct", math.nan) for s in steps])
    rms_mean, _, _ = _stats([s["L_rms_mm"] for s in steps])
    n_stance = sum(1 for _ in steps)
    plan = [s["plan_ms"] for s in steps]
    # The first hops start from the initial condition and, with adaptation, from an unlearnt
    # correction; "settled" figures leave them out.
    settled_apex = [s["apex_error_pct"] for s in steps[SETTLED_APEX_HOP:]]
    settled_height = [s.get("apex_error_height_pct", math.nan) for s in steps[SETTLED_APEX_HOP:]]
    xdot_err = [abs(s["xdot_error_pct"]) for s in steps[SETTLED_SPEED_HOP:]]
    out = {
        "kind": cfg.kind,
        "hops": len(steps),
        "hops_requested": cfg.n_hops,
        "status": res.status,
        "reason": res.reason,
        "apex_error_pct_mean": err_mean,
        "apex_error_pct_std": err_std,
        "apex_error_pct_max": err_max,
        "apex_error_pct_mean_hop3on": _stats(settled_apex)[0],
        "apex_error_height_pct_mean": h_mean,
        "apex_error_height_pct_std": h_std,
        "apex_error_height_pct_max": h_max,
        "apex_error_height_pct_mean_hop3on": _stats(settled_height)[0],
        "xdot_error_pct_abs_mean_hop5on": _stats(xdot_err)[0],
        "xdot_error_pct_abs_max_hop5on": _stats(xdot_err)[2],
        "clamped_commands": int(sum(s.get("clamped", 0) == 1 for s in steps)),
        "L_rms_mm_mean": rms_mean,
        "u_peak_max": max((s["u_peak"] for s in steps), default=math.nan),
        "sat_share": float(np.nanmean([s["sat_share"] for s in steps])) if n_stance else math.nan,
        "slip_steps": int(sum(s["slip"] for s in steps)),
        "plan_ms_p50": _pct(plan, 50),
        "plan_ms_p99": _pct(plan, 99),
        "replan_ms_p50": _pct([s["replan_ms"] for s in steps], 50),
        "sim_time_s": res.sim_time_s,
        "wall_s": res.wall_s,
        "realtime_factor": res.sim_time_s / res.wall_s if res.wall_s > 0 else math.nan,
    }
    if cfg.kind == "foothold":
        err = [abs(s["foothold_error"]) for s in steps if s.get("foothold_error") == s.get("foothold_error")]
        on = [s["on_stone"] for s in steps if s.get("on_stone") in (0, 1)]
        out.update(foothold_abs_error_mean=_stats(err)[0], foothold_abs_error_max=_stats(err)[2],
                   footholds_hit=int(sum(on)), footholds_missed=int(len(on) - sum(on)),
                   success=int(res.status.startswith("completed") and len(on) == sum(on) and len(on) > 0))
    if cfg.kind in ("step_length", "foothold"):
        # over feasible commands, as the report table (frankctl/report/tables.py) computes them
        feas = [s for s in steps if s.get("feasible") == 1 and s["step_length_error"] == s["step_length_error"]]
        err = [s["step_length_error"] for s in feas]
        m, sd, _ = _stats(err)
        out.update(step_length_error_mean=m, step_length_error_std=sd,
                   step_length_abs_error_mean=_stats([abs(e) for e in err])[0],
                   step_length_abs_error_max=_stats([abs(e) for e in err])[2],
                   feasible_steps=len(feas),
                   infeasible_steps=sum(1 for s in steps if s.get("feasible") == 0),
                   grid_ms_p50=_pct([s["grid_ms"] for s in steps], 50),
                   refine_ms_p50=_pct([s["refine_ms"] for s in steps], 50))
    return out
