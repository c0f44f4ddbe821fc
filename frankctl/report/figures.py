"""The paper's figures (2, 4, 5, 6, 7) and a few more, drawn from a run's CSVs alone.

Each builder takes loaded runs and returns a matplotlib Figure, or None with a reason when the
columns it needs are absent (an apex-height run has no step-length columns, an interrupted run
may have no trace), so a report degrades to the figures its data supports. Figures are drawn on
Agg canvases directly, never through pyplot, so the report neither needs a display nor changes
the backend of a session that imports it.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import matplotlib
import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from PIL import Image

from .rundir import RunDir
from .tables import mean_std, stance_mask

PNG_DPI = 110
STYLE = {
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8,
    "legend.framealpha": 0.8,
    "pdf.fonttype": 42,  # TrueType in PDFs, so papers can edit the labels
}
COLORS = matplotlib.colormaps["tab10"].colors

# Animation: sim time between frames and playback rate; 8 ms at 25 fps is 0.2x real time, slow
# enough to see a 0.2 s stance in ~25 frames. MAX_FRAMES bounds the GIF whatever hops are asked.
ANIM_FRAME_DT_S = 0.008
ANIM_FPS = 25
ANIM_MAX_FRAMES = 150
ANIM_DPI = 80
BODY_W_M, BODY_H_M = 0.22, 0.12  # drawn body box centred on the hip, roughly FRANK's frame


class Skip(Exception):
    """A figure that this run's data cannot support; the message says which columns are missing."""


@dataclass
class FigureFile:
    key: str  # file stem, e.g. "fig4_stance_tracking" or "fig4_stance_tracking_<run>"
    title: str
    caption: str
    run: str | None  # None for figures spanning all runs
    files: list[Path] = field(default_factory=list)

    @property
    def image(self) -> Path:
        """The file to show on the page (PNG, or the GIF of an animation)."""
        for path in self.files:
            if path.suffix in (".png", ".gif"):
                return path
        return self.files[0]


@dataclass
class FigureSet:
    figures: list[FigureFile] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # expected absences, e.g. no Fig. 7
    warnings: list[str] = field(default_factory=list)  # unexpected failures


# --- helpers --------------------------------------------------------------------------------


def _new_figure(nrows: int, ncols: int = 1, *, size: tuple[float, float], sharex=True):
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def _save(fig: Figure, out_dir: Path, stem: str) -> list[Path]:
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.pdf"]
    fig.savefig(paths[0], dpi=PNG_DPI)
    # The PNG's draw already placed the axes (in figure fractions, so independent of dpi);
    # freezing them spares the PDF a second constrained-layout solve, a third of its time.
    fig.set_layout_engine("none")
    fig.savefig(paths[1])
    return paths


def _require(table, names: Sequence[str], file: str) -> None:
    if table is None:
        raise Skip(f"no {file}")
    missing = [n for n in names if n not in table]
    if missing:
        raise Skip(f"{file} lacks {', '.join(missing)}")
    if table.n_rows == 0:
        raise Skip(f"{file} has no rows")


def safe_stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "run"


def stance_hops(run: RunDir) -> list[int]:
    """Hop indices that have stance ticks in trace.csv."""
    stance = stance_mask(run)
    if stance is None or "step" not in run.trace:
        return []
    steps = run.trace["step"][stance]
    return sorted({int(s) for s in steps[np.isfinite(steps)]})


def default_hops(available: list[int], n: int = 3) -> list[int]:
    """A few hops spread over the run, skipping hop 0 (its start state is set, not controlled)."""
    if len(available) <= n:
        return list(available)
    pool = available[1:]
    idx = np.linspace(0, len(pool) - 1, n).round().astype(int)
    return sorted({pool[i] for i in idx})


def select_hops(run: RunDir, hops: Sequence[int] | None, warnings: list[str], n: int = 3) -> list[int]:
    available = stance_hops(run)
    if hops is None:
        return default_hops(available, n)
    chosen = [h for h in hops if h in available]
    missing = [h for h in hops if h not in available]
    if missing:
        warnings.append(
            f"{run.name}: hops {', '.join(map(str, missing))} have no stance in trace.csv "
            f"(available {available[0] if available else '–'}…{available[-1] if available else '–'})"
        )
    return chosen


def _stance_rows(run: RunDir, hop: int) -> np.ndarray:
    stance = stance_mask(run)
    return np.flatnonzero(stance & (run.trace["step"] == hop))


