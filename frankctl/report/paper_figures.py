"""The paper's figures from a run's CSVs: Fig. 4 (stance tracking), 5 (apex tracking),
6 (actuator profile), 7 (step lengths) and Fig. 2 (runs compared)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .rundir import LoadedRun
from .tables import mean_std
from .canvas import COLORS, Skip, _ms, _new_figure, _preset, fit_title
from .figure_data import HOP_AXIS, _REF_STYLE, _list, hop_stances, _require, _stance_rows, _style_legend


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
    for hop, rows, t, color in hop_stances(run, hops):
        for ax, (actual, ref, _) in zip(axes[:, 0], panels):
            if actual == "L_err_mm":
                ax.plot(t, 1e3 * (tr["L"][rows] - tr["L_ref"][rows]), color=color, lw=1.2)
            elif actual in tr:
                ax.plot(t, tr[actual][rows], color=color, lw=1.4, label=f"hop {hop + 1}")
            if ref is not None:
                # black over the hop's colour: PFL tracks L and L̇ to a fraction of a line's
                # width, and a dashed line in the solid's own colour vanished into it
                ax.plot(t, tr[ref][rows], color="k", lw=0.7, ls="--", zorder=3)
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
    fit_title(fig, f"Stance tracking (Fig. 4): {run.label}")
    return fig


def stance_tracking_caption(run: LoadedRun, hops: Sequence[int]) -> str:
    tr = run.trace
    if tr is not None and _any_finite(tr, "L_ref"):
        return (f"Leg length L, its rate L̇ (solid: {truth(run)} from trace.csv) against the "
                f"references L_ref, L̇_ref, L̈_ref (black dashed), the tracking error L − L_ref, the "
                f"controller's model L̈ on its estimated state, and the SEA position L_a, in "
                f"stance of hops {_list(hops)}.")
    return (f"Leg length L, its rate L̇ and the SEA position L_a ({truth(run)} from trace.csv) in "
            f"stance of hops {_list(hops)}. This controller plans no stance trajectory, so there "
            f"is no reference to draw.")


# --- Fig. 5: apex tracking ------------------------------------------------------------------

# The paper's Fig. 5, FRANK's hardware: "average apex error ... 1.6 % ± 1.3 % of the commanded
# apex height clearance off the ground" (mean, std [%]); the band a run is judged against.
PAPER_FIG5_PCT = (1.6, 1.3)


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
    step = st["step"] + 1  # 1-based, as a person counts hops; steps.csv is 0-based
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
        ax.bar(step, err, color=COLORS[0], width=0.6, label="per hop", zorder=2)
        mean, std = mean_std(err)
        if math.isfinite(mean):
            ax.axhspan(max(mean - std, 0.0), mean + std, color=COLORS[1], alpha=0.25, zorder=0,
                       label=f"this run: mean ± std = {mean:.2g} ± {std:.2g} %")
            ax.axhline(mean, color=COLORS[1], lw=1.0, zorder=3)
        lo, hi = PAPER_FIG5_PCT[0] - PAPER_FIG5_PCT[1], PAPER_FIG5_PCT[0] + PAPER_FIG5_PCT[1]
        ax.axhspan(lo, hi, facecolor="none", edgecolor="0.45", hatch="///", lw=0.6, zorder=1,
                   label=f"paper's Fig. 5, hardware: {PAPER_FIG5_PCT[0]:g} ± {PAPER_FIG5_PCT[1]:g} %")
        ax.set_ylim(bottom=0.0)
        ax.set_ylabel("apex error [% of\n$h_{cmd} - L_0 -$ ground]")
        ax.legend(**_above(2))  # the two bands' numbers make three in a row too wide
    if has_xd:
        ax = axes[i, 0]
        if "xdot_cmd" in st and np.any(np.isfinite(st["xdot_cmd"])):
            ax.step(step, st["xdot_cmd"], where="mid", color="k", lw=1.2, label=r"commanded $\dot x$")
        ax.plot(step, st["xdot_apex"], "s-", color=COLORS[2], ms=_ms(3), lw=1.0, label=r"achieved $\dot x$")
        ax.set_ylabel(r"$\dot x$ at apex [m/s]")
        ax.legend(**_above())
    axes[-1, 0].set_xlabel(HOP_AXIS)
    fit_title(fig, f"Apex tracking (Fig. 5): {run.label}")
    return fig


def _mark_clamped(axes, st) -> None:
    """Grey band on hops whose command was out of reach (steps.csv "clamped")."""
    if "clamped" not in st:
        return
    hops = st["step"][st["clamped"] == 1] + 1  # 1-based, as the x axes
    for ax in axes:
        for s in hops:
            ax.axvspan(s - 0.5, s + 0.5, color="0.5", alpha=0.2, lw=0)
    if hops.size:
        axes[0].plot([], [], "s", color="0.5", alpha=0.4, label="out of reach (clamped)")


# --- Fig. 6: actuator profile ---------------------------------------------------------------

HOLD_SPEED_M_S = 1e-4  # |dL_lin/dt| below this is the hold at L_a0 (the moves run at ~0.5 m/s)


def policy_marks(t: np.ndarray, la_ref: np.ndarray) -> tuple[float, float] | None:
    """(L_a0 [m], t_s [s]) of a planned profile: the hold before its last move, as in eq. 8.

    L_lin moves to L_a0, holds, and from t_s moves towards a travel limit; the corners are
    rounded, so the hold is found as the last run of ticks where the profile does not move
    that is followed by a move. A plan whose hold has no length (t_s the instant L_a0 is
    reached, as the step-length planner often chooses) has no such run: its L_a0 and t_s are
    the turning point, where the profile's rate changes sign. None when the profile has
    neither (no thrust, or one move).
    """
    ok = np.isfinite(la_ref)
    t, la = t[ok], la_ref[ok]
    if t.size < 3:
        return None
    rate = np.diff(la) / np.diff(t)
    hold = np.abs(rate) < HOLD_SPEED_M_S
    moving_after = np.flatnonzero(~hold)
    if moving_after.size == 0:
        return None
    last_hold = np.flatnonzero(hold & (np.arange(hold.size) < moving_after[-1]))
    if last_hold.size:
        end = last_hold[-1]
        return float(la[end + 1]), float(t[end + 1])  # diff i spans samples i..i+1
    # no hold: the last sign change of the rate between two moving ticks
    turns = np.flatnonzero(np.sign(rate[:-1]) * np.sign(rate[1:]) < 0)
    if turns.size == 0:
        return None
    i = turns[-1] + 1  # the sample between the two opposite moves: the extreme of L_lin
    return float(la[i]), float(t[i])


def actuator_profile(run: LoadedRun, hops: list[int]) -> Figure:
    _require(run.trace, ("t", "step", "phase", "La"), "trace.csv")
    if not hops:
        raise Skip("no hops with stance ticks in trace.csv")
    has_plan = _any_finite(run.trace, "La_ref", np.concatenate([_stance_rows(run, h) for h in hops]))
    fig, axes = _new_figure(1, size=(6.4, 4.0))  # taller: the legend rows sit above the axes
    ax = axes[0, 0]
    marked = False
    for hop, rows, t, color in hop_stances(run, hops):
        label = f"hop {hop + 1}"
        if has_plan:
            la_ref = run.trace["La_ref"][rows]
            ax.plot(t, la_ref, color=color, lw=1.2, ls=":")
            m = policy_marks(t, la_ref)
            if m is not None:
                la0, ts = m
                ax.plot([t[0], ts], [la0, la0], color=color, lw=0.8, ls="-.", alpha=0.8)
                ax.axvline(ts, color=color, lw=0.8, ls="-.", alpha=0.8)
                label += f": $L_{{a0}}$ = {la0:.3f} m, $t_s$ = {ts:.3f} s"
                marked = True
            else:
                # said, not left out: a hop without marks read as a drawing fault
                label += ": one move, no $L_{a0}$ or $t_s$ to mark"
        # each hop's marks in its legend entry, above the axes: a box inside the axes covered
        # the last hop's curve
        ax.plot(t, run.trace["La"][rows], color=color, lw=1.4, label=label)
    extra = [Line2D([], [], color="0.3", label=r"actual $L_a$ (" + truth(run) + ")")]
    if has_plan:
        extra.append(Line2D([], [], color="0.3", ls=":", label=r"planned $L_{lin}(t)$"))
        if marked:
            extra.append(Line2D([], [], color="0.3", ls="-.", lw=0.8,
                                label=r"$L_{a0}$ and $t_s$ of the plan"))
    _style_legend(ax, extra, **_above(2), fontsize="small")  # hops in one column, styles in the other
    if not has_plan:
        ax.set_title(f"{run.controller_kind or 'this'} controller: no planned profile",
                     fontsize="small", loc="left")
    ax.set_xlabel("time since touch-down [s]")
    ax.set_ylabel(r"SEA position $L_a$ [m]")
    fit_title(fig, f"Actuator profile against actual $L_a$ (Fig. 6): {run.label}")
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
    step = st["step"] + 1  # 1-based, as a person counts hops; steps.csv is 0-based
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
        # mm, the unit of the summary table, summary.json's readers and the docs: one unit
        # per quantity wherever a person reads it
        err_mm = 1e3 * st["step_length_error"]
        ax.axhline(0.0, color="k", lw=0.8)
        ax.plot(step, err_mm, "o-", color=COLORS[0], ms=_ms(3), lw=0.8, label="achieved − commanded")
        if "step_length_pred" in st:
            ax.plot(step, 1e3 * (st["step_length_pred"] - st["step_length_cmd"]), "x",
                    color=COLORS[1], ms=_ms(5), label="optimizer − commanded")
        ok = defined & ~infeasible
        mean, std = mean_std(err_mm[ok])
        if math.isfinite(mean):
            ax.axhspan(mean - std, mean + std, color=COLORS[0], alpha=0.15, lw=0,
                       label=f"mean ± std (feasible) = {mean:.3f} ± {std:.3f} mm")
        ax.set_ylabel("step-length error [mm]")
        # two columns: the mean ± std entry alone is a third of the figure's width, and three
        # in a row ran off the right edge
        ax.legend(**_above(2))
    axes[-1, 0].set_xlabel(HOP_AXIS)
    fit_title(fig, f"Step lengths (Fig. 7): {run.label}")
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


def is_fig2(runs: Sequence[LoadedRun]) -> bool:
    """The paper's Fig. 2 compares the PID baseline with PFL; other comparisons are not it."""
    return {"baseline", "pfl"} <= {r.controller_kind for r in runs}


