"""The paper's figures (2, 4, 5, 6, 7) and a few more, drawn from a run's CSVs alone.

Each builder takes loaded runs and returns a matplotlib Figure, or None with a reason when the
columns it needs are absent (an apex-height run has no step-length columns, an interrupted run
may have no trace), so a report degrades to the figures its data supports. Figures are drawn on
Agg canvases directly, never through pyplot, so the report neither needs a display nor changes
the backend of a session that imports it.
"""
from __future__ import annotations

import contextlib
import contextvars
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

from .rundir import LoadedRun, load_run
from .tables import SAT_REL_TOL, mean_std, stance_mask

PNG_DPI = 110
STYLE = {
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8,
    "legend.framealpha": 0.8,
    "pdf.fonttype": 42,  # TrueType, embedded whole: papers can edit the labels, pdffonts says "emb yes"
    "svg.fonttype": "none",  # text stays text in SVGs
}


@dataclass(frozen=True)
class Preset:
    """Figure size and resolution for one destination (``frankctl report --style``)."""

    name: str
    width_in: float  # every figure is this wide [in]
    dpi: int  # of the PNG
    font_size: float  # [pt]
    height_scale: float  # heights are the screen layout's times this
    marker_scale: float = 1.0  # marker sizes are the screen layout's times this


# IEEE: one column is 3.5 in (88.9 mm), two columns 7.16 in (181.9 mm); 8 pt is the smallest
# size the template asks for in figures, 300 dpi its raster minimum.
PRESETS = {
    "screen": Preset("screen", 6.4, PNG_DPI, 9.0, 1.0),
    # Markers shrink with the font: at screen sizes on a 3.5 in column, a 40-hop series of
    # 4 pt dots touches its neighbours and hides the line through them.
    "ieee-column": Preset("ieee-column", 3.5, 300, 7.0, 0.75, 0.55),
    "ieee-double": Preset("ieee-double", 7.16, 300, 8.0, 0.85, 0.75),
}
FORMATS = ("png", "pdf", "svg")  # PNG is always written: the page shows it
_preset: contextvars.ContextVar[Preset] = contextvars.ContextVar("preset", default=PRESETS["screen"])


@contextlib.contextmanager
def style(name: str = "screen"):
    """Draw the figures made inside the block with preset ``name`` (a key of PRESETS)."""
    if name not in PRESETS:
        raise ValueError(f"style {name!r} is not one of {', '.join(PRESETS)}")
    preset = PRESETS[name]
    token = _preset.set(preset)
    rc = {**STYLE, "font.size": preset.font_size, "legend.fontsize": preset.font_size - 1,
          "axes.titlesize": preset.font_size, "figure.titlesize": preset.font_size + 1}
    try:
        with matplotlib.rc_context(rc):
            yield preset
    finally:
        _preset.reset(token)


COLORS = matplotlib.colormaps["tab10"].colors

# Animation: sim time between frames and playback rate; 8 ms at 25 fps is 0.2x real time, slow
# enough to see a 0.2 s stance in ~25 frames. MAX_FRAMES bounds the GIF whatever hops are asked.
ANIM_FRAME_DT_S = 0.008
ANIM_FPS = 25
ANIM_MAX_FRAMES = 150
ANIM_DPI = 80
BODY_W_M, BODY_H_M = 0.22, 0.12  # drawn body box centred on the hip, roughly FRANK's frame


def _ms(size: float) -> float:
    """A marker size [pt] of the screen layout, scaled for the current preset."""
    return size * _preset.get().marker_scale


class Skip(Exception):
    """A figure that this run's data cannot support; the message says which columns are missing."""


