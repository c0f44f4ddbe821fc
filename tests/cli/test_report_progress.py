"""`frankctl report` says what it is doing: one plain line per stage when not on a terminal."""
from typer.testing import CliRunner

from frankctl.cli.main import app
from tests.conftest import CONFIGS

runner = CliRunner()


def test_report_prints_its_stages(tmp_path):
    run = tmp_path / "run"
    r = runner.invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--set", "commands.hops=2",
                            "--out", str(run), "-q"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["report", str(run), "--no-animation"])
    assert r.exit_code == 0, r.output
    stages = [ln.split(" (")[0] for ln in r.output.splitlines() if ln.startswith("report: ") and ln.endswith(" s)")]
    # the stages, then one line per figure as it is drawn (each takes a fraction of a second)
    assert stages[:2] == ["report: reading 1 run directory", "report: drawing figures"], r.output
    assert stages[-1] == "report: writing report.csv and report.html", r.output
    assert {"report: drawing fig4_stance_tracking", "report: drawing fig5_apex_tracking"} <= set(stages), r.output
