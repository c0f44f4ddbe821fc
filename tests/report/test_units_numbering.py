"""One unit per quantity and one hop numbering wherever a person reads them (issue 26, "Units
and numbering"): the figures, the report's tables and `frankctl simulate`'s summary."""
from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np
from rich.console import Console

from frankctl.cli.simulate_cmd import summary_table
from frankctl.report import animation
from frankctl.report.rundir import load_run
from frankctl.report.tables import COLUMNS, clamped_hops_note



def test_the_animation_title_counts_hops_from_1(make_run, tmp_path, monkeypatch):
    made = []

    class Kept(animation.Figure):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            made.append(self)

    monkeypatch.setattr(animation, "Figure", Kept)
    animation.animate_hops(load_run(make_run("a")), [1, 2], tmp_path / "a.gif")
    assert made[0].axes[0].get_title().endswith("hops 2, 3")  # steps.csv rows 1, 2


# --- the summary tables ---------------------------------------------------------------------


def _summary(kind: str, clamped: int = 0) -> dict:
    nan = math.nan
    s = dict(kind=kind, status="completed", reason="", hops=6, hops_requested=6,
             apex_error_pct_mean=nan, apex_error_pct_std=nan, apex_error_height_pct_mean=nan,
             apex_error_height_pct_std=nan, apex_error_pct_max=nan, apex_error_pct_mean_hop3on=nan,
             xdot_error_pct_abs_mean_hop5on=nan, xdot_error_pct_abs_max_hop5on=nan,
             clamped_commands=clamped, L_rms_mm_mean=0.1, u_peak_max=12.0, sat_share=0.0123,
             plan_ms_p50=1.0, plan_ms_p99=2.0, sim_time_s=3.0, wall_s=0.1)
    if kind == "step_length":
        s.update(step_length_error_mean=4.1e-5, step_length_error_std=2e-5)
    else:
        s.update(apex_error_pct_mean=1.0, apex_error_pct_std=0.5, apex_error_height_pct_mean=0.2,
                 apex_error_height_pct_std=0.1, apex_error_pct_max=2.0)
    return s


def _text(table) -> str:
    c = Console(width=120, record=True, color_system=None)
    c.print(table)
    return c.export_text()


def test_the_step_length_summary_has_no_empty_apex_rows():
    text = _text(summary_table(_summary("step_length"), None))
    assert "– ± –" not in text and "apex error mean" not in text, text
    assert re.search(r"step-length error mean ± std \[mm\]\s+│\s+0\.041 ± 0\.020", text), text


def test_the_saturated_share_is_in_percent_as_in_the_report():
    text = _text(summary_table(_summary("apex_height"), None))
    sat = next(c for c in COLUMNS if c.key == "sat_share")
    assert "[%]" in sat.header and "saturated share of stance [%]" in text
    assert re.search(r"saturated share of stance \[%\]\s+│\s+1\.23 ", text), text


def test_a_clamped_run_s_headline_says_which_hops_it_counts(make_run):
    steps = [dict(apex_error_pct=e, clamped=int(c)) for e, c in
             zip([0.1, 0.3, 8.0, 0.2, 9.0, 0.2], [0, 0, 1, 0, 1, 0])]
    text = _text(summary_table(_summary("apex_height", clamped=2), None, steps))
    assert "all hops, 2 clamped among them [% of clearance]" in text, text
    inreach = np.array([0.1, 0.3, 0.2, 0.2])
    assert re.search(rf"the 4 hops in reach \[% of clearance\]\s+│\s+{inreach.mean():.3f} ± "
                     rf"{inreach.std(ddof=1):.3f}", text), text
    # the report says the same, from steps.csv
    run = make_run("clamped")
    path = run / "steps.csv"
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for k, row in enumerate(rows):
        row["clamped"] = "1" if k in (2, 4) else "0"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    loaded = load_run(run)
    note = clamped_hops_note(loaded)
    e = np.array([float(r["apex_error_pct"]) for k, r in enumerate(rows) if k not in (2, 4)])
    assert note is not None and "counts all 6 hops, the 2 clamped" in note and "hops 3, 5" in note
    assert f"{e.mean():.2f} ± {e.std(ddof=1):.2f} % of clearance" in note
    assert clamped_hops_note(load_run(make_run("none_clamped"))) is None


def test_the_report_page_carries_the_clamped_note(make_run, tmp_path: Path):
    from frankctl.report import make_report

    run = make_run("c")
    path = run / "steps.csv"
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for k, row in enumerate(rows):
        row["clamped"] = "1" if k == 1 else "0"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    res = make_report([run], tmp_path / "rep", animate=False, fmt="png")
    page = res.html.read_text()
    assert "the 1 clamped (command out of reach: hop 2)" in page
