"""The hops as an animated GIF, to scale: leg from foot to hip, body box, ground."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from PIL import Image

from .rundir import LoadedRun
from .canvas import COLORS, Skip
from .figure_data import _list, _require


# Animation: sim time between frames and playback rate; 8 ms at 25 fps is 0.2x real time, slow
# enough to see a 0.2 s stance in ~25 frames. MAX_FRAMES bounds the GIF whatever hops are asked.
ANIM_FRAME_DT_S = 0.008
ANIM_FPS = 25
ANIM_MAX_FRAMES = 150
ANIM_DPI = 80
BODY_W_M, BODY_H_M = 0.22, 0.12  # drawn body box centred on the hip, roughly FRANK's frame


# --- animation ------------------------------------------------------------------------------


class _CanvasPillowWriter(PillowWriter):
    """PillowWriter that takes each frame from the Agg canvas as the caller drew it (blitted)."""

    def grab_frame(self, **savefig_kwargs):
        canvas = self.fig.canvas
        if not hasattr(self, "_frames"):  # a matplotlib without the frame list: full redraw
            return super().grab_frame(**savefig_kwargs)
        image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(),
                                 "raw", "RGBA", 0, 1)
        # Fast octree quantisation: the default median cut costs more than drawing the frame.
        self._frames.append(image.convert("RGB").quantize(64, method=Image.Quantize.FASTOCTREE))


def _hop_window(run: LoadedRun, hop: int) -> np.ndarray:
    """Trace rows of hop i: from apex i-1 through touch-down i and stance i to apex i."""
    tr, st = run.trace, run.steps
    t = tr["t"]
    if st is not None and st.has("step", "t_apex"):
        this = np.flatnonzero(st["step"] == hop)
        prev = np.flatnonzero(st["step"] == hop - 1)
        if this.size and np.isfinite(st["t_apex"][this[0]]):
            t_end = st["t_apex"][this[0]]
            t_start = st["t_apex"][prev[0]] if prev.size else -math.inf
            return np.flatnonzero((t > t_start) & (t <= t_end))
    return np.flatnonzero(tr["step"] == hop) if "step" in tr else np.empty(0, dtype=int)


def _ground_segments(run: LoadedRun, x_lo: float, x_hi: float, foot_y: np.ndarray):
    """Ground as (x0, x1, y) pieces: each foothold's height from its touch-down to the next."""
    st = run.steps
    if st is not None and st.has("foot_x", "ground_y"):
        fx, gy = st["foot_x"], st["ground_y"]
        ok = np.isfinite(fx) & np.isfinite(gy)
        fx, gy = fx[ok], gy[ok]
        if fx.size:
            order = np.argsort(fx)
            fx, gy = fx[order], gy[order]
            mids = (fx[1:] + fx[:-1]) / 2
            edges = np.concatenate([[x_lo], mids, [x_hi]])
            return [(edges[j], edges[j + 1], gy[j]) for j in range(fx.size)]
    level = float(np.nanmedian(foot_y)) if np.isfinite(foot_y).any() else 0.0
    return [(x_lo, x_hi, level)]


