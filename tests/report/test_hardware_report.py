"""Reports of run-hardware runs: the Link figure, a sim and a hardware run overlaid, and the
run identity in "Config differences".

The hardware run is a synthetic run (conftest) made into a hardware one the way run-hardware
writes it (docs/hardware.md): a ``hardware`` block in metadata.json, telemetry.csv and
commands.csv. The link logs are built tick by tick here with a known gap, so which missed ticks
the horizon covered is known from the construction, not from the report code.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from frankctl.report import figures as F
from frankctl.report import make_report
from frankctl.report.rundir import load_run
from frankctl.report.tables import transport

from .conftest import U_MAX

N_TICKS = 400
GAP_AT = 100  # the command answering this telemetry and the next two are never sent
LATE_ROWS = (101, 102, 103)  # ran on the command answering 99: horizon entries j = 1, 2, 3
SLOW = {250: 1.5, 300: 2.5}  # telemetry row -> latency [ms] past the 1 ms deadline
DEVICE = {"device_id": "0x4B4E5246", "firmware": "1.0.0", "protocol": "1.1",
          "tick_rate_hz": 1000, "watchdog_ms": 5, "u_max_A": U_MAX, "horizon_max": 60}


def make_hardware(run: Path, horizon: int, port: str = "/dev/pts/7") -> dict:
    """Turn a synthetic run into a run-hardware one; returns what the logs were built with."""
    meta = json.loads((run / "metadata.json").read_text())
    meta["hardware"] = {"port": port, "baud": 921600, "dry_run": False, "host_horizon": horizon,
                        "horizon": horizon, "scheduling": "default scheduling",
                        "device": DEVICE}
    (run / "metadata.json").write_text(json.dumps(meta))
    tel_rows, cmd_rows = [], []
    seq_of_answer: dict[int, int] = {}  # telemetry row -> command seq answering it
    cmd_seq = 5000
    for i in range(N_TICKS):
        rx_ms = i * 1.0 + 0.05
        running = seq_of_answer.get(i - 1, 0)
        late = 0
        if i in LATE_ROWS:
            running, late = seq_of_answer[GAP_AT - 1], 1
        i_leg_mA = int(round(1000 * 4.0 * np.sin(i / 30.0)))
        tel_rows.append([f"{rx_ms:.4f}", 70000 + i, 1_000_000 + 1000 * i, 0, 0, 0, 0, 0,
                         i_leg_mA, 0, 5, 0, running, 0, 1, late])
        if GAP_AT <= i < GAP_AT + 3:
            continue
        lat = SLOW.get(i, 0.2)
        cmd_seq += 1
        seq_of_answer[i] = cmd_seq
        cmd_rows.append([f"{rx_ms + lat:.4f}", cmd_seq, 70000 + i, i_leg_mA, 0, 0,
                         i_leg_mA / 1000, 0.0, f"{lat:.4f}", "control"])
    cmd_rows.append([f"{N_TICKS + 0.5:.4f}", cmd_seq + 1, 70000 + N_TICKS - 1, 0, 0, 0, 0.0, 0.0,
                     "0.1000", "close"])
    with (run / "telemetry.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["rx_ms", "seq", "t_us", "L", "La", "theta", "x", "y", "i_leg_mA", "i_hip_mA",
                    "flags", "faults", "cmd_seq", "rx_errors", "used", "late"])
        w.writerows(tel_rows)
    with (run / "commands.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["tx_ms", "seq", "answers_seq", "u_leg_mA", "u_hip_mA", "flags", "u_leg_req",
                    "u_hip_req", "latency_ms", "kind"])
        w.writerows(cmd_rows)
    covered = sum(1 for j in (1, 2, 3) if j <= horizon)
    summary = json.loads((run / "summary.json").read_text())
    summary.update(horizon=horizon, missed_deadlines=len(LATE_ROWS), horizon_ticks_played=covered,
                   horizon_held_ticks=len(LATE_ROWS) - covered, device=DEVICE, port=port)
    (run / "summary.json").write_text(json.dumps(summary))
    return {"control": len(cmd_rows) - 1, "covered": covered, "cmd": cmd_rows, "tel": tel_rows}


def _cumulative_end(ax, color_label: str) -> float:
    line = next(l for l in ax.get_lines() if l.get_label().startswith(color_label))
    return float(line.get_ydata()[-1])


def test_link_figure_reads_latency_deadline_misses_horizon_and_currents(make_run):
    run = make_run("hw", hops=4)
    built = make_hardware(run, horizon=2)
    fig = F.link_figure_for(run)
    hist, missed, horizon, current = fig.axes[:4]
    # latency histogram: ms, log count axis, every control command counted, the 1 ms deadline
    assert "[ms]" in hist.get_xlabel() and hist.get_yscale() == "log"
    assert sum(p.get_height() for p in hist.patches) == built["control"]
    deadline = [l for l in hist.get_lines() if l.get_gid() == "deadline"]
    assert len(deadline) == 1 and list(deadline[0].get_xdata()) == [1.0, 1.0]
    assert max(SLOW.values()) <= hist.get_xlim()[1]
    # missed deadlines over time: all three late ticks, one past a horizon of 2 (j = 3)
    assert "[ticks]" in missed.get_ylabel()
    assert _cumulative_end(missed, "missed deadlines") == len(LATE_ROWS)
    assert _cumulative_end(missed, "of which past the horizon") == 1
    step = next(l for l in missed.get_lines() if l.get_label().startswith("missed deadlines"))
    t_first = step.get_xdata()[np.flatnonzero(np.asarray(step.get_ydata()) > 0)[0]]
    assert abs(t_first - (LATE_ROWS[0] + 0.05) / 1e3) < 1e-9  # host time [s] of the first miss
    # horizon ticks played, against summary.json's count drawn as the reference
    assert _cumulative_end(horizon, "played from the horizon") == built["covered"] == 2
    ref = [l for l in horizon.get_lines() if l.get_gid() == "summary"]
    assert len(ref) == 1 and ref[0].get_ydata()[0] == 2
    # telemetry against commands: commanded u_leg [A] from commands.csv, measured from telemetry
    assert current.get_ylabel() == "leg current [A]" and "[s]" in current.get_xlabel()
    sent = next(l for l in current.get_lines() if "commanded" in l.get_label())
    expect = [r[3] / 1000 for r in built["cmd"]]
    assert np.allclose(sent.get_ydata(), expect)
    measured = next(l for l in current.get_lines() if "measured" in l.get_label())
    assert np.allclose(measured.get_ydata(), [r[8] / 1000 for r in built["tel"]])
    assert len([l for l in current.get_lines() if l.get_gid() == "u_max"]) == 2


def test_horizon_longer_than_the_gap_covers_every_miss(make_run):
    run = make_run("hw", hops=4)
    make_hardware(run, horizon=40)
    _, late, covered = F.horizon_coverage(load_run(run))
    assert list(np.flatnonzero(late)) == list(LATE_ROWS)
    assert list(np.flatnonzero(covered)) == list(LATE_ROWS)


def test_hardware_report_has_a_link_section_and_sim_reports_none(make_run, tmp_path):
    sim = make_run("sim", hops=4)
    hw = make_run("hw", hops=4)
    make_hardware(hw, horizon=40)
    res = make_report([sim, hw], tmp_path / "rep", animate=False, hops=[2], fmt="png")
    link = [f for f in res.figures if f.base == F.LINK_KEY]
    assert [f.run for f in link] == ["hw"]
    page = res.html.read_text()
    assert page.count('<h2 id="link">Link</h2>') == 1
    assert page.index('id="link"') > page.index('id="side-by-side"')
    assert "0x4B4E5246" in link[0].caption
    only_sim = make_report([sim], tmp_path / "sim", animate=False, fmt="png")
    assert not [f for f in only_sim.figures if f.base == F.LINK_KEY]
    assert 'id="link"' not in only_sim.html.read_text()
    assert not any("Link" in s for s in only_sim.skipped)  # nothing said about a link at all


def test_overlay_of_sim_and_hardware_says_which_is_which(make_run):
    sim = make_run("sim", hops=4)
    hw = make_run("hw", hops=4)
    make_hardware(hw, horizon=40)
    fig = F.overlay_figure([sim, hw], hops=[3])
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "sim (pfl): simulated, actual: plant truth" in labels
    assert "hw (pfl): hardware, actual: the estimate" in labels
    assert "hop 4" in fig.get_suptitle()  # hops=[3] is 0-based; figures count from 1
    widths = [l.get_linewidth() for l in fig.axes[0].get_lines() if l.get_linestyle() == "-"]
    assert widths[0] > widths[1]  # the first run stays visible under an identical second


def test_config_differences_show_transport_port_and_device_identity(make_run, tmp_path):
    sim = make_run("sim", hops=4)
    hw = make_run("hw", hops=4)
    make_hardware(hw, horizon=40, port="socket://127.0.0.1:40213")
    res = make_report([sim, hw], tmp_path / "rep", animate=False, fmt="png")
    diff = res.config_diff
    keys = list(diff)
    assert keys[:3] == ["run.source", "run.transport", "run.port"]
    assert diff["run.source"] == ["simulated", "hardware"]
    assert diff["run.transport"][1] == "tcp"
    assert diff["run.port"][1] == "socket://127.0.0.1:40213"
    for key, want in (("run.device_id", "0x4B4E5246"), ("run.firmware", "1.0.0"),
                      ("run.protocol", "1.1"), ("run.horizon", 40)):
        assert diff[key][1] == want
    with (res.out_dir / "config_diff.csv").open() as fh:
        rows = {r[0]: r[1:] for r in csv.reader(fh)}
    assert rows["run.device_id"] == ["(absent)", "0x4B4E5246"]
    page = res.html.read_text()
    table = page[page.index('id="config-diff"'):]
    assert "<code>run.transport</code>" in table and "0x4B4E5246" in table


def test_transport_from_port():
    assert transport("socket://127.0.0.1:1") == "tcp"
    assert transport("/dev/pts/3") == "pty"
    assert transport("/dev/ttyACM0") == "serial"


def test_phase_portrait_legend_sits_outside_both_panels(make_run):
    fig = F.phase_figure(make_run("pfl", hops=5), hops=[1, 3])
    assert not any(ax.get_legend() for ax in fig.axes)
    assert len(fig.legends) == 1
    fig.canvas.draw()
    box = fig.legends[0].get_window_extent()
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent())
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    # hops=[1, 3] are 0-based indices; the figure counts hops from 1
    assert {"hop 2", "hop 4", "hip in flight", "hip in stance", "reference (black dashed)"} <= set(labels)


def _marker_sizes(fig) -> list[float]:
    return [l.get_markersize() for ax in fig.axes for l in ax.get_lines() if l.get_marker() not in ("None", "", None)]


def test_paper_presets_scale_marker_sizes_down(make_run):
    run = make_run("pfl", hops=5)
    screen = _marker_sizes(F.fig5_apex(run))
    assert screen
    for name, scale in (("ieee-column", 0.55), ("ieee-double", 0.75)):
        with F.style(name):
            sized = _marker_sizes(F.fig5_apex(run))
        assert np.allclose(sized, [scale * s for s in screen])


def test_link_legends_stay_off_the_data_at_one_ieee_column(make_run):
    run = make_run("hw", hops=4)
    make_hardware(run, horizon=2)
    for name in ("screen", "ieee-column"):
        with F.style(name):
            fig = F.link_figure_for(run)
        fig.canvas.draw()
        for ax in fig.axes:
            legend = ax.get_legend()
            assert legend is not None
            assert not legend.get_window_extent().overlaps(ax.get_window_extent()), (name, ax.get_ylabel())


@pytest.mark.slow
def test_report_of_a_real_run_hardware_directory(tmp_path):
    """End to end through the CLI, so a change to what run-hardware writes cannot leave the
    report reading columns that are no longer there: `frankctl emulate` (lockstep, so no tick is
    missed on a busy machine), `run-hardware`, `simulate`, then `report` of both."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    cli = [sys.executable, "-m", "frankctl.cli.main"]
    emu = subprocess.Popen(cli + ["emulate", "configs/apex_height.yaml", "--clock", "lockstep", "--quiet"],
                           cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = emu.stdout.readline().strip()
        assert port, emu.stderr.read()
        hw, sim = tmp_path / "hw", tmp_path / "sim"
        subprocess.run(cli + ["run-hardware", "configs/apex_height.yaml", "--port", port, "--yes",
                              "--set", "commands.hops=2", "--out", str(hw)],
                       cwd=root, check=True, capture_output=True, timeout=300)
    finally:
        emu.terminate()
        emu.wait(20)
    subprocess.run(cli + ["simulate", "configs/apex_height.yaml", "--set", "commands.hops=2",
                          "--out", str(sim)], cwd=root, check=True, capture_output=True, timeout=300)
    res = make_report([sim, hw], tmp_path / "rep", animate=False, fmt="png")
    assert not [w for w in res.warnings if "Link" in w], res.warnings
    link = [f for f in res.figures if f.base == F.LINK_KEY]
    assert [f.run for f in link] == ["hw"]
    with (hw / "commands.csv").open() as fh:
        control = sum(1 for r in csv.DictReader(fh) if r["kind"] == "control")
    with (hw / "telemetry.csv").open() as fh:
        late = sum(int(r["late"]) for r in csv.DictReader(fh))
    summary = json.loads((hw / "summary.json").read_text())
    fig = F.link_figure_for(hw)
    hist, missed, horizon, _ = fig.axes[:4]
    assert sum(p.get_height() for p in hist.patches) == control
    assert _cumulative_end(missed, "missed deadlines") == late == summary["missed_deadlines"]
    assert _cumulative_end(horizon, "played from the horizon") == summary["horizon_ticks_played"]
    diff = res.config_diff
    assert diff["run.transport"] == ["none (simulated plant)", "pty"]
    assert diff["run.port"][1] == port
    assert diff["run.device_id"][1] == summary["device"]["device_id"]
    assert diff["run.protocol"][1] == summary["device"]["protocol"]
    assert diff["run.firmware"][1] == summary["device"]["firmware"]