def _time_since_td(run: RunDir, hop: int, rows: np.ndarray) -> np.ndarray:
    t = run.trace["t"][rows]
    t0 = t[0]
    if run.steps is not None and run.steps.has("step", "t_td"):
        match = np.flatnonzero(run.steps["step"] == hop)
        if match.size and np.isfinite(run.steps["t_td"][match[0]]):
            t0 = run.steps["t_td"][match[0]]
    return t - t0


def _style_legend(ax, extra: list[Line2D] | None = None, **kw) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if extra:
        handles += extra
        labels += [h.get_label() for h in extra]
    if handles:
        ax.legend(handles, labels, **kw)


_REF_STYLE = Line2D([], [], color="0.3", ls="--", label="reference")
_ACT_STYLE = Line2D([], [], color="0.3", ls="-", label="actual")


WHOLE_RUN_MAX_POINTS = 40_000


def _thin(values: np.ndarray) -> np.ndarray:
    """Every k-th sample of a whole-run line: a 1 kHz trace of a long run would bloat the PDF."""
    k = max(1, math.ceil(values.size / WHOLE_RUN_MAX_POINTS))
    return values[::k]


# --- Fig. 4: stance tracking ----------------------------------------------------------------


def stance_tracking(run: RunDir, hops: list[int]) -> Figure:
    _require(run.trace, ("t", "step", "phase", "L", "L_ref"), "trace.csv")
    if not hops:
        raise Skip("no hops with stance ticks in trace.csv")
    tr = run.trace
    panels = [("L", "L_ref", r"$L$ [m]")]
    # PFL tracks to well under a millimetre, where L and L_ref overlap: show the error itself.
    panels.append(("L_err_mm", None, r"$L - L_{ref}$ [mm]"))
    if "Ld" in tr or "Ld_ref" in tr:
        panels.append(("Ld", "Ld_ref", r"$\dot L$ [m/s]"))
    if "Ldd" in tr or "Ldd_ref" in tr:
        panels.append(("Ldd", "Ldd_ref", r"$\ddot L$ [m/s$^2$]"))
    if "La" in tr:
        panels.append(("La", None, r"$L_a$ [m]"))
    fig, axes = _new_figure(len(panels), size=(6.4, 1.7 * len(panels) + 0.6))
    for k, hop in enumerate(hops):
        rows = _stance_rows(run, hop)
        if rows.size == 0:
            continue
        t = _time_since_td(run, hop, rows)
        color = COLORS[k % len(COLORS)]
        for ax, (actual, ref, _) in zip(axes[:, 0], panels):
            if actual == "L_err_mm":
                ax.plot(t, 1e3 * (tr["L"][rows] - tr["L_ref"][rows]), color=color, lw=1.2)
            elif actual in tr:
                ax.plot(t, tr[actual][rows], color=color, lw=1.4, label=f"hop {hop}")
            if ref is not None and ref in tr:
                ax.plot(t, tr[ref][rows], color=color, lw=1.0, ls="--")
    for ax, (_, ref, ylabel) in zip(axes[:, 0], panels):
        ax.set_ylabel(ylabel)
    _style_legend(axes[0, 0], [_ACT_STYLE, _REF_STYLE], loc="best", ncol=2)
    axes[-1, 0].set_xlabel("time since touch-down [s]")
    if any(p[0] == "Ldd" for p in panels):
        i = [p[0] for p in panels].index("Ldd")
        axes[i, 0].set_title(r"$\ddot L$ from the controller's model on its estimated state",
                             fontsize=8, loc="left")
    fig.suptitle(f"Stance tracking (Fig. 4): {run.label}")
    return fig


# --- Fig. 5: apex tracking ------------------------------------------------------------------


# a legend in a row above its panel: per-step markers leave no free corner inside it
_ABOVE = dict(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, frameon=False, borderaxespad=0.2)