@dataclass
class FigureFile:
    key: str  # file stem, e.g. "fig4_stance_tracking" or "fig4_stance_tracking_<run>"
    title: str
    caption: str
    run: str | None  # None for figures spanning all runs
    files: list[Path] = field(default_factory=list)
    base: str = ""  # the figure's kind ("fig4_stance_tracking"), same for every run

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
    """A figure laid out for the screen at ``size`` [in], resized to the current preset's width."""
    preset = _preset.get()
    w, h = size
    if preset.name != "screen":
        h = max(1.6, h * preset.height_scale * (preset.width_in / 6.4) ** 0.5)
        w = preset.width_in
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def save_figure(fig: Figure, out_dir: Path, stem: str, fmt: str = "pdf") -> list[Path]:
    """PNG (for the page) plus ``fmt`` if it is "pdf" or "svg"; returns the paths written."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r} is not one of {', '.join(FORMATS)}")
    paths = [out_dir / f"{stem}.png"]
    fig.savefig(paths[0], dpi=_preset.get().dpi)
    if fmt != "png":
        paths.append(out_dir / f"{stem}.{fmt}")
        # The PNG's draw already placed the axes (in figure fractions, so independent of dpi);
        # freezing them spares the vector file a second constrained-layout solve.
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


def stance_hops(run: LoadedRun) -> list[int]:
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


def select_hops(run: LoadedRun, hops: Sequence[int] | None, warnings: list[str], n: int = 3) -> list[int]:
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


def _stance_rows(run: LoadedRun, hop: int) -> np.ndarray:
    stance = stance_mask(run)
    return np.flatnonzero(stance & (run.trace["step"] == hop))


def _time_since_td(run: LoadedRun, hop: int, rows: np.ndarray) -> np.ndarray:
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


def _any_finite(table, name: str, rows: np.ndarray | None = None) -> bool:
    if name not in table:
        return False
    v = table[name] if rows is None else table[name][rows]
    return bool(np.any(np.isfinite(v)))


def truth(run: LoadedRun) -> str:
    """What trace.csv's L, L̇, L_a are: the simulated plant's state, or on hardware the
    controller's estimate after the tick's sample (docs/hardware.md)."""
    return "the estimate" if run.source == "hardware" else "plant truth"


def stance_tracking(run: LoadedRun, hops: list[int]) -> Figure:
    _require(run.trace, ("t", "step", "phase", "L"), "trace.csv")
    if not hops:
        raise Skip("no hops with stance ticks in trace.csv")
    tr = run.trace
    stance_rows = np.concatenate([_stance_rows(run, h) for h in hops])
    has_ref = _any_finite(tr, "L_ref", stance_rows)
    # (column, reference column or None, y label); a panel whose data is all NaN in the drawn
    # stances (the baseline has no reference and no model L̈) is left out, not drawn empty.
    panels = [("L", "L_ref" if has_ref else None, r"$L$ [m]")]
    if has_ref:
        # PFL tracks to well under a millimetre, where L and L_ref overlap: show the error itself.
        panels.append(("L_err_mm", None, r"$L - L_{ref}$ [mm]"))
    if _any_finite(tr, "Ld", stance_rows):
        panels.append(("Ld", "Ld_ref" if _any_finite(tr, "Ld_ref", stance_rows) else None,
                       r"$\dot L$ [m/s]"))
    if _any_finite(tr, "Ldd", stance_rows) or _any_finite(tr, "Ldd_ref", stance_rows):
        panels.append(("Ldd", "Ldd_ref" if _any_finite(tr, "Ldd_ref", stance_rows) else None,
                       r"$\ddot L$ [m/s$^2$]"))
    if _any_finite(tr, "La", stance_rows):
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
            if ref is not None:
                ax.plot(t, tr[ref][rows], color=color, lw=1.0, ls="--")
    for ax, (_, ref, ylabel) in zip(axes[:, 0], panels):
        ax.set_ylabel(ylabel)
    actual = Line2D([], [], color="0.3", ls="-", label=f"actual: {truth(run)}")
    extra = [actual, _REF_STYLE] if has_ref else [actual]
    _style_legend(axes[0, 0], extra, loc="best", ncol=2)
    axes[-1, 0].set_xlabel("time since touch-down [s]")
    names = [p[0] for p in panels]
    if "Ldd" in names:
        axes[names.index("Ldd"), 0].set_title(
            r"$\ddot L$: the controller's model on its estimated state"
            + (" (not plant truth)" if run.source == "sim" else ""),
            fontsize="small", loc="left")
    if not has_ref:
        axes[0, 0].set_title(f"{run.controller_kind or 'this'} controller: no stance reference "
                             f"to track", fontsize="small", loc="left")
    fig.suptitle(f"Stance tracking (Fig. 4): {run.label}")
    return fig


def stance_tracking_caption(run: LoadedRun, hops: Sequence[int]) -> str:
    tr = run.trace
    if tr is not None and _any_finite(tr, "L_ref"):
        return (f"Leg length L, its rate L̇ (solid: {truth(run)} from trace.csv) against the "
                f"references L_ref, L̇_ref, L̈_ref (dashed), the tracking error L − L_ref, the "
                f"controller's model L̈ on its estimated state, and the SEA position L_a, in "
                f"stance of hops {_list(hops)}.")
    return (f"Leg length L, its rate L̇ and the SEA position L_a ({truth(run)} from trace.csv) in "
            f"stance of hops {_list(hops)}. This controller plans no stance trajectory, so there "
            f"is no reference to draw.")


# --- Fig. 5: apex tracking ------------------------------------------------------------------


# a legend in a row above its panel: per-step markers leave no free corner inside it
_ABOVE = dict(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, frameon=False, borderaxespad=0.2)


def _above(ncol: int = 3) -> dict:
    """Legend keywords for a row above the panel; a one-column paper figure stacks them."""
    narrow = _preset.get().width_in < 5.0
    return {**_ABOVE, "ncol": 1 if narrow else ncol}


def apex_tracking(run: LoadedRun) -> Figure:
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
    ax.plot(step, st["h_apex"], "o", color=COLORS[0], ms=_ms(4), label=r"achieved $h_{apex}$")
    ax.set_ylabel("apex height [m]")
    _mark_clamped(axes[:, 0], st)
    ax.legend(**_above())
    i = 1
    if has_err:
        err = st["apex_error_pct"]
        ax = axes[i, 0]
        i += 1
        ax.bar(step, err, color=COLORS[0], width=0.6, label="per step", zorder=2)
        mean, std = mean_std(err)
        if math.isfinite(mean):
            ax.axhspan(max(mean - std, 0.0), mean + std, color=COLORS[1], alpha=0.25, zorder=0,
                       label=f"mean ± std = {mean:.2g} ± {std:.2g} %")
            ax.axhline(mean, color=COLORS[1], lw=1.0, zorder=3)
        ax.set_ylabel("apex error [% of\n$h_{cmd} - L_0 -$ ground]")
        ax.legend(**_above())
    if has_xd:
        ax = axes[i, 0]
        if "xdot_cmd" in st and np.any(np.isfinite(st["xdot_cmd"])):
            ax.step(step, st["xdot_cmd"], where="mid", color="k", lw=1.2, label=r"commanded $\dot x$")
        ax.plot(step, st["xdot_apex"], "s-", color=COLORS[2], ms=_ms(3), lw=1.0, label=r"achieved $\dot x$")
        ax.set_ylabel(r"$\dot x$ at apex [m/s]")
        ax.legend(**_above())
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


def adaptation(run: LoadedRun) -> Figure:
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
        ax.plot(st["step"], d, "o-", color=COLORS[1], ms=_ms(3), lw=1.0, label="learnt correction")
        ax.set_ylabel(f"{label}\n[{unit}]")
        ax.legend(loc="best")
    _mark_clamped(axes[:, 0], st)
    axes[-1, 0].set_xlabel("step")
    fig.suptitle(f"Adaptation: what the planner aimed at, minus the command: {run.label}")
    return fig


# --- Fig. 6: actuator profile ---------------------------------------------------------------

HOLD_SPEED_M_S = 1e-4  # |dL_lin/dt| below this is the hold at L_a0 (the moves run at ~0.5 m/s)


def policy_marks(t: np.ndarray, la_ref: np.ndarray) -> tuple[float, float] | None:
    """(L_a0 [m], t_s [s]) of a planned profile: the hold before its last move, as in eq. 8.

    L_lin moves to L_a0, holds, and from t_s moves towards a travel limit; the corners are
    rounded, so the hold is found as the last run of ticks where the profile does not move
    that is followed by a move. None when the profile has no such hold (no thrust).
    """
    ok = np.isfinite(la_ref)
    t, la = t[ok], la_ref[ok]
    if t.size < 3:
        return None
    speed = np.abs(np.diff(la) / np.diff(t))
    hold = speed < HOLD_SPEED_M_S
    moving_after = np.flatnonzero(~hold)
    if not hold.any() or moving_after.size == 0:
        return None
    last_hold = np.flatnonzero(hold & (np.arange(hold.size) < moving_after[-1]))
    if last_hold.size == 0:
        return None
    end = last_hold[-1]
    return float(la[end + 1]), float(t[end + 1])  # diff i spans samples i..i+1


def actuator_profile(run: LoadedRun, hops: list[int]) -> Figure:
    _require(run.trace, ("t", "step", "phase", "La"), "trace.csv")
    if not hops:
        raise Skip("no hops with stance ticks in trace.csv")
    has_plan = _any_finite(run.trace, "La_ref", np.concatenate([_stance_rows(run, h) for h in hops]))
    fig, axes = _new_figure(1, size=(6.4, 3.4))
    ax = axes[0, 0]
    marks = []
    for k, hop in enumerate(hops):
        rows = _stance_rows(run, hop)
        if rows.size == 0:
            continue
        t = _time_since_td(run, hop, rows)
        color = COLORS[k % len(COLORS)]
        ax.plot(t, run.trace["La"][rows], color=color, lw=1.4, label=f"hop {hop}")
        if has_plan:
            la_ref = run.trace["La_ref"][rows]
            ax.plot(t, la_ref, color=color, lw=1.2, ls=":")
            m = policy_marks(t, la_ref)
            if m is not None:
                la0, ts = m
                ax.plot([t[0], ts], [la0, la0], color=color, lw=0.8, ls="-.", alpha=0.8)
                ax.axvline(ts, color=color, lw=0.8, ls="-.", alpha=0.8)
                marks.append(f"hop {hop}: $L_{{a0}}$ = {la0:.3f} m, $t_s$ = {ts:.3f} s")
    extra = [Line2D([], [], color="0.3", label=r"actual $L_a$ (" + truth(run) + ")")]
    if has_plan:
        extra.append(Line2D([], [], color="0.3", ls=":", label=r"planned $L_{lin}(t)$"))
        if marks:
            extra.append(Line2D([], [], color="0.3", ls="-.", lw=0.8,
                                label=r"$L_{a0}$ and $t_s$ of the plan"))
    _style_legend(ax, extra, loc="upper left", fontsize="small")
    if marks:
        ax.text(0.99, 0.03, "\n".join(marks), transform=ax.transAxes, ha="right", va="bottom",
                fontsize="x-small", bbox=dict(fc="white", ec="0.8", alpha=0.85))
    if not has_plan:
        ax.set_title(f"{run.controller_kind or 'this'} controller: no planned profile",
                     fontsize="small", loc="left")
    ax.set_xlabel("time since touch-down [s]")
    ax.set_ylabel(r"SEA position $L_a$ [m]")
    fig.suptitle(f"Actuator profile against actual $L_a$ (Fig. 6): {run.label}")
    return fig


def actuator_profile_caption(run: LoadedRun, hops: Sequence[int]) -> str:
    if run.trace is not None and _any_finite(run.trace, "La_ref"):
        return (f"Planned actuator profile L_lin(t) (La_ref, dotted) against the actual SEA "
                f"position L_a (solid), hops {_list(hops)}. L_lin is the paper's eq. 8 policy: to "
                f"L_a0 at full speed, hold, from t_s at full speed towards a travel limit; its "
                f"corners are rounded by constant accelerations (a sharp corner is a jump in the "
                f"reference's jerk), which is why it looks smooth. Dash-dotted: each plan's L_a0 "
                f"and t_s (the paper's example: L_a0 = 0.03 m, t_s = 0.118 s).")
    return (f"Actual SEA position L_a in stance of hops {_list(hops)}. This controller plans no "
            f"actuator profile, so there is no L_lin(t) to compare with.")


# --- Fig. 7: step lengths -------------------------------------------------------------------


def step_lengths(run: LoadedRun) -> Figure:
    if run.steps is None or "step_length_cmd" not in run.steps:
        raise Skip("no step_length_cmd column (not a step-length run)")
    _require(run.steps, ("step", "step_length_cmd", "step_length"), "steps.csv")
    st = run.steps
    step = st["step"]
    # A step length needs the previous foothold: step 0 (NaN) is undefined, neither met nor
    # infeasible, and is left out of every series.
    defined = np.isfinite(st["step_length"])
    has_err = "step_length_error" in st and np.any(np.isfinite(st["step_length_error"]))
    fig, axes = _new_figure(1 + has_err, size=(6.4, 3.0 + 2.0 * has_err))
    ax = axes[0, 0]
    cmd = np.where(defined, st["step_length_cmd"], np.nan)
    ax.step(step, cmd, where="mid", color="k", lw=1.2, label="commanded $S_{ref}$")
    if "step_length_pred" in st:
        ax.plot(step, st["step_length_pred"], "x", color=COLORS[1], ms=_ms(6),
                label="optimizer solution")
    ax.plot(step, st["step_length"], "o", color=COLORS[0], ms=_ms(4), mfc="none", label="achieved $S$")
    infeasible = np.zeros(step.size, dtype=bool)
    if "feasible" in st:
        # only commands the planner judged infeasible (feasible == 0); NaN is "no plan"
        infeasible = defined & (st["feasible"] == 0)
        for a in axes[:, 0]:
            for s in step[infeasible]:
                a.axvspan(s - 0.5, s + 0.5, color="0.5", alpha=0.2, lw=0)
        if infeasible.any():
            ax.plot([], [], "s", color="0.5", alpha=0.4, label="infeasible command")
    ax.set_ylabel("step length $S$ [m]")
    ax.legend(**_above(4))
    if has_err:
        ax = axes[1, 0]
        err_um = 1e6 * st["step_length_error"]
        ax.axhline(0.0, color="k", lw=0.8)
        ax.plot(step, err_um, "o-", color=COLORS[0], ms=_ms(3), lw=0.8, label="achieved − commanded")
        if "step_length_pred" in st:
            ax.plot(step, 1e6 * (st["step_length_pred"] - st["step_length_cmd"]), "x",
                    color=COLORS[1], ms=_ms(5), label="optimizer − commanded")
        ok = defined & ~infeasible
        mean, std = mean_std(err_um[ok])
        if math.isfinite(mean):
            ax.axhspan(mean - std, mean + std, color=COLORS[0], alpha=0.15, lw=0,
                       label=f"mean ± std (feasible) = {mean:.0f} ± {std:.0f} µm")
        ax.set_ylabel("step-length error [µm]")
        ax.legend(**_above(3))
    axes[-1, 0].set_xlabel("step")
    fig.suptitle(f"Step lengths (Fig. 7): {run.label}")
    return fig


# --- Fig. 2: runs compared ------------------------------------------------------------------

VERTICAL_XDOT_M_S = 0.05  # an apex speed command below this is vertical hopping (Fig. 2, top)
LOG_FLOOR_PCT = 1e-3  # apex errors below this sit on the log axis' floor


def _xdot_command(run: LoadedRun) -> float:
    st = run.steps
    if "xdot_cmd" in st and np.any(np.isfinite(st["xdot_cmd"])):
        return float(np.nanmedian(st["xdot_cmd"]))
    td = run.config.get("touchdown") if isinstance(run.config, dict) else None
    try:
        return float(td.get("xdot_r")) if isinstance(td, dict) else math.nan
    except (TypeError, ValueError):
        return math.nan


def comparison_title(runs: Sequence[LoadedRun]) -> str:
    """What the compared runs differ in: controllers, sim against hardware, or other settings."""
    controllers = {r.controller_kind for r in runs}
    sources = {r.source for r in runs}
    if len(controllers) > 1:
        return "controllers compared"
    what = next(iter(controllers)) or "one controller"
    if len(sources) > 1:
        return f"simulation against hardware, {what}"
    return f"runs of {what} compared"


def apex_comparison(runs: Sequence[LoadedRun]) -> Figure:
    usable = [r for r in runs if r.steps is not None and r.steps.has("step", "h_apex")
              and np.any(np.isfinite(r.steps["h_apex"]))]
    if len(usable) < 2:
        raise Skip("needs two or more runs with h_apex in steps.csv")
    has_err = any("apex_error_pct" in r.steps for r in usable)
    # Paper Fig. 2: vertical hopping and forward motion side by side, when both are here.
    xdot = {r.name: _xdot_command(r) for r in usable}
    groups = [("vertical hopping", [r for r in usable if abs(xdot[r.name]) < VERTICAL_XDOT_M_S]),
              ("forward motion", [r for r in usable if not abs(xdot[r.name]) < VERTICAL_XDOT_M_S])]
    groups = [g for g in groups if g[1]]
    n = 1 + has_err
    ncol = len(groups)
    fig, axes = _new_figure(n, ncol, size=(6.4 if ncol == 1 else 9.0,
                                           2.4 * n + 0.5 + 0.2 * (len(usable) + 1)))
    colors = {r.name: COLORS[k % len(COLORS)] for k, r in enumerate(usable)}
    handles, labels = [], []
    for c, (title, group) in enumerate(groups):
        ax = axes[0, c]
        drawn_cmd: list[np.ndarray] = []
        for run in group:
            st, color = run.steps, colors[run.name]
            if "h_cmd" in st and not any(
                cm.shape == st["h_cmd"].shape and np.allclose(cm, st["h_cmd"], equal_nan=True)
                for cm in drawn_cmd
            ):
                # Runs sharing a command sequence get one commanded line, so differences stand out.
                (line,) = ax.step(st["step"], st["h_cmd"], where="mid", color="k", lw=1.0,
                                  ls="-" if not drawn_cmd else ":")
                lab = "commanded $h_{cmd}$" if not drawn_cmd else f"commanded ({run.name})"
                if lab not in labels:
                    handles.append(line)
                    labels.append(lab)
                drawn_cmd.append(st["h_cmd"])
            (line,) = ax.plot(st["step"], st["h_apex"], "o-", color=color, ms=_ms(3), lw=0.8)
            label = run.label
            if "apex_error_pct" in st:
                mean, std = mean_std(st["apex_error_pct"])
                if math.isfinite(mean):
                    label += f": apex error {mean:.2g} ± {std:.2g} %"
                axes[1, c].plot(st["step"], np.maximum(st["apex_error_pct"], LOG_FLOOR_PCT),
                                "o-", color=color, ms=_ms(3), lw=0.8)
            handles.append(line)
            labels.append(label)
        speeds = np.array([xdot[r.name] for r in group])
        v = float(np.median(speeds[np.isfinite(speeds)])) if np.isfinite(speeds).any() else math.nan
        ax.set_title(f"{title}" + (f", $\\dot x_{{cmd}}$ = {v:.2g} m/s" if math.isfinite(v) else ""),
                     fontsize="small")
        if c == 0:
            ax.set_ylabel("apex height [m]")
        if has_err:
            # PFL's errors are hundredths of a percent, the baseline's tens: only a log axis
            # shows both.
            axes[1, c].set_yscale("log")
            if c == 0:
                axes[1, c].set_ylabel("apex error [% of\n$h_{cmd} - L_0 -$ ground], log")
        axes[-1, c].set_xlabel("step")
    if has_err:
        lo = min(a.get_ylim()[0] for a in axes[1, :])
        hi = max(a.get_ylim()[1] for a in axes[1, :])
        for a in axes[1, :]:
            a.set_ylim(lo, hi)
    # Below the axes: run names are long, and inside they would hide the data.
    fig.legend(handles, labels, loc="outside lower center", ncol=1 if ncol == 1 else 2)
    fig.suptitle(f"Apex height and error per step, {comparison_title(usable)} (Fig. 2)")
    return fig


def apex_comparison_caption(runs: Sequence[LoadedRun]) -> str:
    usable = [r for r in runs if r.steps is not None and r.steps.has("step", "h_apex")]
    vertical = any(abs(_xdot_command(r)) < VERTICAL_XDOT_M_S for r in usable)
    note = "" if vertical else (
        " The paper's top panel, vertical hopping, needs a run with no forward speed "
        "(--set touchdown.xdot_r=0 --set initial.xdot=0, as make compare does); none is "
        "among these runs.")
    return (f"Achieved apex height and apex error per step, {comparison_title(usable)}; errors on "
            f"a log axis (floor {LOG_FLOOR_PCT:g} %), the legend gives each run's mean ± std."
            + note)


# --- phase portraits ------------------------------------------------------------------------


def phase_portrait(run: LoadedRun, hops: list[int]) -> Figure:
    tr = run.trace
    _require(tr, ("phase",), "trace.csv")
    leg = tr.has("L", "Ld", "step")
    hip = tr.has("y", "yd")
    if not (leg or hip):
        raise Skip("trace.csv lacks L, Ld and y, yd")
    fig, axes = _new_figure(1, leg + hip, size=(4.0 * (leg + hip) + 0.8, 3.6), sharex=False)
    col = 0
    stance = stance_mask(run)
    extra: list[Line2D] = []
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
        ax.set_title("leg in stance", fontsize="medium")
        if tr.has("L_ref", "Ld_ref") and hops:
            extra.append(Line2D([], [], color="0.3", ls="--", label="reference (dashed)"))
    if hip:
        ax = axes[0, col]
        y, yd = tr["y"], tr["yd"]
        ax.plot(_thin(y), _thin(yd), color="0.6", lw=0.6, label="hip in flight")
        ys, yds = np.where(stance, y, np.nan), np.where(stance, yd, np.nan)
        ax.plot(_thin(ys), _thin(yds), color=COLORS[3], lw=1.0, label="hip in stance")
        ax.set_xlabel(r"hip height $y$ [m]")
        ax.set_ylabel(r"$\dot y$ [m/s]")
        ax.set_title("hip, whole run", fontsize="medium")
    # One legend under both panels: loc="best" inside a closed orbit still lands on the data.
    handles = [h for a in axes[0, :col + hip] for h in a.get_legend_handles_labels()[0]] + extra
    if handles:
        fig.legend(handles=handles, loc="outside lower center",
                   ncol=2 if _preset.get().width_in < 5.0 else min(len(handles), 5))
    fig.suptitle(f"Phase portraits: {run.label}")
    return fig


# --- current use ----------------------------------------------------------------------------


def current_use(run: LoadedRun, hops: Sequence[int] | None = None) -> Figure:
    """Where in stance |u_leg| sits at the limit, and for how long per hop.

    Top: |u_leg| against time since touch-down for every stance (grey), ``hops`` in colour,
    saturated ticks in red. Bottom: the time at the limit per hop [ms]. Without the trace's
    currents, the per-hop saturated share from steps.csv.
    """
    st = run.steps
    _require(st, ("step",), "steps.csv")
    tr = run.trace
    u_max = run.u_max
    stance = stance_mask(run)
    if tr is None or stance is None or not tr.has("t", "step", "u_leg") or u_max is None \
            or not stance.any():
        return _current_use_steps(run)
    step_col = tr["step"]
    t_td = {}
    if st.has("step", "t_td"):
        t_td = {int(s): float(t) for s, t in zip(st["step"], st["t_td"]) if np.isfinite(t)}
    hop_ids = sorted({int(s) for s in step_col[stance][np.isfinite(step_col[stance])]})
    sat_ms = []
    dt = float(np.median(np.diff(tr["t"]))) if tr.n_rows > 1 else 0.001
    chosen = set(hops or [])
    bundle_t, bundle_u, sat_t, sat_u = [], [], [], []
    where_sat = []
    for hop in hop_ids:
        rows = np.flatnonzero(stance & (step_col == hop))
        t = tr["t"][rows] - t_td.get(hop, tr["t"][rows[0]])
        u = np.abs(tr["u_leg"][rows])
        sat = u >= u_max * (1.0 - SAT_REL_TOL)
        sat_ms.append(1e3 * dt * int(sat.sum()))
        bundle_t += [t, [np.nan]]
        bundle_u += [u, [np.nan]]
        sat_t.append(t[sat])
        sat_u.append(u[sat])
        if sat.any():
            where_sat.append(t[sat])
    sat_ms = np.array(sat_ms)
    # the duration panel only when some stance saturates: a row of zero bars says nothing
    fig, axes = _new_figure(2 if where_sat else 1, size=(6.4, 5.0 if where_sat else 3.0),
                            sharex=False)
    ax = axes[0, 0]
    ax.plot(np.concatenate(bundle_t), np.concatenate(bundle_u), color="0.7", lw=0.6,
            label="every stance")
    for k, hop in enumerate(h for h in hop_ids if h in chosen):
        rows = np.flatnonzero(stance & (step_col == hop))
        t = tr["t"][rows] - t_td.get(hop, tr["t"][rows[0]])
        ax.plot(t, np.abs(tr["u_leg"][rows]), color=COLORS[k % len(COLORS)], lw=1.1,
                label=f"hop {hop}")
    if any(s.size for s in sat_t):
        ax.plot(np.concatenate(sat_t), np.concatenate(sat_u), "|", color="r", ms=_ms(8),
                label="at the limit")
    ax.axhline(u_max, color="r", lw=1.0, ls="--", label=f"$u_{{max}}$ = {u_max:g} A")
    ax.set_xlabel("time since touch-down [s]")
    ax.set_ylabel(r"$|u_{leg}|$ in stance [A]")
    ax.set_ylim(0, u_max * 1.12)
    ax.legend(**_above(3))
    n_sat = int((sat_ms > 0).sum())
    if where_sat:
        ax_dur = axes[1, 0]
        ax_dur.bar(hop_ids, sat_ms, color=COLORS[3], width=0.7)
        ax_dur.set_xlabel("step")
        ax_dur.set_ylabel("time at the limit\nper stance [ms]")
        ax_dur.set_ylim(bottom=0, top=float(sat_ms.max()) * 1.15)
        w = np.concatenate(where_sat)
        ax_dur.set_title(f"{n_sat} of {len(hop_ids)} stances reach the limit, for "
                         f"{np.median(sat_ms[sat_ms > 0]):.0f} ms (median), at "
                         f"{w.min():.3f}–{w.max():.3f} s after touch-down",
                         fontsize="small", loc="left")
    else:
        # lower right, under the limit line: the legend row above leaves no room for a title
        ax.text(0.99, 0.86, f"no stance of {len(hop_ids)} reaches the limit (peak "
                f"{np.nanmax(np.concatenate(bundle_u)):.2f} A)", transform=ax.transAxes,
                ha="right", va="top", fontsize="small")
    fig.suptitle(f"Leg current in stance: {run.label}")
    return fig


def _current_use_steps(run: LoadedRun) -> Figure:
    st = run.steps
    has_peak, has_sat = "u_peak" in st, "sat_share" in st
    if not (has_peak or has_sat):
        raise Skip("steps.csv lacks u_peak and sat_share, trace.csv lacks u_leg")
    fig, axes = _new_figure(has_peak + has_sat, size=(6.4, 2.2 * (has_peak + has_sat) + 0.6))
    i = 0
    if has_peak:
        ax = axes[i, 0]
        i += 1
        ax.plot(st["step"], st["u_peak"], "o", color=COLORS[0], ms=_ms(4), label="peak per stance")
        if run.u_max is not None:
            ax.axhline(run.u_max, color="r", lw=1.0, ls="--", label=f"$u_{{max}}$ = {run.u_max:g} A")
        ax.legend(**_above())
        ax.set_ylabel(r"peak $|u_{leg}|$ in stance [A]")
    if has_sat:
        ax = axes[i, 0]
        ax.bar(st["step"], 100.0 * st["sat_share"], color=COLORS[3], width=0.7)
        ax.set_ylabel("saturated stance ticks [%]")
        ax.set_ylim(bottom=0)
    axes[-1, 0].set_xlabel("step")
    fig.suptitle(f"Leg current per step (no trace currents): {run.label}")
    return fig


# --- runs overlaid ---------------------------------------------------------------------------


def _overlay_hop(runs: Sequence[LoadedRun], hops: Sequence[int] | None) -> int | None:
    common = None
    for run in runs:
        have = set(stance_hops(run))
        common = have if common is None else common & have
    if not common:
        return None
    if hops:
        asked = [h for h in hops if h in common]
        if asked:
            return asked[0]
    ordered = sorted(common)
    return ordered[len(ordered) // 2]


def stance_overlay(runs: Sequence[LoadedRun], hops: Sequence[int] | None = None) -> Figure:
    """One hop of every run on shared axes: L, L_a and |u_leg| against time since touch-down."""
    usable = [r for r in runs if r.trace is not None and r.trace.has("t", "step", "phase", "L")]
    if len(usable) < 2:
        raise Skip("needs two or more runs with a stance trace")
    hop = _overlay_hop(usable, hops)
    if hop is None:
        raise Skip("the runs share no hop with stance ticks")
    chans = [("L", r"$L$ [m]", 1.0)]
    if all("La" in r.trace for r in usable):
        chans.append(("La", r"$L_a$ [m]", 1.0))
    if all("u_leg" in r.trace for r in usable):
        chans.append(("u_leg", r"$u_{leg}$ [A]", 1.0))
    fig, axes = _new_figure(len(chans), size=(6.4, 1.8 * len(chans) + 0.4 + 0.2 * len(usable)))
    for k, run in enumerate(usable):
        rows = _stance_rows(run, hop)
        t = _time_since_td(run, hop, rows)
        for ax, (col, _, scale) in zip(axes[:, 0], chans):
            # Each later run thinner: a hardware run on the emulator can match its simulation
            # to the pixel, and equal widths would hide the first line under the second.
            ax.plot(t, scale * run.trace[col][rows], color=COLORS[k % len(COLORS)],
                    lw=max(0.8, 2.6 - 0.9 * k),
                    label=overlay_label(run) if ax is axes[0, 0] else None)
            if col == "L" and _any_finite(run.trace, "L_ref", rows):
                ax.plot(t, run.trace["L_ref"][rows], color=COLORS[k % len(COLORS)], lw=0.9,
                        ls="--")
    for ax, (col, label, _) in zip(axes[:, 0], chans):
        ax.set_ylabel(label)
    u_max = {r.u_max for r in usable} - {None}
    if "u_leg" in [c[0] for c in chans]:
        for u in u_max:
            axes[-1, 0].axhline(u, color="r", lw=0.8, ls="--")
            axes[-1, 0].axhline(-u, color="r", lw=0.8, ls="--")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles.append(Line2D([], [], color="0.3", ls="--", lw=0.9))
    labels.append("$L_{ref}$ (dashed)")
    if u_max:
        handles.append(Line2D([], [], color="r", ls="--", lw=0.8))
        labels.append(r"$\pm u_{max}$")
    fig.legend(handles, labels, loc="outside lower center", ncol=2)
    axes[-1, 0].set_xlabel("time since touch-down [s]")
    fig.suptitle(f"Stance of hop {hop}, runs overlaid")
    return fig


def overlay_label(run: LoadedRun) -> str:
    """Which run a line is, whether it was simulated or on hardware, and what its L is: a sim
    and a hardware run of one config overlaid compare plant truth with an estimate."""
    return f"{run.label}: {'hardware' if run.source == 'hardware' else 'simulated'}, actual: {truth(run)}"


def overlay_caption(runs: Sequence[LoadedRun], hops: Sequence[int] | None) -> str:
    hop = _overlay_hop([r for r in runs if r.trace is not None], hops)
    return (f"Hop {hop} of every run on shared axes: leg length L (dashed: L_ref where the "
            f"controller has one), SEA position L_a and leg current against time since "
            f"touch-down. --hops picks the hop."
            + (" Simulated runs log the plant's truth; hardware runs log the controller's "
               "estimate after each tick's sample (docs/hardware.md), and their current is what "
               "the host sent." if len({r.source for r in runs}) > 1 else ""))


# --- public API: one call per figure ------------------------------------------------------


def _as_run(run: LoadedRun | Path | str) -> LoadedRun:
    return run if isinstance(run, LoadedRun) else load_run(Path(run))


def _hops_for(run: LoadedRun, hops: Sequence[int] | None) -> list[int]:
    return select_hops(run, hops, [])


def fig2_comparison(runs: Sequence[LoadedRun | Path | str]) -> Figure:
    """Fig. 2: apex height and error per step of several runs (vertical / forward columns)."""
    return apex_comparison([_as_run(r) for r in runs])


def fig4_stance(run: LoadedRun | Path | str, hops: Sequence[int] | None = None) -> Figure:
    """Fig. 4: L, L̇, L̈ against their references in stance of ``hops`` (default: three)."""
    run = _as_run(run)
    return stance_tracking(run, _hops_for(run, hops))


def fig5_apex(run: LoadedRun | Path | str) -> Figure:
    """Fig. 5: commanded and achieved apex height, apex error [% of clearance], apex speed."""
    return apex_tracking(_as_run(run))


def fig6_actuator(run: LoadedRun | Path | str, hops: Sequence[int] | None = None) -> Figure:
    """Fig. 6: planned L_lin(t) with its L_a0 and t_s against the actual L_a."""
    run = _as_run(run)
    return actuator_profile(run, _hops_for(run, hops))


def fig7_steps(run: LoadedRun | Path | str) -> Figure:
    """Fig. 7: commanded, planned and achieved step lengths, and their errors [µm]."""
    return step_lengths(_as_run(run))


def current_figure(run: LoadedRun | Path | str, hops: Sequence[int] | None = None) -> Figure:
    """Where in stance the leg current saturates, and for how long per hop."""
    run = _as_run(run)
    return current_use(run, _hops_for(run, hops))


def phase_figure(run: LoadedRun | Path | str, hops: Sequence[int] | None = None) -> Figure:
    """Leg (L, L̇) in stance and hip (y, ẏ) phase portraits."""
    run = _as_run(run)
    return phase_portrait(run, _hops_for(run, hops))


def adaptation_figure(run: LoadedRun | Path | str) -> Figure:
    """The planner's targets minus the commands per hop (what the adaptation learnt)."""
    return adaptation(_as_run(run))


