"""The figures' content, read back from the matplotlib objects the public functions return:
axis labels with units, reference lines present, no empty panels or legends on baseline runs,
the paper's marks. Expected values come from the CSV files through the csv module (or from the
synthetic run's own construction in conftest), not from the report code."""
from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from frankctl.report import figures as F
from frankctl.report import make_report
from frankctl.report.labels import quantity
from frankctl.report.mdpage import markdown_to_html
from frankctl.report.sweep_figures import (BIN_MIN_POINTS, histogram_figure, sweep_comparison,
                                           sweep_report, trend, vs_axes_figure, _axes)

from .conftest import DT, U_MAX

# What the baseline controller writes: no stance reference, no planned profile, no model L̈.
BASELINE_NAN = ("L_ref", "Ld_ref", "Ldd_ref", "Lddd_ref", "La_ref", "Ldd", "Lddd")


def rewrite_csv(path: Path, change) -> None:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0].keys())
    for row in rows:
        change(row)
    header += [k for k in rows[0] if k not in header]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=header, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def as_baseline(run: Path) -> Path:
    def blank(row):
        for c in BASELINE_NAN:
            row[c] = "nan"
    rewrite_csv(run / "trace.csv", blank)
    return run


def with_xdot_cmd(run: Path, value: float) -> Path:
    rewrite_csv(run / "steps.csv", lambda row: row.update(xdot_cmd=repr(value)))
    return run


def read(path: Path) -> list[dict[str, float]]:
    with path.open(newline="") as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def legend_texts(fig) -> list[str]:
    out = []
    for leg in [a.get_legend() for a in fig.axes] + list(fig.legends):
        if leg is not None:
            out += [t.get_text() for t in leg.get_texts()]
    return out


def visible_axes(fig):
    return [a for a in fig.axes if a.get_visible() and a.get_label() != "<colorbar>"]


def assert_no_empty_panel(fig) -> None:
    for ax in visible_axes(fig):
        data = [np.asarray(l.get_ydata(), float) for l in ax.get_lines()]
        data += [np.asarray(c.get_offsets())[:, 1] for c in ax.collections if len(c.get_offsets())]
        data += [np.array([p.get_height()]) for p in ax.patches]
        assert any(np.isfinite(d).any() for d in data), f"empty panel: {ax.get_ylabel()!r}"


def assert_units(fig) -> None:
    for ax in visible_axes(fig):
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label and label not in ("hop", "points"):  # counts: no unit
                assert re.search(r"\[.+\]", label, re.S), f"no unit in {label!r}"


# --- Fig. 4 ----------------------------------------------------------------------------------


def test_fig4_pfl_draws_references_and_says_actual_is_plant_truth(make_run):
    fig = F.fig4_stance(make_run("pfl", hops=4), hops=[1, 2])
    assert_units(fig)
    assert_no_empty_panel(fig)
    labels = [a.get_ylabel() for a in fig.axes]
    assert r"$L - L_{ref}$ [mm]" in labels
    texts = legend_texts(fig)
    assert "actual: plant truth" in texts and "reference (black dashed)" in texts
    hw = F._as_run(make_run("hw", hops=4))
    hw.metadata["hardware"] = {"transport": "serial"}  # run-hardware's trace is the estimate
    assert "actual: the estimate" in legend_texts(F.fig4_stance(hw, hops=[1]))
    dashed = [l for l in fig.axes[0].get_lines() if l.get_linestyle() == "--"]
    assert len(dashed) == 2  # one L_ref per hop


def test_fig4_and_fig6_on_a_baseline_run_have_no_empty_panels_or_reference_legends(make_run):
    run = as_baseline(make_run("base", hops=4, controller="baseline"))
    fig = F.fig4_stance(run, hops=[1, 2])
    assert_no_empty_panel(fig)
    assert_units(fig)
    labels = [a.get_ylabel() for a in fig.axes]
    assert labels == [r"$L$ [m]", r"$\dot L$ [m/s]", r"$L_a$ [m]"]
    assert not any("reference" in t for t in legend_texts(fig))
    assert not any(l.get_linestyle() == "--" for a in fig.axes for l in a.get_lines())
    loaded = F._as_run(run)
    assert "no reference" in F.stance_tracking_caption(loaded, [1, 2])

    fig6 = F.fig6_actuator(run, hops=[1, 2])
    assert_no_empty_panel(fig6)
    assert not any("planned" in t or "L_{a0}" in t for t in legend_texts(fig6))
    assert "plans no actuator profile" in F.actuator_profile_caption(loaded, [1, 2])
    assert "piecewise-linear" not in F.actuator_profile_caption(loaded, [1, 2])


