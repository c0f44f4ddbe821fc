"""`frankctl simulate` through the real typer app: outputs, and clear errors for bad configs."""
import json

import pytest
from typer.testing import CliRunner

from frankctl.cli.main import app
from tests.conftest import CONFIGS

runner = CliRunner()


def test_simulate_writes_a_run_directory(tmp_path):
    out = tmp_path / "run"
    r = runner.invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--set", "commands.hops=3",
                            "--seed", "4", "--out", str(out), "-q"])
    assert r.exit_code == 0, r.output
    assert "completed" in r.output
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["seed"] == 4
    assert "--set commands.hops=3" in meta["command"]
    assert (out / "overrides.yaml").read_text().strip() == "- commands.hops=3"
    assert len((out / "steps.csv").read_text().splitlines()) == 4


def test_existing_run_directory_is_never_overwritten(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "steps.csv").write_text("precious\n")
    r = runner.invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--out", str(out), "-q"])
    assert r.exit_code == 2
    assert (out / "steps.csv").read_text() == "precious\n"


@pytest.mark.parametrize("override, key, rule", [
    ("controller.gainz=1", "controller.gainz", "unknown key"),
    ("robot.m_s=-1", "robot.m_s", "greater than 0"),
    ("robot.u_max=0", "robot.u_max", "greater than 0"),
    ("commands.h_apex.3=0.54", "commands.h_apex.3", "above L0"),
    ("robot.k=.nan", "robot.k", "finite"),
    ("controller.poles.zeta=abc", "controller.poles.zeta", "number"),
    ("planner.energy=magic", "planner.energy", "model_exact"),
    ("plant.scale.kk=1.1", "plant.scale", "not a numeric robot parameter"),
])
def test_bad_override_exits_2_naming_the_key(override, key, rule, tmp_path):
    r = runner.invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--set", override,
                            "--out", str(tmp_path / "x")])
    assert r.exit_code == 2, r.output
    assert key in r.output and rule in r.output, r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "x").exists()  # nothing is started on a bad config


def test_bad_yaml_file_with_unknown_key_exits_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((CONFIGS / "apex_height.yaml").read_text() + "\nsensor: {}\n")
    (tmp_path / "frank.yaml").write_text((CONFIGS / "frank.yaml").read_text())
    r = runner.invoke(app, ["simulate", str(bad)])
    assert r.exit_code == 2
    assert "sensor" in r.output and "unknown key" in r.output


def test_robot_file_rejects_negative_mass(tmp_path):
    (tmp_path / "frank.yaml").write_text((CONFIGS / "frank.yaml").read_text().replace("m_l: 0.548", "m_l: -0.5"))
    cfg = tmp_path / "exp.yaml"
    cfg.write_text((CONFIGS / "apex_height.yaml").read_text())
    r = runner.invoke(app, ["simulate", str(cfg)])
    assert r.exit_code == 2
    assert "robot.m_l" in r.output and "-0.5" in r.output


def test_missing_config_file_exits_2(tmp_path):
    r = runner.invoke(app, ["simulate", str(tmp_path / "nope.yaml")])
    assert r.exit_code == 2
    assert "not found" in r.output


def test_simulate_report_flag_writes_the_report_into_the_run(tmp_path, monkeypatch):
    # What this guards is the wiring (--report writes the run's report into run/report); the
    # report's own defaults, the PDFs and the animation, are tests/report's (test_report.py's
    # session reports). Without them the report costs a third of the CPU (a 3-hop run, no animation:
    # 2.3-3.5 s CPU for the PNGs alone, 6.3-8.8 s with the PDFs).
    import frankctl.report as report

    made = []

    def png_only(run_dirs, out_dir, **kw):
        made.append(kw)
        return make_report(run_dirs, out_dir, **{**kw, "animate": False, "fmt": "png"})

    make_report = report.make_report
    monkeypatch.setattr(report, "make_report", png_only)
    out = tmp_path / "run"
    r = runner.invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--set", "commands.hops=3",
                            "--out", str(out), "--report", "-q"])
    assert r.exit_code == 0, r.output
    page = out / "report" / "report.html"
    assert page.stat().st_size > 10_000
    assert (out / "report" / "fig5_apex_tracking.png").stat().st_size > 1000
    assert "data:image/png;base64," in page.read_text()
    assert made == [{}]  # the report's own defaults, once