def overlay_figure(runs: Sequence[LoadedRun | Path | str], hops: Sequence[int] | None = None) -> Figure:
    """One hop of several runs on shared axes (L, L_a, u_leg)."""
    return stance_overlay([_as_run(r) for r in runs], hops)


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
    runs: Sequence[LoadedRun],
    out_dir: Path,
    hops: Sequence[int] | None = None,
    animate: bool = True,
    style_name: str = "screen",
    fmt: str = "pdf",
    progress: Callable[[str], None] | None = None,
) -> FigureSet:
    """Draw every figure the runs' data supports into ``out_dir``.

    ``style_name`` is a key of PRESETS, ``fmt`` the file written next to each PNG (FORMATS);
    ``progress`` is called with each figure's file stem before it is drawn.
    """
    say = progress or (lambda _msg: None)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = FigureSet()
    several = len(runs) > 1

    def stem(base: str, run: LoadedRun | None) -> str:
        return f"{base}_{safe_stem(run.name)}" if (run is not None and several) else base

    def attempt(key: str, title: str, caption: str | Callable[[], str], run: LoadedRun | None,
                build: Callable[[], Figure]) -> None:
        who = f"{run.name}: " if run is not None and several else ""
        say(stem(key, run))
        try:
            with style(style_name):
                fig = build()
                files = save_figure(fig, out_dir, stem(key, run), fmt)
            text = caption() if callable(caption) else caption
        except Skip as why:
            result.skipped.append(f"{who}{title} not drawn: {why}")
            return
        except Exception as exc:  # one broken figure must not cost the whole report
            result.warnings.append(f"{who}{title} failed: {type(exc).__name__}: {exc}")
            return
        result.figures.append(FigureFile(stem(key, run), title, text,
                                         run.name if run else None, files, base=key))

    if several:
        attempt("fig2_apex_error_comparison", f"Apex tracking, {comparison_title(runs)} (Fig. 2)",
                lambda: apex_comparison_caption(runs), None, lambda: apex_comparison(runs))
        attempt("overlay_stance", "Stance of one hop, runs overlaid",
                lambda: overlay_caption(runs, hops), None, lambda: stance_overlay(runs, hops))

    for run in runs:
        chosen = select_hops(run, hops, result.warnings)
        attempt("fig4_stance_tracking", "Stance tracking (Fig. 4)",
                lambda: stance_tracking_caption(run, chosen), run,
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
                lambda: actuator_profile_caption(run, chosen), run,
                lambda: actuator_profile(run, chosen))
        attempt("fig7_step_lengths", "Step lengths (Fig. 7)",
                "Commanded step length, the optimizer's prediction and the achieved step length, "
                "and below the errors against the command in micrometres; grey steps were "
                "infeasible commands; step 0 has no previous foothold, so no step length.", run,
                lambda: step_lengths(run))
        attempt("phase_portrait", "Phase portraits",
                f"Leg length against its rate in stance (grey: all hops; colour: hops "
                f"{_list(chosen)}, dashed their references) and hip height against vertical "
                f"speed over the whole run.", run, lambda: phase_portrait(run, chosen))
        attempt("current_use", "Leg current in stance",
                f"|u_leg| against time since touch-down in every stance (grey; colour: hops "
                f"{_list(chosen)}), ticks at the current limit u_max marked red: where in stance "
                f"the current saturates; below, how long each stance spends at the limit.", run,
                lambda: current_use(run, chosen))
        if run.source == "hardware":  # a simulated run has no link: nothing to show, no skip note
            attempt(LINK_KEY, "Link", lambda: link_caption(run), run, lambda: link_figure(run))
        if animate:
            anim_hops = (select_hops(run, hops, [], n=2) if hops is not None
                         else _middle_pair(stance_hops(run)))
            say(f"{stem('animation', run)} (GIF, the slowest part; --no-animation skips it)")
            _animate(result, run, anim_hops, out_dir / f"{stem('animation', run)}.gif",
                     stem("animation", run), several)
    return result


