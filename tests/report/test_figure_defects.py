"""Defects a reader sees, read off the Figure objects a report draws (issue 26 item 5).

Every figure of a single-run, a two-run and a step-length report is captured as it is saved,
drawn, and checked: titles and legends inside the canvas, every legend entry standing for an
artist the reader can see, no heatmap of a constant.
"""
from __future__ import annotations

import json
import csv
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.lines import Line2D
from scipy.spatial import cKDTree

from frankctl.report import figures as F
from frankctl.report.rundir import load_run
from frankctl.report.sweep_figures import sweep_report
from frankctl.report.tables import COLUMNS

from .conftest import write_run

LONG = "20260101T000000Z_apex_height_with_a_rather_long_descriptive_run_name_s0"


def _add_plan(run: Path) -> Path:
    """h_plan = h_cmd + a learnt correction, so the adaptation figure is drawn."""
    path = run / "steps.csv"
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for k, row in enumerate(rows):
        row["h_plan"] = repr(float(row["h_cmd"]) + 0.002 * (1 - 0.5 ** k))
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return run


def _capture(monkeypatch, runs, out: Path, **kw) -> dict[str, object]:
    """The Figure objects make_figures saves, by file stem."""
    got: dict[str, object] = {}
    original = F.save_figure

    def keep(fig, out_dir, stem, fmt="pdf"):
        got[stem] = fig
        return original(fig, out_dir, stem, "png")

    monkeypatch.setattr(F, "save_figure", keep)
    result = F.make_figures([load_run(r) for r in runs], out, animate=False, fmt="png", **kw)
    assert not result.warnings, result.warnings
    return got


@pytest.fixture(scope="module")
def report_figures(tmp_path_factory):
    root = tmp_path_factory.mktemp("defects")
    pfl = _add_plan(write_run(root, LONG, seed=0))
    base = write_run(root, "20260101T000100Z_apex_height_baseline_with_a_long_name_s0", seed=1,
                     controller="baseline", apex_noise_m=0.01)
    # what the baseline writes: no stance reference
    path = base / "trace.csv"
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        for c in ("L_ref", "Ld_ref", "Ldd_ref", "Lddd_ref", "La_ref", "Ldd", "Lddd"):
            row[c] = "nan"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    sl = write_run(root, "20260101T000200Z_step_length_with_a_long_descriptive_name_s0", seed=2,
                   kind="step_length", hops=7)
    mp = pytest.MonkeyPatch()
    try:
        figs = {}
        for name, runs in (("single", [pfl]), ("compare", [pfl, base]), ("base", [base]),
                           ("step_length", [sl])):
            for stem, fig in _capture(mp, runs, root / name).items():
                figs[f"{name}/{stem}"] = fig
    finally:
        mp.undo()
    return figs


# --- the checks ------------------------------------------------------------------------------