def apex_tracking(run: RunDir) -> Figure:
    _require(run.steps, ("step", "h_cmd", "h_apex"), "steps.csv")
    st = run.steps
    if not np.any(np.isfinite(st["h_cmd"])):
        raise Skip("no apex commands (a step-length run)")
    has_err = "apex_error_pct" in st
    has_xd = "xdot_apex" in st
    n = 1 + has_err + has_xd
    fig, axes = _new_figure(n, size=(6.4, 2.3 * n + 0.6))
    step = st["step"]
    ax = axes[0, 0]
    ax.step(step, st["h_cmd"], where="mid", color="k", lw=1.2, label=r"commanded $h_{cmd}$")
    ax.plot(step, st["h_apex"], "o", color=COLORS[0], ms=4, label=r"achieved $h_{apex}$")
    ax.fill_between(step, st["h_cmd"], st["h_apex"], step="mid", color=COLORS[0], alpha=0.2)
    ax.set_ylabel("apex height [m]")
    _mark_clamped(axes[:, 0], st)
    ax.legend(**_ABOVE)
    i = 1
    if has_err:
        err = st["apex_error_pct"]
        ax = axes[i, 0]
        i += 1
        ax.bar(step, err, color=COLORS[0], width=0.6, label="per step", zorder=2)
        mean, std = mean_std(err)
        if math.isfinite(mean):
            ax.axhspan(max(mean - std, 0.0), mean + std, color=COLORS[1], alpha=0.25, zorder=0,
                       label=f"mean ± std = {mean:.2f} ± {std:.2f} %")
            ax.axhline(mean, color=COLORS[1], lw=1.0, zorder=3)
        ax.set_ylabel("apex error [% of\n$h_{cmd} - L_0 -$ ground]")
        ax.legend(**_ABOVE)
    if has_xd:
        ax = axes[i, 0]
        if "xdot_cmd" in st:
            ax.step(step, st["xdot_cmd"], where="mid", color="k", lw=1.2, label=r"commanded $\dot x$")
        ax.plot(step, st["xdot_apex"], "s-", color=COLORS[2], ms=3, lw=1.0, label=r"achieved $\dot x$")
        ax.set_ylabel(r"$\dot x$ at apex [m/s]")
        ax.legend(**_ABOVE)
    axes[-1, 0].set_xlabel("step")
    fig.suptitle(f"Apex tracking (Fig. 5): {run.label}")
    return fig


def _mark_clamped(axes, st) -> None:
    """Grey band on hops whose command was out of reach (steps.csv "clamped")."""
    if "clamped" not in st:
        return
    hops = st["step"][st["clamped"] == 1]
    for ax in axes:
        for s in hops:
            ax.axvspan(s - 0.5, s + 0.5, color="0.5", alpha=0.2, lw=0)
    if hops.size:
        axes[0].plot([], [], "s", color="0.5", alpha=0.4, label="out of reach (clamped)")


# --- adaptation -----------------------------------------------------------------------------

# steps.csv (target, command, label, unit scale, unit)
ADAPTED = (("h_plan", "h_cmd", r"apex target $-$ $h_{cmd}$", 1e3, "mm"),
           ("xdot_plan", "xdot_cmd", r"speed target $-$ $\dot x_{cmd}$", 1e3, "mm/s"),
           ("step_length_plan", "step_length_cmd", r"step target $-$ $S_{ref}$", 1e3, "mm"))


def adaptation(run: RunDir) -> Figure:
    st = run.steps
    if st is None:
        raise Skip("no steps.csv")
    panels = []
    for target, cmd, label, scale, unit in ADAPTED:
        if target in st and cmd in st:
            d = (st[target] - st[cmd]) * scale
            if np.any(np.isfinite(d) & (np.abs(d) > 1e-9)):
                panels.append((d, label, unit))
    if not panels:
        raise Skip("no adaptation in this run (the planners aimed at the commands)")
    fig, axes = _new_figure(len(panels), size=(6.4, 1.9 * len(panels) + 0.6))
    for ax, (d, label, unit) in zip(axes[:, 0], panels):
        ax.axhline(0.0, color="k", lw=0.8, label="no correction (the paper)")
        ax.plot(st["step"], d, "o-", color=COLORS[1], ms=3, lw=1.0, label="learnt correction")
        ax.set_ylabel(f"{label}\n[{unit}]")
        ax.legend(loc="best")
    _mark_clamped(axes[:, 0], st)
    axes[-1, 0].set_xlabel("step")
    fig.suptitle(f"Adaptation: what the planner aimed at, minus the command: {run.label}")
    return fig


# --- Fig. 6: actuator profile ---------------------------------------------------------------


