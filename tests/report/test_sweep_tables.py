"""A sweep's tables as a person reads them (issue 26): the best points on the page as in the
terminal, every column headed by its whole key and its unit, values in that unit."""
from __future__ import annotations

import csv
import html
import json
import re
from pathlib import Path
from types import SimpleNamespace

from rich.console import Console

from frankctl.cli.sweep_cmd import result_tables
from frankctl.report.sweep_figures import sweep_report
from frankctl.sweep.best import best_points

KEY = "controller.poles.omega_n"
# headline (apex error) per point; point 4 is the best, then 7, 2; point 5 fell
APEX = [0.30, 0.25, 0.12, 0.40, 0.05, 0.01, 0.50, 0.08, 0.33]


def _sweep(root: Path) -> Path:
    d = root / "sweep"
    d.mkdir()
    axes = [{"column": KEY, "kind": "grid", "key": KEY},
            {"column": "controller.poles.zeta", "kind": "grid", "key": "controller.poles.zeta"}]
    metrics = ["apex_error_pct_mean", "sat_share", "L_rms_mm_mean"]
    (d / "sweep.json").write_text(json.dumps({"name": "gains", "n_points": 9, "axes": axes,
                                              "metrics": metrics}))
    with (d / "points.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["point", KEY, "controller.poles.zeta", "status", *metrics])
        for i, e in enumerate(APEX):
            w.writerow([i, [25.0, 40.0, 60.0][i % 3], [0.7, 1.0, 1.4][i // 3],
                        "fell" if i == 5 else "completed", repr(e), repr(0.0125 + 0.001 * i), "0.2"])
    return d


def _rows(d: Path) -> list[dict[str, str]]:
    with (d / "points.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_best_points_are_completed_and_smallest_first(tmp_path):
    best = best_points(_rows(_sweep(tmp_path)), "apex_error_pct_mean")
    assert [r["point"] for r in best] == ["4", "7", "2", "1", "0"]  # 5 fell: not a best point


def test_the_sweep_page_has_the_terminal_s_best_point_table(tmp_path):
    d = _sweep(tmp_path)
    sweep_report(d, tmp_path / "rep")
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "<h2>Best points by mean apex error, all hops (smallest first)</h2>" in page
    section = page.split("Best points by", 1)[1].split("<h2>", 1)[0]
    heads = [html.unescape(h) for h in re.findall(r"<th>(.*?)</th>", section)]
    assert heads == ["point", f"{KEY} [rad/s]", "controller.poles.zeta [-]",
                     "apex_error_pct_mean [% of clearance]"]
    first_cells = re.findall(r"<tr><td[^>]*>(.*?)</td>", section)
    assert first_cells == ["4", "7", "2", "1", "0"]


def test_the_terminal_tables_keep_whole_keys_units_and_percent(tmp_path):
    d = _sweep(tmp_path)
    meta = json.loads((d / "sweep.json").read_text())
    plan = SimpleNamespace(name="gains", points=list(range(9)),
                           spec=SimpleNamespace(metrics=meta["metrics"]),
                           axes=[SimpleNamespace(column=a["column"], kind=a["kind"]) for a in meta["axes"]])
    console = Console(width=80, record=True, color_system=None)
    for t in result_tables(plan, _rows(d), d):
        console.print(t)
    text = console.export_text()
    assert "…" not in text, text  # nothing cut
    assert f"{KEY} [rad/s]" in text and "setting [unit]" in text, text
    # sat_share of the completed points in %, not the 0..1 fraction: points 0..8 but 5
    sat = [100 * (0.0125 + 0.001 * i) for i in range(9) if i != 5]
    line = next(ln for ln in text.splitlines() if ln.lstrip("│ ").startswith("sat_share"))
    assert "%" in line and f"{max(sat):.3f}" in line, line
    best = text.split("best points by", 1)[1]
    point_row = next(ln for ln in best.splitlines() if ln.lstrip("│ ").startswith("point"))
    assert re.findall(r"\d+", point_row) == ["4", "7", "2", "1", "0"], point_row