# --- Fig. 5 ----------------------------------------------------------------------------------


def test_fig5_commanded_speed_line_error_axis_and_legends_above(make_run):
    run = with_xdot_cmd(make_run("pfl", hops=6), 0.42)
    fig = F.fig5_apex(run)
    assert_units(fig)
    h_ax, err_ax, xd_ax = fig.axes
    assert "h_{cmd} - L_0 -" in err_ax.get_ylabel() and "% of" in err_ax.get_ylabel()
    cmd = [l for l in xd_ax.get_lines() if "commanded" in l.get_label()]
    assert cmd and np.allclose(np.asarray(cmd[0].get_ydata(), float), 0.42)
    # per-step error bars equal steps.csv's apex_error_pct
    steps = read(run / "steps.csv")
    assert [p.get_height() for p in err_ax.containers[0]] == pytest.approx([s["apex_error_pct"] for s in steps])
    # every legend sits above its panel, not over the steps
    fig.canvas.draw()
    for ax in fig.axes:
        leg = ax.get_legend()
        assert leg is not None
        assert leg.get_window_extent().y0 >= ax.get_window_extent().y1 - 1


# --- Fig. 6 ----------------------------------------------------------------------------------


def test_fig6_marks_la0_and_ts_of_the_eq8_profile(make_run):
    # conftest builds La_ref as eq. 8 with L_a0 = 0.03 m and t_s = 0.118 s (the paper's values)
    fig = F.fig6_actuator(make_run("pfl", hops=4), hops=[1])
    ax = fig.axes[0]
    vlines = [l for l in ax.get_lines() if l.get_linestyle() == "-." and
              np.ptp(np.asarray(l.get_xdata(), float)) == 0]
    assert len(vlines) == 1
    assert float(vlines[0].get_xdata()[0]) == pytest.approx(0.118, abs=1.5 * DT)
    hlines = [l for l in ax.get_lines() if l.get_linestyle() == "-." and l not in vlines]
    assert float(hlines[0].get_ydata()[0]) == pytest.approx(0.03, abs=1e-9)
    assert any("L_{a0}" in t for t in legend_texts(fig))
    assert any("planned" in t for t in legend_texts(fig))
    assert_units(fig)


def test_policy_marks_none_without_a_hold():
    t = np.linspace(0, 0.2, 201)
    assert F.policy_marks(t, 0.02 + 0.5 * t) is None  # one move, no hold
    assert F.policy_marks(t, np.full_like(t, 0.02)) is None  # no thrust


# --- Fig. 7 ----------------------------------------------------------------------------------


def test_fig7_step0_undefined_and_error_panel_in_mm_as_the_table(make_run):
    run = make_run("sl", kind="step_length", hops=7)
    steps = read(run / "steps.csv")
    fig = F.fig7_steps(run)
    top, err = fig.axes
    assert err.get_ylabel() == "step-length error [mm]"  # the summary table's unit (tables.COLUMNS)
    shaded = sorted({round((p.get_x() if hasattr(p, "get_x") else p.get_path().vertices[0, 0]) + 0.5)
                     for p in top.patches})
    infeasible = [int(s["step"]) for s in steps if s["feasible"] == 0 and not math.isnan(s["step_length"])]
    # conftest marks step 4 (0-based, steps.csv) infeasible: hop 5 as the figure counts
    assert infeasible == [4] and shaded == [5]
    achieved = next(l for l in err.get_lines() if l.get_label() == "achieved − commanded")
    expected = [1e3 * s["step_length_error"] for s in steps]
    got = np.asarray(achieved.get_ydata(), float)
    assert np.isnan(got[0]) and np.allclose(got[1:], expected[1:])
    cmd = next(l for l in top.get_lines() if "commanded" in l.get_label())
    assert np.isnan(np.asarray(cmd.get_ydata(), float)[0])  # no command drawn for step 0


# --- Fig. 2 ----------------------------------------------------------------------------------


