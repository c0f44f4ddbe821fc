"""Hardware runs: the link's timing (answer latency, deadlines, the command horizon's coverage)."""
from __future__ import annotations


import numpy as np
from matplotlib.figure import Figure

from .rundir import LoadedRun
from .canvas import COLORS, Skip, _new_figure, fit_title
from .figure_data import _require, _thin
from .paper_figures import _above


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
    fit_title(fig, f"Link: {run.label}")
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