def actuator_profile(run: RunDir, hops: list[int]) -> Figure:
    _require(run.trace, ("t", "step", "phase", "La", "La_ref"), "trace.csv")
    if not hops:
        raise Skip("no hops with stance ticks in trace.csv")
    fig, axes = _new_figure(1, size=(6.4, 3.2))
    ax = axes[0, 0]
    for k, hop in enumerate(hops):
        rows = _stance_rows(run, hop)
        if rows.size == 0:
            continue
        t = _time_since_td(run, hop, rows)
        color = COLORS[k % len(COLORS)]
        ax.plot(t, run.trace["La"][rows], color=color, lw=1.4, label=f"hop {hop}")
        ax.plot(t, run.trace["La_ref"][rows], color=color, lw=1.2, ls=":")
    _style_legend(ax, [Line2D([], [], color="0.3", label=r"actual $L_a$"),
                       Line2D([], [], color="0.3", ls=":", label=r"planned $L_{lin}(t)$")],
                  loc="best")
    ax.set_xlabel("time since touch-down [s]")
    ax.set_ylabel(r"SEA position $L_a$ [m]")
    fig.suptitle(f"Actuator profile against actual $L_a$ (Fig. 6): {run.label}")
    return fig


# --- Fig. 7: step lengths -------------------------------------------------------------------


def step_lengths(run: RunDir) -> Figure:
    if run.steps is None or "step_length_cmd" not in run.steps:
        raise Skip("no step_length_cmd column (not a step-length run)")
    _require(run.steps, ("step", "step_length_cmd", "step_length"), "steps.csv")
    st = run.steps
    step = st["step"]
    fig, axes = _new_figure(1, size=(6.4, 3.2))
    ax = axes[0, 0]
    ax.step(step, st["step_length_cmd"], where="mid", color="k", lw=1.2, label="commanded")
    if "step_length_pred" in st:
        ax.plot(step, st["step_length_pred"], "x", color=COLORS[1], ms=6,
                label="optimizer solution")
    ax.plot(step, st["step_length"], "o", color=COLORS[0], ms=4, mfc="none", label="achieved")
    if "feasible" in st:
        # only commands the planner judged infeasible; the first step has no plan (NaN)
        infeasible = st["feasible"] == 0
        for s in step[infeasible]:
            ax.axvspan(s - 0.5, s + 0.5, color="0.5", alpha=0.2, lw=0)
        if infeasible.any():
            ax.plot([], [], "s", color="0.5", alpha=0.4, label="infeasible command")
    ax.set_xlabel("step")
    ax.set_ylabel("step length $S$ [m]")
    ax.legend(loc="best")
    fig.suptitle(f"Step lengths (Fig. 7): {run.label}")
    return fig


# --- Fig. 2: controllers compared -----------------------------------------------------------


def apex_comparison(runs: Sequence[RunDir]) -> Figure:
    usable = [r for r in runs if r.steps is not None and r.steps.has("step", "h_apex")]
    if len(usable) < 2:
        raise Skip("needs two or more runs with h_apex in steps.csv")
    has_err = any("apex_error_pct" in r.steps for r in usable)
    n = 1 + has_err
    fig, axes = _new_figure(n, size=(6.4, 2.3 * n + 0.5 + 0.22 * (len(usable) + 1)))
    ax = axes[0, 0]
    drawn_cmd: list[np.ndarray] = []
    handles, labels = [], []
    for k, run in enumerate(usable):
        st, color = run.steps, COLORS[k % len(COLORS)]
        if "h_cmd" in st and not any(
            c.shape == st["h_cmd"].shape and np.allclose(c, st["h_cmd"], equal_nan=True)
            for c in drawn_cmd
        ):
            # Runs sharing a command sequence get one commanded line, so differences stand out.
            (line,) = ax.step(st["step"], st["h_cmd"], where="mid", color="k", lw=1.0,
                              ls="-" if not drawn_cmd else ":")
            handles.append(line)
            labels.append("commanded" if not drawn_cmd else f"commanded ({run.name})")
            drawn_cmd.append(st["h_cmd"])
        (line,) = ax.plot(st["step"], st["h_apex"], "o-", color=color, ms=3, lw=0.8)
        label = run.label
        if "apex_error_pct" in st:
            mean, std = mean_std(st["apex_error_pct"])
            if math.isfinite(mean):
                label += f": apex error {mean:.2f} ± {std:.2f} %"
        if has_err and "apex_error_pct" in st:
            axes[1, 0].plot(st["step"], st["apex_error_pct"], "o-", color=color, ms=3, lw=0.8)
        handles.append(line)
        labels.append(label)
    ax.set_ylabel("apex height [m]")
    if has_err:
        axes[1, 0].set_ylabel("apex error [%]")
        axes[1, 0].set_ylim(bottom=0)
    axes[-1, 0].set_xlabel("step")
    # Below the axes: run names are long, and inside they would hide the data.
    fig.legend(handles, labels, loc="outside lower center", ncol=1)
    fig.suptitle("Apex height and error per step, controllers compared (Fig. 2)")
    return fig