def _animate(result: FigureSet, run: LoadedRun, hops: list[int], path: Path, key: str,
             several: bool) -> None:
    who = f"{run.name}: " if several else ""
    try:
        with style("screen"):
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
        run.name, [path], base="animation"))


def _middle_pair(available: list[int]) -> list[int]:
    if len(available) <= 2:
        return list(available)
    mid = len(available) // 2
    return available[mid - 1: mid + 1]


def _list(hops: Sequence[int]) -> str:
    return ", ".join(map(str, hops)) if hops else "–"


# --- hardware runs: the link ----------------------------------------------------------------

LINK_KEY = "link"  # the page gives figures of this kind their own "Link" section
DEADLINE_MS = 1.0  # one tick at FRANK's 1 kHz: an answer later than this misses the next tick
U32 = 1 << 32  # TELEMETRY t_us wraps (docs/protocol.md §5)


def horizon_coverage(run: LoadedRun) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per TELEMETRY row: run time [s], missed deadline (0/1), and covered by the horizon (0/1).

    The host's own accounting (hardware/robot.py ``_count_horizon``) redone from the raw logs:
    on a miss the device ran entry j of the command it reports (``cmd_seq``), j = ticks from the
    TELEMETRY that command answered to this one, less one; covered if 1 <= j <= horizon_n
    (docs/protocol.md §5a). commands.csv does not log horizon_n, so the horizon the run asked
    for (``summary.json`` ``horizon``, capped at the device's ``horizon_max``) stands in; a
    command whose horizon was cut shorter makes this count high, which the figure shows against
    summary.json's ``horizon_ticks_played``.
    """
    tel, cmd = run.telemetry, run.commands
    _require(tel, ("rx_ms", "seq", "t_us", "cmd_seq", "late"), "telemetry.csv")
    _require(cmd, ("tx_ms", "seq", "answers_seq"), "commands.csv")
    summary = run.summary or {}
    device = (run.metadata.get("hardware") or {}).get("device") or {}
    h = int(summary.get("horizon") or 0)
    if device.get("horizon_max") is not None:
        h = min(h, int(device["horizon_max"]))
    tick_us = 1e6 / float(device.get("tick_rate_hz") or 1000)
    t_s = tel["rx_ms"] / 1e3
    late = np.nan_to_num(tel["late"]) > 0.5
    covered = np.zeros(tel.n_rows, dtype=bool)
    # Walk both logs in time order: command seqs are 16-bit and telemetry seqs 32-bit, so a
    # seq means the latest frame of that number sent or received so far, as on the host.
    order = np.argsort(cmd["tx_ms"], kind="stable")
    c_tx, c_seq, c_ans = cmd["tx_ms"][order], cmd["seq"][order], cmd["answers_seq"][order]
    answered: dict[int, int] = {}  # command seq -> telemetry seq it answered
    t_us_of: dict[int, float] = {}  # telemetry seq -> its device time [us]
    k = 0
    for i in range(tel.n_rows):
        while k < c_tx.size and c_tx[k] <= tel["rx_ms"][i]:
            answered[int(c_seq[k])] = int(c_ans[k])
            k += 1
        if late[i] and h > 0:
            ans = answered.get(int(tel["cmd_seq"][i]))
            if ans is not None and ans in t_us_of:
                j = round(((tel["t_us"][i] - t_us_of[ans]) % U32) / tick_us) - 1
                covered[i] = 1 <= j <= h
        t_us_of[int(tel["seq"][i])] = tel["t_us"][i]
    return t_s, late, covered


def link_figure(run: LoadedRun) -> Figure:
    """Latency histogram, missed deadlines and horizon ticks over time, current sent vs measured."""
    if run.source != "hardware":
        raise Skip("a simulated run has no link")
    cmd, tel = run.commands, run.telemetry
    _require(cmd, ("tx_ms", "latency_ms", "u_leg_mA"), "commands.csv")
    _require(tel, ("rx_ms", "i_leg_mA"), "telemetry.csv")
    summary = run.summary or {}
    t_s, late, covered = horizon_coverage(run)
    control = (np.round(cmd["kind"]) == 0) if "kind" in cmd else np.ones(cmd.n_rows, bool)
    lat = cmd["latency_ms"][control]
    lat = lat[np.isfinite(lat)]
    if not lat.size:
        raise Skip("commands.csv has no control commands")

    # Legends sit above each panel (as in Fig. 5): inside, they cover the bars piled up at low
    # latency or the late end of a cumulative count, worst at one IEEE column.
    fig, axes = _new_figure(4, size=(6.4, 9.0), sharex=False)
    ax = axes[0, 0]
    hi = max(1.25 * DEADLINE_MS, float(lat.max()) * 1.05)
    ax.hist(lat, bins=np.linspace(0.0, hi, 80), color=COLORS[0], log=True,
            label=f"{lat.size} commands: p50 {np.percentile(lat, 50):.3g}, "
                  f"p99 {np.percentile(lat, 99):.3g}, max {lat.max():.3g} ms")
    ax.axvline(DEADLINE_MS, color="r", ls="--", lw=1.0, gid="deadline",
               label=f"deadline {DEADLINE_MS:g} ms (one tick)")
    ax.set_xlabel("latency: telemetry received → command written [ms]")
    ax.set_ylabel("commands (log)")
    ax.legend(**_above(1))

    time_axes = axes[1:, 0]
    for other in time_axes[1:]:
        other.sharex(time_axes[0])
    ax = time_axes[0]
    ax.step(t_s, np.cumsum(late), where="post", color=COLORS[3], lw=1.2,
            label=f"missed deadlines, cumulative: {int(late.sum())} ({100 * late.mean():.2g} % of ticks)")
    ax.step(t_s, np.cumsum(late & ~covered), where="post", color="0.3", lw=1.0,
            label="of which past the horizon (stale setpoint)")
    if summary.get("missed_deadlines") is not None:
        ax.axhline(float(summary["missed_deadlines"]), color="0.5", ls=":", lw=0.9, gid="summary",
                   label="summary.json missed_deadlines")
    ax.set_ylabel("missed [ticks]")
    ax.legend(**_above(1))

    ax = time_axes[1]
    ax.step(t_s, np.cumsum(covered), where="post", color=COLORS[2], lw=1.2,
            label=f"played from the horizon, cumulative: {int(covered.sum())} "
                  f"(horizon {summary.get('horizon', '–')})")
    if summary.get("horizon_ticks_played") is not None:
        ax.axhline(float(summary["horizon_ticks_played"]), color="0.5", ls=":", lw=0.9,
                   gid="summary", label="summary.json horizon_ticks_played")
    ax.set_ylabel("horizon (1.1) [ticks]")
    ax.legend(**_above(1))

    ax = time_axes[2]
    ax.step(_thin(cmd["tx_ms"] / 1e3), _thin(cmd["u_leg_mA"] / 1e3), where="post", color=COLORS[0],
            lw=1.0, label=r"commanded $u_{leg}$")
    ax.plot(_thin(tel["rx_ms"] / 1e3), _thin(tel["i_leg_mA"] / 1e3), color=COLORS[1], lw=0.8,
            alpha=0.85, label="measured")
    if run.u_max is not None:
        for k, u in enumerate((run.u_max, -run.u_max)):
            ax.axhline(u, color="r", ls="--", lw=0.8, gid="u_max",
                       label=r"$\pm u_{max}$" if k == 0 else None)
    ax.set_ylabel("leg current [A]")
    ax.set_xlabel("host time since the run started [s]")
    ax.legend(**_above(3))
    fig.suptitle(f"Link: {run.label}")
    return fig


def link_caption(run: LoadedRun) -> str:
    s = run.summary or {}
    dev = (run.metadata.get("hardware") or {}).get("device") or {}
    return (f"Hardware link of {run.label} (device {dev.get('device_id', '?')}, firmware "
            f"{dev.get('firmware', '?')}, protocol {dev.get('protocol', '?')}): latency from a "
            f"TELEMETRY decoded to its COMMAND written, against the {DEADLINE_MS:g} ms deadline; "
            f"missed deadlines (a tick the device ran on an older command) and the ticks the "
            f"command horizon covered, counted from telemetry.csv and commands.csv against "
            f"summary.json's totals (dotted; the horizon count assumes every command carried the "
            f"full horizon of {s.get('horizon', '–')}); commanded leg current against the "
            f"current the device measured.")


def link_figure_for(run: LoadedRun | Path | str) -> Figure:
    """The hardware link of a run-hardware run (Skip for simulated runs)."""
    return link_figure(_as_run(run))
