"""`frankctl report` through typer, as the main app will register it."""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from frankctl.cli.report_cmd import default_out_dir, parse_hops, report_command


@pytest.fixture
def app() -> typer.Typer:
    app = typer.Typer()
    app.callback()(lambda: None)  # a group, so `report` is a subcommand as in frankctl
    app.command("report")(report_command)
    return app


def test_report_command_writes_page_and_prints_table(app, make_run, tmp_path):
    run = make_run("r", hops=3)
    out = tmp_path / "rep"
    # --format png: the PDFs were most of this test's time, and asserting their absence checks
    # that --format reaches the report (the PDFs themselves: tests/report/test_report.py)
    result = CliRunner().invoke(app, ["report", str(run), "--out", str(out), "--no-animation",
                                      "--hops", "1-2", "--format", "png"])
    assert result.exit_code == 0, result.output
    assert (out / "report.html").is_file()
    assert not list(out.glob("*.gif"))
    assert list(out.glob("*.png")) and not list(out.glob("*.pdf"))
    assert str(out / "report.html") in result.stdout
    assert "apex error, all hops [% of clearance]" in result.stdout and "completed" in result.stdout


@pytest.mark.parametrize("args, message", [
    (["{empty}"], "not a run directory"),
    (["{run}", "--hops", "x-2"], "--hops"),
])
def test_bad_input_exits_2_with_message_and_no_traceback(app, make_run, tmp_path, args, message):
    run = make_run("r", hops=3)
    empty = tmp_path / "empty"
    empty.mkdir()
    argv = ["report"] + [a.format(run=run, empty=empty) for a in args] + [
        "--out", str(tmp_path / "o")]
    result = CliRunner().invoke(app, argv)
    assert result.exit_code == 2
    assert message in result.stderr
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_parse_hops():
    assert parse_hops(None) is None and parse_hops(" ") is None
    assert parse_hops("3,5-7, 5") == [3, 5, 6, 7]
    for bad in ("a", "5-3", "-1", "1-b"):
        with pytest.raises(ValueError):
            parse_hops(bad)


def test_default_out_dir(tmp_path, monkeypatch):
    run = tmp_path / "run"
    assert default_out_dir([run]) == run / "report"
    monkeypatch.chdir(tmp_path)
    now = datetime(2026, 1, 2, 3, 4, 5, tzinfo=timezone.utc)
    first = default_out_dir([run, run], now)
    assert first == Path("results/report_20260102T030405Z")
    first.mkdir(parents=True)
    assert default_out_dir([run, run], now) == Path("results/report_20260102T030405Z-1")


def test_report_hops_are_counted_from_1_as_the_figures_show_them(app, make_run, tmp_path):
    run = make_run("r", hops=3)
    out = tmp_path / "rep"
    result = CliRunner().invoke(app, ["report", str(run), "--out", str(out), "--no-animation",
                                      "--hops", "2", "--format", "png"])
    assert result.exit_code == 0, result.output
    # --hops 2 is steps.csv's step 1, and the captions name it as it was typed
    assert "stance of hops 2." in (out / "report.html").read_text()
    zero = CliRunner().invoke(app, ["report", str(run), "--out", str(tmp_path / "z"), "--hops", "0"])
    assert zero.exit_code != 0 and "counted from 1" in zero.output