# --- phase portraits ------------------------------------------------------------------------


def phase_portrait(run: RunDir, hops: list[int]) -> Figure:
    tr = run.trace
    _require(tr, ("phase",), "trace.csv")
    leg = tr.has("L", "Ld", "step")
    hip = tr.has("y", "yd")
    if not (leg or hip):
        raise Skip("trace.csv lacks L, Ld and y, yd")
    fig, axes = _new_figure(1, leg + hip, size=(4.0 * (leg + hip) + 0.8, 3.6), sharex=False)
    col = 0
    stance = stance_mask(run)
    if leg:
        ax = axes[0, col]
        col += 1
        # All stances faintly, the chosen hops in colour: outliers show against the bundle.
        # One NaN-separated line rather than one artist per hop keeps long runs cheap.
        ax.plot(_thin(np.where(stance, tr["L"], np.nan)), _thin(np.where(stance, tr["Ld"], np.nan)),
                color="0.75", lw=0.6)
        for k, hop in enumerate(hops):
            rows = _stance_rows(run, hop)
            color = COLORS[k % len(COLORS)]
            ax.plot(tr["L"][rows], tr["Ld"][rows], color=color, lw=1.4, label=f"hop {hop}")
            if tr.has("L_ref", "Ld_ref"):
                ax.plot(tr["L_ref"][rows], tr["Ld_ref"][rows], color=color, lw=1.0, ls="--")
        ax.set_xlabel(r"$L$ [m]")
        ax.set_ylabel(r"$\dot L$ [m/s]")
        ax.set_title("leg in stance", fontsize=9)
        _style_legend(ax, [_REF_STYLE] if tr.has("L_ref", "Ld_ref") and hops else None,
                      loc="best")
    if hip:
        ax = axes[0, col]
        y, yd = tr["y"], tr["yd"]
        ax.plot(_thin(y), _thin(yd), color="0.6", lw=0.6, label="flight")
        ys, yds = np.where(stance, y, np.nan), np.where(stance, yd, np.nan)
        ax.plot(_thin(ys), _thin(yds), color=COLORS[3], lw=1.0, label="stance")
        ax.set_xlabel(r"hip height $y$ [m]")
        ax.set_ylabel(r"$\dot y$ [m/s]")
        ax.set_title("hip, whole run", fontsize=9)
        ax.legend(loc="best")
    fig.suptitle(f"Phase portraits: {run.label}")
    return fig


# --- current use ----------------------------------------------------------------------------


def current_use(run: RunDir) -> Figure:
    st = run.steps
    _require(st, ("step",), "steps.csv")
    has_peak, has_sat = "u_peak" in st, "sat_share" in st
    if not (has_peak or has_sat):
        raise Skip("steps.csv lacks u_peak and sat_share")
    fig, axes = _new_figure(has_peak + has_sat, size=(6.4, 2.2 * (has_peak + has_sat) + 0.6))
    i = 0
    if has_peak:
        ax = axes[i, 0]
        i += 1
        ax.bar(st["step"], st["u_peak"], color=COLORS[0], width=0.7)
        if run.u_max is not None:
            ax.axhline(run.u_max, color="r", lw=1.0, ls="--", label=f"$u_{{max}}$ = {run.u_max:g} A")
            ax.legend(loc="lower right")
        ax.set_ylabel(r"peak $|u_{leg}|$ in stance [A]")
    if has_sat:
        ax = axes[i, 0]
        ax.bar(st["step"], 100.0 * st["sat_share"], color=COLORS[3], width=0.7)
        ax.set_ylabel("saturated stance ticks [%]")
        ax.set_ylim(bottom=0)
    axes[-1, 0].set_xlabel("step")
    fig.suptitle(f"Leg current per step: {run.label}")
    return fig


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


def _hop_window(run: RunDir, hop: int) -> np.ndarray:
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


def _ground_segments(run: RunDir, x_lo: float, x_hi: float, foot_y: np.ndarray):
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


def animate_hops(run: RunDir, hops: list[int], path: Path) -> float:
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
    ax.set_title(f"{run.label}: hops {', '.join(map(str, hops))}", fontsize=8)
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
        hop = f"hop {int(step_col[i])} " if step_col is not None and np.isfinite(step_col[i]) else ""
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


# --- all figures ----------------------------------------------------------------------------