def apex_comparison(runs: Sequence[LoadedRun]) -> Figure:
    usable = [r for r in runs if r.steps is not None and r.steps.has("step", "h_apex")
              and np.any(np.isfinite(r.steps["h_apex"]))]
    if len(usable) < 2:
        raise Skip("needs two or more runs with h_apex in steps.csv")
    if not any("h_cmd" in r.steps and np.any(np.isfinite(r.steps["h_cmd"])) for r in usable):
        # step-length runs: an apex height no one commanded is no tracking to compare
        raise Skip("no apex commands in these runs (step-length runs: Fig. 7 shows each)")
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
    floored = False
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
                (line,) = ax.step(st["step"] + 1, st["h_cmd"], where="mid", color="k", lw=1.0,
                                  ls="-" if not drawn_cmd else ":")
                lab = "commanded $h_{cmd}$" if not drawn_cmd else f"commanded ({run.name})"
                if lab not in labels:
                    handles.append(line)
                    labels.append(lab)
                drawn_cmd.append(st["h_cmd"])
            (line,) = ax.plot(st["step"] + 1, st["h_apex"], "o-", color=color, ms=_ms(3), lw=0.8)
            label = run.label
            if "apex_error_pct" in st:
                mean, std = mean_std(st["apex_error_pct"])
                if math.isfinite(mean):
                    label += f": apex error {mean:.2g} ± {std:.2g} %"
                err = st["apex_error_pct"]
                below = err < LOG_FLOOR_PCT
                axes[1, c].plot(st["step"] + 1, np.maximum(err, LOG_FLOOR_PCT), "-", color=color,
                                lw=0.8)
                axes[1, c].plot(st["step"][~below] + 1, err[~below], "o", color=color, ms=_ms(3))
                if below.any():
                    # open triangles at the floor: the error is smaller than the axis shows,
                    # and a filled dot there read as a measured 0.001 %
                    axes[1, c].plot(st["step"][below] + 1, np.full(int(below.sum()), LOG_FLOOR_PCT),
                                    "v", color=color, mfc="white", ms=_ms(4.5), zorder=3)
                    floored = True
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
        axes[-1, c].set_xlabel(HOP_AXIS)
    if has_err:
        lo = min(a.get_ylim()[0] for a in axes[1, :])
        hi = max(a.get_ylim()[1] for a in axes[1, :])
        for a in axes[1, :]:
            a.set_ylim(lo, hi)
    if floored:
        handles.append(Line2D([], [], ls="none", marker="v", color="0.3", mfc="white", ms=_ms(4.5)))
        labels.append(f"below {LOG_FLOOR_PCT:g} %, drawn at the floor")
    # Below the axes: run names are long, and inside they would hide the data.
    fig.legend(handles, labels, loc="outside lower center", ncol=1 if ncol == 1 else 2)
    fit_title(fig, f"Apex height and error per hop, {comparison_title(usable)}"
                   + (" (Fig. 2)" if is_fig2(usable) else ""))
    return fig


def apex_comparison_caption(runs: Sequence[LoadedRun]) -> str:
    usable = [r for r in runs if r.steps is not None and r.steps.has("step", "h_apex")]
    vertical = any(abs(_xdot_command(r)) < VERTICAL_XDOT_M_S for r in usable)
    note = "" if vertical else (
        " The paper's top panel, vertical hopping, needs a run with no forward speed "
        "(--set touchdown.xdot_r=0 --set initial.xdot=0, as make compare does); none is "
        "among these runs.")
    return (f"Achieved apex height and apex error per hop, {comparison_title(usable)}; errors on "
            f"a log axis (floor {LOG_FLOOR_PCT:g} %), the legend gives each run's mean ± std."
            + note)
