"""The terrain figure of a foothold run (issue 25): the ground, planned and achieved footholds
and the hip's path, and below each foothold's error against its stone's half-width.

The terrain is the run's own: config.yaml's ``terrain:`` section with its seed and L0, turned
into segments by frankctl.terrain as the run did (a generated course is redrawn from its seed).
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from frankctl.terrain import TerrainCfg, height

from .canvas import COLORS, Skip, _ms, _new_figure, fit_title
from .paper_figures import _above
from .rundir import LoadedRun

GROUND_DEPTH_M = 0.04  # how far below its top a stone is drawn [m]: a side view, not a section


def run_terrain(run: LoadedRun) -> np.ndarray:
    """The run's terrain segments [x0, x1, y0, y1] [m] (frankctl/terrain.py), from config.yaml."""
    cfg = run.config.get("terrain")
    if not isinstance(cfg, dict):
        raise Skip("no terrain: section in config.yaml (not a terrain run)")
    robot = run.config.get("robot")
    L0 = robot.get("L0") if isinstance(robot, dict) else None
    if not isinstance(L0, (int, float)):
        raise Skip("config.yaml has no robot.L0 to scale the terrain by")
    seed = run.config.get("seed", 0)
    return TerrainCfg(**cfg).segments(float(L0), int(seed) if isinstance(seed, int) else 0)


def terrain_footholds(run: LoadedRun) -> Figure:
    st = run.steps
    if st is None or "foothold_x" not in st:
        raise Skip("no foothold_x column (not a foothold run)")
    seg = run_terrain(run)
    defined = np.isfinite(st["foothold_x"])
    step = st["step"]
    x_t, foot_x = st["foothold_x"], st["foot_x"]
    # foothold 0 (the release's landing) has no target: it counts as on its ground
    on = (st["on_stone"] == 1) | ~defined if "on_stone" in st else np.ones(step.size, dtype=bool)
    tr = run.trace
    hip_x = hip_y = None
    if tr is not None and "x" in tr and "y" in tr and tr.n_rows > 0:
        hip_x, hip_y = tr["x"], tr["y"]
    xs = np.concatenate([x_t[defined], foot_x[np.isfinite(foot_x)]] + ([hip_x] if hip_x is not None else []))
    if not xs.size:
        raise Skip("no foothold has landed yet")
    lo, hi = float(np.nanmin(xs)) - 0.15, float(np.nanmax(xs)) + 0.15

    fig, axes = _new_figure(2, size=(9.0, 6.4), sharex=True)
    axes[0, 0].get_gridspec().set_height_ratios([2.0, 1.0])
    ax = axes[0, 0]
    y_low = float(np.nanmin(seg[:, 2:])) - GROUND_DEPTH_M
    first = True
    for x0, x1, y0, y1 in seg:
        a, b = max(x0, lo), min(x1, hi)
        if b <= a:
            continue
        ya = y0 + (y1 - y0) * (a - x0) / (x1 - x0) if x1 > x0 else y0
        yb = y0 + (y1 - y0) * (b - x0) / (x1 - x0) if x1 > x0 else y1
        ax.fill([a, b, b, a], [ya, yb, y_low, y_low], color="0.75", lw=0,
                label="terrain (gaps: no ground)" if first else None)
        ax.plot([a, b], [ya, yb], color="0.3", lw=1.0)
        first = False
    if hip_x is not None:
        ax.plot(hip_x, hip_y, color=COLORS[2], lw=0.8, label="hip path (plant)")
    ground_t = np.array([height(seg, x) if math.isfinite(x) else math.nan for x in x_t])
    ax.plot(x_t[defined], ground_t[defined], "v", color="k", ms=_ms(6), mfc="none", label="planned foothold")
    ok = np.isfinite(foot_x) & on
    ax.plot(foot_x[ok], st["ground_y"][ok], "o", color=COLORS[0], ms=_ms(4), label="achieved foothold")
    missed = np.isfinite(foot_x) & ~on & defined
    if missed.any():
        ax.plot(foot_x[missed], st["ground_y"][missed], "X", color=COLORS[3], ms=_ms(7), label="off its stone")
    fell = run.summary.get("status") == "fell" if isinstance(run.summary, dict) else False
    reason = str(run.summary.get("reason", "")) if fell and isinstance(run.summary, dict) else ""
    ax.set_ylabel("height [m]")
    ax.set_ylim(y_low, (float(np.nanmax(hip_y)) if hip_y is not None else float(np.nanmax(seg[:, 2:])) + 0.5)
                + 0.05)
    ax.legend(**_above(5))

    ax = axes[1, 0]
    err_mm = 1e3 * st["foothold_error"]
    back, ahead = _edges(seg, x_t)
    ax.axhline(0.0, color="k", lw=0.8)
    for x, a, b in zip(x_t[defined], back[defined], ahead[defined]):
        ax.plot([x, x], [1e3 * a, 1e3 * b], color="0.6", lw=4, solid_capstyle="butt")
    ax.plot([], [], color="0.6", lw=4, label="its stone, edge to edge")
    ax.plot(x_t[defined], err_mm[defined], "o-", color=COLORS[0], ms=_ms(3), lw=0.8,
            label="achieved − planned foothold")
    ax.set_ylabel("foothold error [mm]")
    ax.set_xlabel("x [m] (forward; heights not to the x scale)")
    ax.legend(**_above(2))
    n_def = int(defined.sum())
    title = f"Terrain and footholds: {run.label}, {int(on[defined].sum())}/{n_def} footholds on their stone"
    fit_title(fig, title + (f" ({reason})" if reason else ""))
    return fig


def terrain_caption(run: LoadedRun) -> str:
    hip = run.trace is not None and "x" in run.trace
    return ("Side view of the run's terrain (grey; white between stones is a gap), each planned foothold "
            "(triangle: the target the foothold rule chose, on its stone's top) and where the foot landed "
            "(circle; a cross is a foot off its stone)"
            + (", and the hip's path from trace.csv" if hip else "; the hip's path needs trace.csv (the run "
               "was made with --no-trace)")
            + ". Below, the foot's miss per foothold in millimetres against the edges of its stone "
            "(a miss beyond them lands in a gap or on another stone). Heights and x are not to one scale.")


def _edges(seg: np.ndarray, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The edges [m] of the segment under each x, relative to it: (x0 - x, x1 - x); NaN over a gap."""
    back, ahead = np.full(xs.size, np.nan), np.full(xs.size, np.nan)
    for i, x in enumerate(xs):
        if not math.isfinite(x):
            continue
        for x0, x1, _, _ in seg:
            if x0 <= x <= x1:
                back[i], ahead[i] = x0 - x, x1 - x
    return back, ahead