def outside_canvas(fig) -> list[str]:
    """Titles and legends whose drawn extent leaves the figure."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    box = fig.bbox
    items = []
    if fig._suptitle is not None and fig._suptitle.get_text():
        items.append(("suptitle", fig._suptitle))
    for ax in fig.axes:
        for t in (ax.title, ax._left_title, ax._right_title):
            if t.get_text():
                items.append((f"title {t.get_text()!r}", t))
        if ax.get_legend() is not None:
            items.append(("axes legend", ax.get_legend()))
    items += [("figure legend", leg) for leg in fig.legends]
    bad = []
    for what, artist in items:
        e = artist.get_window_extent(r)
        if e.x0 < box.x0 - 1 or e.x1 > box.x1 + 1 or e.y0 < box.y0 - 1 or e.y1 > box.y1 + 1:
            bad.append(f"{what} {e.extents.round()} outside {box.extents.round()}")
    return bad


def _display_points(line: Line2D) -> np.ndarray:
    xy = np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if not len(xy):
        return xy
    return line.axes.transData.transform(xy)


def _in_view(line: Line2D, pts: np.ndarray) -> np.ndarray:
    if not len(pts):
        return pts
    b = line.axes.bbox
    inside = (pts[:, 0] >= b.x0 - 1) & (pts[:, 0] <= b.x1 + 1) & (pts[:, 1] >= b.y0 - 1) \
        & (pts[:, 1] <= b.y1 + 1)
    return pts[inside]


def _hidden(line: Line2D, pts: np.ndarray) -> bool:
    """Every point of ``line`` lies on a same-coloured line: its dashes cannot be seen."""
    px = line.figure.dpi / 72.0
    for other in line.axes.get_lines():
        # only a solid line at least as wide covers another; dashes leave gaps
        if other is line or not other.get_visible() or other.get_linestyle() != "-" \
                or other.get_linewidth() < line.get_linewidth():
            continue
        if not np.allclose(to_rgba(other.get_color()), to_rgba(line.get_color())):
            continue
        o = _display_points(other)
        if len(o) < 2:
            continue
        tol = px * other.get_linewidth()
        d, _ = cKDTree(o).query(pts)
        if np.all(d <= tol):
            return True
    return False


def _visible_match(fig, handle: Line2D) -> bool:
    ls, marker = handle.get_linestyle(), handle.get_marker()
    no_marker = marker in (None, "None", "", " ")
    if ls in ("None", "", " ") and marker == "s":  # a band's swatch: an axvspan/axhspan patch
        return any(p.get_visible() for ax in fig.axes for p in ax.patches)
    for ax in fig.axes:
        for line in ax.get_lines():
            if not line.get_visible():
                continue
            if ls not in ("None", "", " ") and line.get_linestyle() != ls:
                continue
            if not no_marker and line.get_marker() != marker:
                continue
            if no_marker and line.get_linestyle() in ("None", "", " "):
                continue
            pts = _in_view(line, _display_points(line))
            if len(pts) and not _hidden(line, pts):
                return True
    return False


def text_over_data(fig) -> list[str]:
    """Text drawn inside an axes over its own data: Fig. 6's box of L_a0 and t_s covered the
    last hop's curve."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    bad = []
    for ax in fig.axes:
        lines = [ln for ln in ax.get_lines() if ln.get_visible() and ln.get_transform() == ax.transData]
        for text in ax.texts:
            if not text.get_visible() or not text.get_text():
                continue
            e = text.get_window_extent(r)
            if text.get_bbox_patch() is not None:
                e = text.get_bbox_patch().get_window_extent(r)
            for ln in lines:
                pts = _in_view(ln, _display_points(ln))
                inside = ((pts[:, 0] > e.x0) & (pts[:, 0] < e.x1) & (pts[:, 1] > e.y0)
                          & (pts[:, 1] < e.y1)) if len(pts) else np.zeros(0, bool)
                if inside.any():
                    bad.append(f"{text.get_text()[:40]!r} covers {int(inside.sum())} points of "
                               f"{ln.get_label()!r}")
                    break
    return bad


def unseen_legend_entries(fig) -> list[str]:
    fig.canvas.draw()
    bad = []
    for leg in [a.get_legend() for a in fig.axes if a.get_legend()] + list(fig.legends):
        for handle, text in zip(leg.legend_handles, leg.get_texts()):
            if isinstance(handle, Line2D) and not _visible_match(fig, handle):
                bad.append(text.get_text())
    return bad


def constant_images(fig) -> list[str]:
    bad = []
    for ax in fig.axes:
        for im in ax.get_images():
            a = np.ma.masked_invalid(np.ma.asarray(im.get_array(), dtype=float)).compressed()
            if a.size > 1 and np.ptp(a) <= 1e-12 * max(1.0, float(np.abs(a).max())):
                bad.append(f"{ax.get_title()!r}: {a[0]:g} in every cell")
    return bad


# --- the tests -------------------------------------------------------------------------------


def test_the_report_draws_the_figures_it_is_checked_on(report_figures):
    stems = {k.split("/", 1)[1].split("_20260101")[0] for k in report_figures}
    for want in ("adaptation", "fig5_apex_tracking", "fig7_step_lengths", "phase_portrait",
                 "overlay_stance", "fig2_apex_error_comparison", "fig4_stance_tracking"):
        assert want in stems, stems


def test_titles_and_legends_inside_the_canvas(report_figures):
    bad = [f"{k}: {b}" for k, fig in report_figures.items() if (b := outside_canvas(fig))]
    assert not bad, "\n".join(bad)


def test_every_legend_entry_stands_for_a_visible_artist(report_figures):
    bad = [f"{k}: {b}" for k, fig in report_figures.items() if (b := unseen_legend_entries(fig))]
    assert not bad, "\n".join(bad)


def test_no_text_covers_the_data(report_figures):
    bad = [f"{k}: {b}" for k, fig in report_figures.items() if (b := text_over_data(fig))]
    assert not bad, "\n".join(bad)


def test_fig6_marks_every_hop_it_draws(report_figures):
    """L_a0 and t_s of each hop in its legend entry; hop 17 of configs/step_length.yaml had
    neither line nor label (its plan turns without a hold: test_figures.py)."""
    fig = next(f for k, f in report_figures.items() if k.startswith("step_length/fig6_"))
    entries = [t.get_text() for t in fig.axes[0].get_legend().get_texts() if t.get_text().startswith("hop ")]
    assert len(entries) == 3 and all("$t_s$ = " in e and "$L_{a0}$ = " in e for e in entries), entries
    ts_lines = [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "-."
                and np.ptp(np.asarray(ln.get_xdata(), float)) == 0]
    assert len(ts_lines) == 3