def test_fig2_log_errors_labels_once_and_vertical_panel(make_run, tmp_path):
    pfl = with_xdot_cmd(make_run("pfl", hops=5), 0.42)
    base = with_xdot_cmd(make_run("baseline", hops=5, seed=1, controller="baseline",
                                  apex_noise_m=0.01), 0.42)
    vert = with_xdot_cmd(make_run("baseline_vertical", hops=5, seed=2, controller="baseline",
                                  apex_noise_m=0.01), 0.0)
    fig = F.fig2_comparison([pfl, base, vert])
    titles = [a.get_title() for a in fig.axes]
    assert any(t.startswith("vertical hopping") for t in titles)
    assert any(t.startswith("forward motion") for t in titles)
    err_axes = [a for a in fig.axes if "apex error" in a.get_ylabel() or a.get_yscale() == "log"]
    assert err_axes and all(a.get_yscale() == "log" for a in err_axes)
    texts = legend_texts(fig)
    assert not any("baseline (baseline)" in t for t in texts)
    assert any(t.startswith("baseline:") for t in texts)
    assert "controllers compared" in fig.get_suptitle()

    same = F.fig2_comparison([pfl, make_run("pfl_again", hops=5, seed=3)])
    assert "runs of pfl compared" in same.get_suptitle()
    assert "controllers compared" not in same.get_suptitle()
    hw = F._as_run(make_run("pfl_hw", hops=5, seed=4))
    hw.metadata["hardware"] = {"transport": "serial"}
    assert F.comparison_title([F._as_run(pfl), hw]) == "simulation against hardware, pfl"


# --- current use -----------------------------------------------------------------------------


def test_current_use_marks_saturated_ticks_in_stance_time(make_run):
    run = make_run("pfl", hops=4)
    trace, steps = read(run / "trace.csv"), read(run / "steps.csv")
    t_td = {int(s["step"]): s["t_td"] for s in steps}
    sat_t = sorted(r["t"] - t_td[int(r["step"])] for r in trace
                   if r["phase"] == 1 and abs(r["u_leg"]) >= U_MAX)
    per_hop = [1e3 * DT * sum(1 for r in trace if r["phase"] == 1 and r["step"] == s["step"]
                              and abs(r["u_leg"]) >= U_MAX) for s in steps]
    fig = F.current_figure(run)
    top, bottom = fig.axes
    marks = next(l for l in top.get_lines() if l.get_label() == "at the limit")
    assert sorted(np.asarray(marks.get_xdata(), float)) == pytest.approx(sat_t)
    assert [p.get_height() for p in bottom.containers[0]] == pytest.approx(per_hop)
    assert any(abs(float(l.get_ydata()[0]) - U_MAX) < 1e-12 for l in top.get_lines()
               if l.get_linestyle() == "--")
    assert top.get_xlabel() == "time since touch-down [s]"
    assert bottom.get_ylabel() == "time at the limit\nper stance [ms]"
    assert sat_t, "the synthetic run saturates (else the test checks nothing)"


# --- presets and formats ---------------------------------------------------------------------


def test_ieee_column_preset_size_and_pdf_fonts_embedded(make_run, tmp_path):
    run = make_run("pfl", hops=4)
    out = tmp_path / "rep"
    res = make_report([run], out, animate=False, style="ieee-column", fmt="pdf")
    assert res.warnings == []
    from PIL import Image

    with Image.open(out / "fig5_apex_tracking.png") as im:
        assert im.size[0] == pytest.approx(3.5 * 300, abs=2)
    pdf = (out / "fig5_apex_tracking.pdf").read_bytes()
    # every font is a TrueType font with its program embedded (FontFile2), none left to the viewer
    fonts = re.findall(rb"/Type /FontDescriptor", pdf)
    assert fonts and len(re.findall(rb"/FontFile2", pdf)) >= len(fonts)
    if shutil.which("pdffonts"):
        lines = subprocess.run(["pdffonts", str(out / "fig5_apex_tracking.pdf")],
                               capture_output=True, text=True, check=True).stdout.splitlines()[2:]
        assert lines and all(ln.split()[-5] == "yes" for ln in lines), lines

    svg_out = tmp_path / "svg"
    make_report([run], svg_out, animate=False, fmt="svg")
    assert (svg_out / "fig5_apex_tracking.svg").read_text().lstrip().startswith("<?xml")
    assert not list(svg_out.glob("*.pdf"))


def test_report_cli_style_and_format_are_validated(make_run, tmp_path):
    from frankctl.cli.report_cmd import report_command
    import typer

    app = typer.Typer()
    app.callback()(lambda: None)
    app.command("report")(report_command)
    run = make_run("r", hops=3)
    for args, word in ((["--style", "a4"], "--style"), (["--format", "jpg"], "--format")):
        res = CliRunner().invoke(app, ["report", str(run), "--no-animation", *args])
        assert res.exit_code == 2 and word in res.output and "Traceback" not in res.output


# --- units in every output -------------------------------------------------------------------


