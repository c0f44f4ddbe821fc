"""Figures beyond the paper's: the adaptation of the apex target, phase portraits, current
use, and several runs' stances overlaid."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .rundir import LoadedRun
from .tables import SAT_REL_TOL, stance_mask
from .canvas import COLORS, Skip, _ms, _new_figure, _preset, fit_title
from .figure_data import HOP_AXIS, _require, _stance_rows, _thin, _time_since_td, stance_hops
from .paper_figures import _above, _any_finite, _mark_clamped, truth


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
        ax.plot(st["step"] + 1, d, "o-", color=COLORS[1], ms=_ms(3), lw=1.0, label="learnt correction")
        ax.set_ylabel(f"{label}\n[{unit}]")
        ax.legend(loc="best")
    _mark_clamped(axes[:, 0], st)
    axes[-1, 0].set_xlabel(HOP_AXIS)
    fit_title(fig, f"Adaptation: what the planner aimed at, minus the command: {run.label}")
    return fig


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
    drew_ref = False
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
            ax.plot(tr["L"][rows], tr["Ld"][rows], color=color, lw=1.4, label=f"hop {hop + 1}")
            if tr.has("L_ref", "Ld_ref") and _any_finite(tr, "L_ref", rows):
                # black over the hop's colour: PFL tracks to a fraction of the line's width, and
                # a dashed line in the solid's own colour vanished into it
                ax.plot(tr["L_ref"][rows], tr["Ld_ref"][rows], color="k", lw=0.7, ls="--",
                        zorder=3)
                drew_ref = True
        ax.set_xlabel(r"$L$ [m]")
        ax.set_ylabel(r"$\dot L$ [m/s]")
        ax.set_title("leg in stance", fontsize="medium")
        if drew_ref:
            extra.append(Line2D([], [], color="k", ls="--", lw=0.7,
                                label="reference (black dashed)"))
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
    fit_title(fig, f"Phase portraits: {run.label}")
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
                label=f"hop {hop + 1}")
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
        ax_dur.bar(np.array(hop_ids) + 1, sat_ms, color=COLORS[3], width=0.7)
        ax_dur.set_xlabel(HOP_AXIS)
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
    fit_title(fig, f"Leg current in stance: {run.label}")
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
        ax.plot(st["step"] + 1, st["u_peak"], "o", color=COLORS[0], ms=_ms(4), label="peak per stance")
        if run.u_max is not None:
            ax.axhline(run.u_max, color="r", lw=1.0, ls="--", label=f"$u_{{max}}$ = {run.u_max:g} A")
        ax.legend(**_above())
        ax.set_ylabel(r"peak $|u_{leg}|$ in stance [A]")
    if has_sat:
        ax = axes[i, 0]
        ax.bar(st["step"] + 1, 100.0 * st["sat_share"], color=COLORS[3], width=0.7)
        ax.set_ylabel("saturated stance ticks [%]")
        ax.set_ylim(bottom=0)
    axes[-1, 0].set_xlabel(HOP_AXIS)
    fit_title(fig, f"Leg current per hop (no trace currents): {run.label}")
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
    drew_ref = False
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
                # black over the run's colour: L and L_ref differ by less than a line's width
                ax.plot(t, run.trace["L_ref"][rows], color="k", lw=0.7, ls="--", zorder=3)
                drew_ref = True
    for ax, (col, label, _) in zip(axes[:, 0], chans):
        ax.set_ylabel(label)
    u_max = {r.u_max for r in usable} - {None}
    if "u_leg" in [c[0] for c in chans]:
        for u in u_max:
            axes[-1, 0].axhline(u, color="r", lw=0.8, ls="--")
            axes[-1, 0].axhline(-u, color="r", lw=0.8, ls="--")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if drew_ref:
        handles.append(Line2D([], [], color="k", ls="--", lw=0.7))
        labels.append("$L_{ref}$ (black dashed)")
    if u_max:
        handles.append(Line2D([], [], color="r", ls="--", lw=0.8))
        labels.append(r"$\pm u_{max}$")
    fig.legend(handles, labels, loc="outside lower center", ncol=2)
    axes[-1, 0].set_xlabel("time since touch-down [s]")
    fit_title(fig, f"Stance of hop {hop + 1}, runs overlaid")
    return fig


def overlay_label(run: LoadedRun) -> str:
    """Which run a line is, whether it was simulated or on hardware, and what its L is: a sim
    and a hardware run of one config overlaid compare plant truth with an estimate."""
    return f"{run.label}: {'hardware' if run.source == 'hardware' else 'simulated'}, actual: {truth(run)}"


def overlay_caption(runs: Sequence[LoadedRun], hops: Sequence[int] | None) -> str:
    hop = _overlay_hop([r for r in runs if r.trace is not None], hops)
    return (f"Hop {'–' if hop is None else hop + 1} of every run on shared axes: leg length L (black dashed: L_ref where the "
            f"controller has one), SEA position L_a and leg current against time since "
            f"touch-down. --hops picks the hop."
            + (" Simulated runs log the plant's truth; hardware runs log the controller's "
               "estimate after each tick's sample (docs/hardware.md), and their current is what "
               "the host sent." if len({r.source for r in runs}) > 1 else ""))
