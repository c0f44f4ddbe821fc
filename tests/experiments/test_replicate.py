"""`frankctl replicate` end to end on reduced hops: every run made, the table filled from them."""
import csv
import json
import math

import pytest
from typer.testing import CliRunner

from frankctl.cli.main import app
from frankctl.experiments.replicate import RUNS

runner = CliRunner()
HOPS = 4


@pytest.fixture(scope="module")
def replicated(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "replicate"
    r = runner.invoke(app, ["replicate", "--out", str(out), "--hops", str(HOPS)])
    assert r.exit_code == 0, r.output
    return out, r.output


@pytest.mark.slow
def test_every_paper_and_improved_run_is_made(replicated):
    out, output = replicated
    for s in RUNS:
        assert s.name in output  # the terminal says which run is going
        summary = json.loads((out / s.name / "summary.json").read_text())
        assert summary["status"] == "completed" and summary["hops"] == HOPS, s.name
    assert {s.method for s in RUNS} == {"paper", "improved"}


@pytest.mark.slow
def test_the_table_is_filled_from_the_runs(replicated):
    out, _ = replicated
    with open(out / "replicate.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) >= 10
    for row in rows:
        for col in ("frankctl, paper method", "frankctl, improved method"):
            assert any(ch.isdigit() for ch in row[col]), (row["quantity"], col, row[col])
    by = {r["quantity"]: r for r in rows}
    apex = next(r for q, r in by.items() if q.startswith("Fig. 5 apex error"))
    assert apex["paper reports"].startswith("1.6 ± 1.3")
    # the cell is the run's own summary, not a typed number
    s = json.loads((out / "paper_fig4_fig5" / "summary.json").read_text())
    fmt = ".3f" if s["apex_error_pct_mean"] < 1 else ".2f"
    assert apex["frankctl, paper method"] == f"{s['apex_error_pct_mean']:{fmt}} ± {s['apex_error_pct_std']:{fmt}}"
    rate = next(r for q, r in by.items() if q.startswith("Controller rate"))
    assert rate["frankctl, paper method"] == "1"
    md = (out / "replicate.md").read_text()
    assert "frankctl replicate" in md and md.count("\n|") >= len(rows) + 1


@pytest.mark.slow
def test_the_page_shows_the_regenerated_figures(replicated):
    out, _ = replicated
    page = (out / "replicate.html").read_text()
    assert page.count("data:image/png;base64,") >= 8
    for fig in ("Fig. 2", "Fig. 4", "Fig. 5", "Fig. 6", "Fig. 7"):
        assert fig in page
    assert "What differs and why" in page
    assert (out / "report" / "fig4_fig5" / "report.html").is_file()


def test_replicate_never_writes_over_a_directory(tmp_path):
    (tmp_path / "x").write_text("precious")
    r = runner.invoke(app, ["replicate", "--out", str(tmp_path), "--hops", "2"])
    assert r.exit_code == 2
    assert "exists and is not empty" in " ".join(r.output.split())  # rich wraps at the runner's 80 columns
    assert (tmp_path / "x").read_text() == "precious"