def test_step_length_error_mm_and_saturated_share_percent_everywhere(make_run, tmp_path):
    from frankctl.cli.report_cmd import report_command
    import typer

    app = typer.Typer()
    app.callback()(lambda: None)
    app.command("report")(report_command)
    run = make_run("sl", kind="step_length", hops=7)
    steps = read(run / "steps.csv")
    feas = [s["step_length_error"] for s in steps if s["feasible"] == 1 and not math.isnan(s["step_length_error"])]
    mean_m = sum(feas) / len(feas)
    out = tmp_path / "rep"
    res = CliRunner().invoke(app, ["report", str(run), "--out", str(out), "--no-animation", "--format", "png"])
    assert res.exit_code == 0, res.output
    assert "drawing fig7_step_lengths" in res.output  # progress, figure by figure
    assert "step-length error [mm]" in res.output and f"{1e3 * mean_m:.3f} ±" in res.output
    page = (out / "report.html").read_text()
    assert "step-length error mean [mm]" in page and f">{1e3 * mean_m:.3f}<" in page
    with (out / "report.csv").open() as fh:
        (row,) = list(csv.DictReader(fh))
    assert float(row["step_length_error_mean_m"]) == pytest.approx(mean_m, rel=1e-12)
    share = float(row["sat_share_frac"])
    assert 0 < share < 1
    assert "saturated share [%]" in page and f">{100 * share:.2f}<" in page
    assert f"{100 * share:.2f}" in res.output


# --- comparison page -------------------------------------------------------------------------


def test_comparison_page_puts_runs_side_by_side_and_overlays_a_hop(make_run, tmp_path):
    a, b = make_run("pfl", hops=4), make_run("other", hops=4, seed=5)
    res = make_report([a, b], tmp_path / "cmp", animate=False, hops=[2], fmt="png")
    page = res.html.read_text()
    table = page[page.index('id="side-by-side"'):]
    first_row = table[:table.index("</tr>")]
    assert first_row.count("<th>") == 2  # one column per run
    # each figure kind is one row holding both runs' versions
    row = table[table.index("Apex tracking (Fig. 5)"):]
    row = row[row.index("<tr>"):row.index("</tr>", row.index("<tr>"))]
    assert row.count("<figure") == 2
    overlay = next(f for f in res.figures if f.key == "overlay_stance")
    assert "Hop 3" in overlay.caption  # hops=[2] is 0-based; the caption counts from 1
    fig = F.overlay_figure([a, b], hops=[2])
    assert_units(fig)
    assert len([l for l in fig.axes[0].get_lines() if l.get_linestyle() == "-"]) == 2


# --- sweeps ----------------------------------------------------------------------------------


def test_quantity_table_labels_and_units():
    assert quantity("sensors.L.noise_std").axis_label == "L sensor noise σ [mm]"
    assert quantity("sensors.L.noise_std").scale == 1e3
    assert quantity("sensors.theta.noise_std").axis_label.endswith("[mrad]")
    assert quantity("plant.scale.k").axis_label == "plant k ÷ model k [-]"
    # from the config schema's description and its unit
    assert quantity("controller.poles.omega_n").axis_label.endswith("[rad/s]")
    assert quantity("sat_share").unit == "%" and quantity("sat_share").scale == 100.0