def test_the_checks_catch_what_they_guard():
    """A cut title, a dashed entry with no dashed line and one under its solid twin all fail."""
    from frankctl.report.canvas import agg_figure

    fig = agg_figure((3, 2))
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1], color="C0", lw=1.4, label="actual")
    ax.plot([0, 1], [0, 1], color="C0", lw=1.0, ls="--")
    ax.legend(handles=[Line2D([], [], color="C0", label="actual"),
                       Line2D([], [], ls="--", color="0.3", label="reference (dashed)"),
                       Line2D([], [], ls=":", color="0.3", label="plan (dotted)")])
    fig.suptitle("a title far too long to fit across a three inch wide figure, cut on both sides")
    assert outside_canvas(fig)
    assert unseen_legend_entries(fig) == ["reference (dashed)", "plan (dotted)"]
    box = agg_figure((3, 2))
    bax = box.subplots()
    bax.plot(np.linspace(0, 1, 50), np.full(50, 0.05))  # along the bottom, under the box
    bax.set_ylim(0, 1)
    bax.text(0.99, 0.03, "hop 32: L_a0 = 0.022 m\nlonger line of marks", transform=bax.transAxes,
             ha="right", va="bottom", bbox=dict(fc="white"))
    bax.text(0.02, 0.97, "clear of the data", transform=bax.transAxes, va="top", fontsize=6)
    assert len(text_over_data(box)) == 1
    im_fig = agg_figure((3, 2))
    im_fig.subplots().imshow(np.full((2, 3), 15.0))
    assert constant_images(im_fig)


