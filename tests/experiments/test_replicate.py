"""`frankctl replicate` end to end on reduced hops: every run made, the table filled from them."""
import csv
import json

import pytest
from typer.testing import CliRunner

from frankctl.cli.main import app
from frankctl.experiments.replicate import RUNS

runner = CliRunner()
HOPS = 4


@pytest.fixture(scope="module")
def replicated(tmp_path_factory):
    # The group reports draw PNGs only: these tests read replicate's table, page and the PNGs it
    # embeds, never a PDF, and the PDF beside each figure was most of this fixture's time (the
    # PDFs are checked in tests/report/test_report.py). make_report's call is otherwise replicate's.
    import frankctl.report.replicate as rep  # where replicate's page and its group reports are made

    mp = pytest.MonkeyPatch()
    real = rep.make_report
    mp.setattr(rep, "make_report", lambda *a, **kw: real(*a, **{**kw, "fmt": "png"}))
    out = tmp_path_factory.mktemp("rep") / "replicate"
    try:
        r = runner.invoke(app, ["replicate", "--out", str(out), "--hops", str(HOPS)])
    finally:
        mp.undo()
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
            cell = row[col]
            # a number from a run, never a placeholder for one that is missing
            assert any(ch.isdigit() for ch in cell) and "–" != cell.strip() and "nan" not in cell.lower(), \
                (row["quantity"], col, cell)
    by = {r["quantity"]: r for r in rows}

    def row(prefix):
        return next(r for q, r in by.items() if q.startswith(prefix))

    def steps(name):
        with open(out / name / "steps.csv") as fh:
            return list(csv.DictReader(fh))

    def col(name, key):
        return [float(s[key]) for s in steps(name)]

    def summary(name):
        return json.loads((out / name / "summary.json").read_text())

    # each cell recomputed here from the run directory replicate wrote, not from its helpers
    for name, cell in (("paper_fig4_fig5", "frankctl, paper method"), ("improved_fig4_fig5", "frankctl, improved method")):
        td, to = col(name, "t_td"), col(name, "t_to")
        stance = [b - a for a, b in zip(td, to)]
        assert row("Stance duration")[cell] == f"{1e3 * min(stance):.0f}–{1e3 * max(stance):.0f}"
        flight = [b - a for a, b in zip(to[:-1], td[1:])]
        assert row("Flight duration")[cell] == f"{1e3 * min(flight):.0f}–{1e3 * max(flight):.0f}"
        xd = col(name, "xdot_apex")
        assert row("Forward speed at apex")[cell] == f"{sum(xd) / len(xd):.3f} ({min(xd):.3f}–{max(xd):.3f})"
    for name, cell in (("paper_fig7", "frankctl, paper method"), ("improved_fig7", "frankctl, improved method")):
        feas = [s for s in steps(name) if s["feasible"] == "1"]
        err = [abs(float(s["step_length_error"])) for s in feas]
        assert row("Fig. 7 step-length error |S")[cell].startswith(
            f"{1e3 * sum(err) / len(err):.3f} (max {1e3 * max(err):.3f}), {len(feas)} feasible")
    for prefix, name in (("Fig. 2 baseline apex error, vertical", "fig2_vertical"),
                         ("Fig. 2 baseline apex error, forward", "fig2_forward")):
        for method, cell in (("paper", "frankctl, paper method"), ("improved", "frankctl, improved method")):
            s = summary(f"{method}_{name}")
            fmt = ".3f" if s["apex_error_pct_mean"] < 1 else ".2f"
            assert row(prefix)[cell] == f"{s['apex_error_pct_mean']:{fmt}} ± {s['apex_error_pct_std']:{fmt}}"
    ratio = summary("paper_fig2_forward")["apex_error_pct_mean"] / summary("paper_fig4_fig5")["apex_error_pct_mean"]
    assert row("Fig. 2 baseline / PFL")["frankctl, paper method"] == f"{ratio:.1f}×"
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


def test_runs_compared_fly_the_same_commands():
    """Overlays and table rows compare methods on one task: the improved Fig. 4/5 runs were on
    0.60-0.66 m while the paper's flew 0.68-0.74 m (issue 26). Each report group is one task,
    and every improved PFL variant flies its paper run's commands."""
    from frankctl.config.load import load_experiment
    from frankctl.experiments.replicate import CONFIGS
    from frankctl.report.replicate import GROUPS

    def task(spec):
        cfg = load_experiment(CONFIGS / spec.config, list(spec.overrides))[0]
        return (cfg.kind, cfg.commands.h_apex, cfg.commands.step_length, cfg.commands.hold_hops,
                cfg.initial.y_apex)

    tasks = {s.name: task(s) for s in RUNS}
    for group, names in GROUPS:
        assert len({repr(tasks[n]) for n in names}) == 1, (group, names)
    for s in RUNS:
        if s.name.startswith(("improved_fig4_fig5", "improved_fig7")):
            partner = "paper_fig4_fig5" if "fig4_fig5" in s.name else "paper_fig7"
            assert tasks[s.name] == tasks[partner], (s.name, partner)
    assert tasks["improved_fig4_fig5"][1][:3] == [0.70, 0.72, 0.69]
    # the improved baseline on the commands it is tuned for, said in its note
    assert tasks["improved_fig2_forward"][1][:3] == [0.62, 0.64, 0.61]
    assert all("0.60-0.66" in s.note for s in RUNS if s.name.startswith("improved_fig2"))