def make_figures(
    runs: Sequence[RunDir],
    out_dir: Path,
    hops: Sequence[int] | None = None,
    animate: bool = True,
) -> FigureSet:
    """Draw every figure the runs' data supports into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    result = FigureSet()
    several = len(runs) > 1

    def stem(base: str, run: RunDir | None) -> str:
        return f"{base}_{safe_stem(run.name)}" if (run is not None and several) else base

    def attempt(key: str, title: str, caption: str, run: RunDir | None,
                build: Callable[[], Figure]) -> None:
        who = f"{run.name}: " if run is not None and several else ""
        try:
            with matplotlib.rc_context(STYLE):
                fig = build()
                files = _save(fig, out_dir, stem(key, run))
        except Skip as why:
            result.skipped.append(f"{who}{title} not drawn: {why}")
            return
        except Exception as exc:  # one broken figure must not cost the whole report
            result.warnings.append(f"{who}{title} failed: {type(exc).__name__}: {exc}")
            return
        result.figures.append(FigureFile(stem(key, run), title, caption,
                                         run.name if run else None, files))

    if several:
        attempt("fig2_apex_error_comparison", "Controllers compared (Fig. 2)",
                "Achieved apex height and apex error per step for every run; the legend gives "
                "each run's mean ± std apex error.", None, lambda: apex_comparison(runs))

    for run in runs:
        chosen = select_hops(run, hops, result.warnings)
        attempt("fig4_stance_tracking", "Stance tracking (Fig. 4)",
                f"L, L̇, L̈ (solid) against L_ref, Ld_ref, Ldd_ref (dashed), the tracking error "
                f"L − L_ref, and the SEA position L_a, in stance of hops {_list(chosen)}.", run,
                lambda: stance_tracking(run, chosen))
        attempt("fig5_apex_tracking", "Apex tracking (Fig. 5)",
                "Commanded against achieved apex height and apex forward speed per step; the error "
                "is a percentage of the commanded clearance h_cmd − L0 − ground, its band mean ± "
                "std; grey hops had commands out of reach.", run, lambda: apex_tracking(run))
        attempt("adaptation", "Adaptation",
                "The planner's target minus the command per hop: the model error learnt hop by hop "
                "(docs/robustness.md). Zero is the paper's planner, which aims at the command.",
                run, lambda: adaptation(run))
        attempt("fig6_actuator_profile", "Actuator profile (Fig. 6)",
                f"Planned piecewise-linear actuator profile L_lin(t) (La_ref, dotted) against the "
                f"actual SEA position L_a, hops {_list(chosen)}.", run,
                lambda: actuator_profile(run, chosen))
        attempt("fig7_step_lengths", "Step lengths (Fig. 7)",
                "Commanded step length, the optimizer's prediction and the achieved step length; "
                "grey steps were infeasible commands.", run, lambda: step_lengths(run))
        attempt("phase_portrait", "Phase portraits",
                f"Leg length against its rate in stance (grey: all hops; colour: hops "
                f"{_list(chosen)}, dashed their references) and hip height against vertical "
                f"speed over the whole run.", run, lambda: phase_portrait(run, chosen))
        attempt("current_use", "Leg current per step",
                "Peak |u_leg| in each stance against the current limit, and the share of stance "
                "ticks spent at the limit.", run, lambda: current_use(run))
        if animate:
            anim_hops = (select_hops(run, hops, [], n=2) if hops is not None
                         else _middle_pair(stance_hops(run)))
            _animate(result, run, anim_hops, out_dir / f"{stem('animation', run)}.gif",
                     stem("animation", run), several)
    return result


def _animate(result: FigureSet, run: RunDir, hops: list[int], path: Path, key: str,
             several: bool) -> None:
    who = f"{run.name}: " if several else ""
    try:
        with matplotlib.rc_context(STYLE):
            speed = animate_hops(run, hops, path)
    except Skip as why:
        result.skipped.append(f"{who}Animation not made: {why}")
        return
    except Exception as exc:
        result.warnings.append(f"{who}Animation failed: {type(exc).__name__}: {exc}")
        return
    result.figures.append(FigureFile(
        key, "Animation", f"Hops {_list(hops)} to scale, played at {speed:.2g}× "
        f"real time: leg from foot to hip, body box at the hip, ground under each foothold.",
        run.name, [path]))


def _middle_pair(available: list[int]) -> list[int]:
    if len(available) <= 2:
        return list(available)
    mid = len(available) // 2
    return available[mid - 1: mid + 1]


def _list(hops: Sequence[int]) -> str:
    return ", ".join(map(str, hops)) if hops else "–"