def _constant_sweep(root: Path) -> Path:
    d = root / "sweep"
    d.mkdir()
    axes = [{"column": "a", "kind": "grid", "key": "a"}, {"column": "b", "kind": "grid", "key": "b"}]
    metrics = ["apex_error_pct_mean", "u_peak_max"]
    (d / "sweep.json").write_text(json.dumps({"name": "t", "n_points": 9, "axes": axes,
                                              "metrics": metrics}))
    rng = np.random.default_rng(0)
    with (d / "points.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["point", "a", "b", "status", *metrics])
        for i in range(9):
            w.writerow([i, 0.1 * (i % 3), 0.2 * (i // 3), "completed", repr(rng.random()), "15.0"])
    return d


def test_a_constant_sweep_metric_is_said_not_mapped(tmp_path, monkeypatch):
    import frankctl.report.sweep_figures as S

    drawn = []
    original = S.heatmap_figure
    monkeypatch.setattr(S, "heatmap_figure", lambda *a: drawn.append(original(*a)) or drawn[-1])
    paths = sweep_report(_constant_sweep(tmp_path), tmp_path / "rep")
    names = [p.name for p in paths]
    assert any("apex_error_pct_mean_heatmap" in n for n in names), names
    assert not any("u_peak_max_heatmap" in n for n in names), names
    assert drawn and not [b for f in drawn if (b := constant_images(f))]
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "15 A at every completed point" in page


# --- titles by content, the paper's reference, the log floor, hop numbers ---------------------


def _fig(report_figures, key):
    return next(f for k, f in report_figures.items() if k.startswith(key))


def test_only_baseline_against_pfl_is_titled_fig2(report_figures, make_run, tmp_path):
    assert "(Fig. 2)" in _fig(report_figures, "compare/fig2_").get_suptitle()
    two_pfl = F.fig2_comparison([make_run("a", seed=0), make_run("b", seed=3)])
    title = two_pfl.get_suptitle()
    assert "Fig. 2" not in title and "runs of pfl compared" in title
    res = F.make_figures([load_run(make_run("c", seed=4)), load_run(make_run("d", seed=5))],
                         tmp_path / "out", animate=False, fmt="png")
    compared = next(f for f in res.figures if f.base == F.APEX_COMPARISON)
    assert "Fig. 2" not in compared.title
    # nor named so: replicate's fig7 folder held a fig2_apex_error_comparison.png
    assert not list((tmp_path / "out").glob("fig2_*")), list((tmp_path / "out").glob("fig2_*"))


def _no_apex_commands(run: Path) -> Path:
    """steps.csv as a step-length run writes it: no apex command, so no apex error."""
    path = run / "steps.csv"
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        row["h_cmd"] = row["apex_error_pct"] = "nan"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return run


def test_step_length_runs_compared_have_no_apex_comparison(make_run, tmp_path):
    """replicate's fig7 report (paper_fig7 against improved_fig7) drew a "Fig. 2" of apex
    heights nobody commanded."""
    runs = [_no_apex_commands(make_run(n, seed=k, kind="step_length", hops=7))
            for k, n in enumerate(("paper_fig7", "improved_fig7"))]
    res = F.make_figures([load_run(r) for r in runs], tmp_path / "out", animate=False, fmt="png")
    assert not [f.key for f in res.figures if "apex" in f.base and "comparison" in f.base]
    assert not list((tmp_path / "out").glob("*apex*comparison*"))
    assert any("no apex commands" in s for s in res.skipped), res.skipped
    assert sum(f.base == "fig7_step_lengths" for f in res.figures) == 2


def test_fig5_shows_the_papers_hardware_result_as_a_band(report_figures):
    fig = _fig(report_figures, "single/fig5_")
    err_ax = next(a for a in fig.axes if a.get_ylabel().startswith("apex error"))
    texts = [t.get_text() for t in err_ax.get_legend().get_texts()]
    assert "paper's Fig. 5, hardware: 1.6 ± 1.3 %" in texts
    spans = [(p.get_y(), p.get_y() + p.get_height()) for p in err_ax.patches if p.get_hatch()]
    assert spans == [pytest.approx((0.3, 2.9))]  # 1.6 − 1.3 to 1.6 + 1.3 [%]
    assert err_ax.get_ylim()[1] >= 2.9  # in view, not cut at the run's own errors


def test_errors_below_the_log_floor_are_drawn_open_at_the_floor(make_run):
    a, b = make_run("a", seed=0), make_run("b", seed=1, controller="baseline")
    path = a / "steps.csv"
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    rows[2]["apex_error_pct"] = "1e-06"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    fig = F.fig2_comparison([a, b])
    err_ax = fig.axes[1]
    filled = [l for l in err_ax.get_lines() if l.get_marker() == "o"]
    floor = [l for l in err_ax.get_lines() if l.get_marker() == "v"]
    assert len(floor) == 1 and list(floor[0].get_xdata()) == [3]  # steps.csv row 2 is hop 3
    assert list(floor[0].get_ydata()) == [F.LOG_FLOOR_PCT] and floor[0].get_markerfacecolor() == "white"
    assert all(3 not in list(l.get_xdata()) for l in filled if l.get_color() == floor[0].get_color())
    assert any("below 0.001 %" in t for t in (t.get_text() for t in fig.legends[0].get_texts()))
    # and no floor entry when nothing is below it
    assert not any("below" in t.get_text() for t in
                   F.fig2_comparison([make_run("c", seed=2), b]).legends[0].get_texts())


def test_hops_are_counted_from_1_in_figures(report_figures, session_runs):
    fig5 = _fig(report_figures, "single/fig5_")
    achieved = next(l for l in fig5.axes[0].get_lines() if l.get_marker() == "o")
    assert list(achieved.get_xdata())[0] == 1  # steps.csv's step 0 is the first hop
    run = load_run(session_runs["pfl"])
    fig4 = F.fig4_stance(run, hops=[1, 2])  # API hops are steps.csv's 0-based indices
    assert {"hop 2", "hop 3"} <= set(t.get_text() for t in fig4.axes[0].get_legend().get_texts())
    assert "hops 2, 3" in F.stance_tracking_caption(run, [1, 2])


# --- one unit, one numbering (issue 26, "Units and numbering") -------------------------------


def _unit(label: str) -> str:
    m = re.search(r"\[([^\]]+)\]\s*$", label)
    assert m, label
    return m.group(1)


def test_per_hop_axes_say_hop_and_count_from_1(report_figures):
    per_hop = []
    for key, fig in report_figures.items():
        for ax in fig.axes:
            assert ax.get_xlabel() != "step", f"{key}: an x axis still says 'step'"
            if ax.get_xlabel() == "hop":
                # data lines only: an axhline's x runs 0..1 across the axes, not over hops
                xs = [x for line in ax.get_lines() if line.get_transform() == ax.transData
                      for x in np.asarray(line.get_xdata(), float) if np.isfinite(x)]
                xs += [p.get_x() + p.get_width() / 2 for p in ax.patches if hasattr(p, "get_width")
                       and p.get_width() < 1]  # bars, not the spans of clamped hops
                if xs:
                    per_hop.append((key, min(xs)))
    assert per_hop, "no per-hop axis was checked"
    bad = [(k, x) for k, x in per_hop if x < 1 - 1e-9]
    assert not bad, bad  # hop 0 would be steps.csv's index, not a count


def test_fig7_error_panel_is_in_the_tables_unit(report_figures):
    fig = next(f for k, f in report_figures.items() if k.startswith("step_length/fig7_"))
    err_ax = next(a for a in fig.axes if a.get_ylabel().startswith("step-length error"))
    table = next(c for c in COLUMNS if c.key == "step_length_error_mean")
    assert _unit(err_ax.get_ylabel()) == _unit(table.header) == "mm"
    band = next(t.get_text() for t in err_ax.get_legend().get_texts() if "mean ± std" in t.get_text())
    assert band.endswith(" mm"), band