def animate_hops(run: LoadedRun, hops: list[int], path: Path) -> float:
    """Write a GIF of the hops; returns its playback speed as a fraction of real time."""
    tr = run.trace
    _require(tr, ("t", "x", "y", "theta", "L"), "trace.csv")
    if not hops:
        raise Skip("no hops to animate")
    rows = np.concatenate([_hop_window(run, h) for h in hops]) if hops else np.empty(0, int)
    rows = np.unique(rows)
    if rows.size < 2:
        raise Skip("the chosen hops have fewer than two trace rows")
    dt = float(np.median(np.diff(tr["t"][rows]))) if rows.size > 1 else ANIM_FRAME_DT_S
    stride = max(1, int(round(ANIM_FRAME_DT_S / dt)) if dt > 0 else 1)
    stride = max(stride, math.ceil(rows.size / ANIM_MAX_FRAMES))
    frames = rows[::stride]

    x, y, th, L = tr["x"], tr["y"], tr["theta"], tr["L"]
    foot_x = x - L * np.sin(th)
    foot_y = y - L * np.cos(th)
    phase = tr["phase"] if "phase" in tr else np.zeros_like(x)
    stance_foot_y = np.where(np.round(phase) == 1, foot_y, np.nan)[rows]

    pad = 0.25
    x_lo = float(np.nanmin(np.minimum(x[rows], foot_x[rows]))) - pad
    x_hi = float(np.nanmax(np.maximum(x[rows], foot_x[rows]))) + pad
    ground = _ground_segments(run, x_lo - 5.0, x_hi + 5.0, stance_foot_y)
    y_lo = min(g[2] for g in ground) - 0.08
    y_hi = float(np.nanmax(y[rows])) + BODY_H_M + 0.05
    follow = (x_hi - x_lo) > 1.6  # a long sequence: a moving window keeps the robot large
    width = max(1.2, y_hi - y_lo) if follow else x_hi - x_lo

    x_span = width if follow else x_hi - x_lo
    fig = Figure(figsize=(4.8, max(2.4, 4.8 * (y_hi - y_lo) / x_span + 0.5)), dpi=ANIM_DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.13, 0.12, 0.84, 0.8))
    for gx0, gx1, gy in ground:
        ax.plot([gx0, gx1], [gy, gy], color="saddlebrown", lw=2.0)
        ax.fill_between([gx0, gx1], [gy, gy], y_lo - 1.0, color="burlywood", alpha=0.4, lw=0)
    (trail,) = ax.plot([], [], color="0.6", lw=0.8, animated=True)
    (leg,) = ax.plot([], [], color="k", lw=3.0, solid_capstyle="round", animated=True)
    (foot,) = ax.plot([], [], "o", color="k", ms=5, animated=True)
    body = Rectangle((0, 0), BODY_W_M, BODY_H_M, fc=COLORS[0], ec="k", alpha=0.9,
                     animated=True)
    ax.add_patch(body)
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=8,
                    family="monospace", animated=True)
    moving = (trail, leg, body, foot, label)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{run.label}: hops {_list(hops)}", fontsize=8)  # 1-based, as the caption
    ax.set_ylim(y_lo, y_hi)
    if follow:
        ax.set_xlim(x[frames[0]] - width / 2, x[frames[0]] + width / 2)
    else:
        ax.set_xlim(x_lo, x_hi)
    # To scale: the axes box, not the data limits, gives way to the equal aspect.
    ax.set_aspect("equal", adjustable="box")
    step_col = tr["step"] if "step" in tr else None

    def draw(i: int) -> None:
        leg.set_data([foot_x[i], x[i]], [foot_y[i], y[i]])
        foot.set_data([foot_x[i]], [foot_y[i]])
        body.set_xy((x[i] - BODY_W_M / 2, y[i] - BODY_H_M / 2))
        upto = frames[frames <= i]
        trail.set_data(x[upto], y[upto])
        in_stance = round(phase[i]) == 1
        hop = f"hop {int(step_col[i]) + 1} " if step_col is not None and np.isfinite(step_col[i]) else ""
        label.set_text(f"t = {tr['t'][i]:6.3f} s  {hop}{'stance' if in_stance else 'flight'}")

    # Blitting: the static axes (ticks, ground) are rendered once and only the robot is redrawn
    # per frame, ~50x cheaper than PillowWriter's full savefig per frame. A following window
    # moves the axes, so it needs the full redraw.
    writer = _CanvasPillowWriter(fps=ANIM_FPS)
    with writer.saving(fig, path, dpi=ANIM_DPI):
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        for i in frames:
            draw(i)
            if follow:
                ax.set_xlim(x[i] - width / 2, x[i] + width / 2)
                canvas.draw()
            else:
                canvas.restore_region(background)
            for artist in moving:
                ax.draw_artist(artist)
            writer.grab_frame()
    return stride * dt * ANIM_FPS