def test_trend_rule():
    rng = np.random.default_rng(0)
    x = rng.random(12)
    kind, xs, ys = trend(x, 2 * x + 1)
    assert kind == "least-squares line" and np.allclose(ys, 2 * xs + 1)
    assert trend(x[:9], x[:9]) is None
    x = rng.random(50)
    kind, xs, ys = trend(x, x)
    assert kind == "binned median" and len(xs) == min(8, 50 // BIN_MIN_POINTS)
    assert np.all(np.diff(xs) > 0)


def _write_sweep(root: Path, n: int) -> Path:
    rng = np.random.default_rng(1)
    d = root / "sweep"
    d.mkdir()
    axes = [{"column": "ground", "kind": "ground", "key": "ground"},
            {"column": "sensors.L.noise_std", "kind": "draw", "key": "sensors.L.noise_std"}]
    metrics = ["apex_error_pct_mean", "sat_share"]
    (d / "sweep.json").write_text(json.dumps({"name": "t", "n_points": n, "axes": axes, "metrics": metrics}))
    with (d / "points.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["point", "ground", "sensors.L.noise_std", "status", *metrics])
        for i in range(n):
            w.writerow([i, "flat" if i % 2 else "rough", f"{5e-5 * rng.random():.6g}", "completed",
                        repr(rng.random()), repr(0.01 * rng.random())])
    return d


def test_sweep_figures_human_labels_percent_and_legends_outside(tmp_path):
    d = _write_sweep(tmp_path, 12)
    from frankctl.report.sweep_figures import load_sweep_dir

    meta, rows = load_sweep_dir(d)
    fig = vs_axes_figure(meta, rows, "sat_share", _axes(meta, rows))
    assert [a.get_xlabel() for a in visible_axes(fig)] == ["ground profile", "L sensor noise σ [mm]"]
    assert visible_axes(fig)[0].get_ylabel() == "saturated share of stance [%]"
    noise_ax = visible_axes(fig)[1]
    pts = np.vstack([c.get_offsets() for c in noise_ax.collections])
    raw = sorted(100 * float(r["sat_share"]) for r in rows)
    assert sorted(pts[:, 1]) == pytest.approx(raw)  # in %, not the 0..1 fraction
    assert sorted(pts[:, 0]) == pytest.approx(sorted(1e3 * float(r["sensors.L.noise_std"]) for r in rows))
    assert all(a.get_legend() is None for a in fig.axes) and fig.legends
    assert "least-squares line" in legend_texts(fig)  # 12 points: no binned median
    hist = histogram_figure(meta, rows, ["sat_share"], None)
    hist.canvas.draw()
    ax = hist.axes[0]
    assert ax.get_legend().get_window_extent().y1 <= ax.get_window_extent().y0 + 1

    paths = sweep_report(d, tmp_path / "rep")
    page = (tmp_path / "rep" / "report.html").read_text()
    assert paths[-1].name == "report.html"
    assert page.count('src="data:image/png;base64,') == len(paths) - 1
    assert "L sensor noise σ [mm]" in page and "saturated share of stance" in page

    cmp_paths = sweep_comparison([d, d], tmp_path / "cmp")
    md = (tmp_path / "cmp" / "comparison.md").read_text()
    rows_csv = list(csv.DictReader(open(tmp_path / "cmp" / "comparison.csv")))
    sat_csv = next(r for r in rows_csv if r["metric"] == "sat_share")
    assert float(sat_csv["p50"]) < 0.01  # SI fraction in the CSV
    assert f"{100 * float(sat_csv['p50']):.4g}" in md and "| % |" in md
    # every row has as many cells as the header, bars in labels escaped
    from frankctl.report.mdpage import _cells

    table = [ln for ln in md.splitlines() if ln.startswith("|")]
    assert len({len(_cells(ln)) for ln in table}) == 1
    assert (tmp_path / "cmp" / "report.html") in cmp_paths


def test_markdown_page_renders_tables_headings_and_lists():
    out = markdown_to_html("# T\n\n- a `b`\n\n## S\n\n| x | y |\n|---|---|\n| 1 | 2 |\n\ntext\nmore")
    assert "<h1>T</h1>" in out and "<h2>S</h2>" in out
    assert "<li>a <code>b</code></li>" in out
    assert "<th>x</th><th>y</th></tr><tr><td>1</td><td>2</td>" in out
    assert "<p>text more</p>" in out
    assert "<td>|L| RMS</td><td>3</td>" in markdown_to_html("| a | b |\n|---|---|\n| \\|L\\| RMS | 3 |")


def test_current_use_without_saturation_is_one_panel(make_run):
    run = make_run("calm", hops=3)
    rewrite_csv(run / "trace.csv", lambda row: row.update(u_leg=repr(0.5 * float(row["u_leg"]))))
    fig = F.current_figure(run)
    assert len(fig.axes) == 1
    assert any("no stance of 3 reaches the limit" in t.get_text() for t in fig.axes[0].texts)
    assert_no_empty_panel(fig)


def test_policy_marks_a_hold_of_no_length_at_its_turning_point():
    """The step-length planner's t_s often is the instant L_a0 is reached: the profile turns
    without holding (hop 18 of configs/step_length.yaml), and Fig. 6 drew no t_s for it."""
    t = np.linspace(0, 0.2, 201)
    t_s, la0 = 0.05, 0.014
    # down at 0.12 m/s to L_a0, straight back up at 0.5 m/s; rounded by a sampled corner
    la = np.where(t < t_s, 0.02 - 0.12 * t, la0 + 0.5 * (t - t_s))
    la = np.convolve(np.pad(la, 3, mode="edge"), np.ones(7) / 7, mode="valid")
    marks = F.policy_marks(t, la)
    assert marks is not None
    assert marks[1] == pytest.approx(t_s, abs=6e-3)  # measured 2 ms off: the corner is rounded
    assert marks[0] == pytest.approx(la0, abs=1e-3)  # measured 0.33 mm
