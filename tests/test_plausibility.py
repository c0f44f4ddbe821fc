"""Issue 26 item 3: values a config accepts but the physics hardly allows get a warning on
stderr naming the likely unit mistake; the run is not stopped (frankctl/plausibility.py)."""
from __future__ import annotations

import pytest
from typer.testing import CliRunner

from frankctl.config.load import load_experiment
from frankctl.plausibility import RULES, plausibility_warnings
from tests.conftest import CONFIGS

APEX = str(CONFIGS / "apex_height.yaml")


def warnings_for(*overrides: str) -> list[str]:
    cfg, _ = load_experiment(APEX, list(overrides))
    return plausibility_warnings(cfg)


def test_shipped_config_has_no_warning():
    assert warnings_for() == []


@pytest.mark.parametrize("override, needles", [
    # the runs: degrees typed into a radians key, radians into a degrees key
    ("sensors.theta.noise_std=0.05", ["sensors.theta.noise_std = 0.05", "2.86 deg", "degrees meant?",
                                      "0.05 deg is 0.000873 rad"]),
    ("touchdown.theta0_deg=-0.0733", ["touchdown.theta0_deg = -0.0733", "radians typed into a degrees key?",
                                      "-0.0733 rad is -4.2 deg"]),
    ("sensors.theta.resolution=0.02", ["sensors.theta.resolution", "degrees meant?"]),
    ("estimator.meas_std.theta=0.1", ["estimator.meas_std.theta", "degrees meant?"]),
    ("sensors.L.noise_std=0.5", ["sensors.L.noise_std = 0.5", "500 mm", "millimetres meant?", "0.5 mm is 0.0005 m"]),
    ("estimator.meas_std.La=0.02", ["estimator.meas_std.La", "millimetres meant?"]),
    ("sim.theta_max_deg=0.785", ["sim.theta_max_deg = 0.785", "0.785 rad is 45 deg"]),
    ("touchdown.theta_max_deg=0.4", ["touchdown.theta_max_deg = 0.4", "radians typed"]),
])
def test_each_rule_names_the_key_the_value_and_the_likely_mistake(override, needles):
    got = warnings_for(override)
    assert len(got) == 1, got
    for n in needles:
        assert n in got[0], got[0]


@pytest.mark.parametrize("override", [
    "sensors.theta.noise_std=0.01",   # at the limit: a noisy but real encoder
    "sensors.theta.noise_std=0.0005",
    "sensors.L.noise_std=1e-5",
    "touchdown.theta0_deg=0",         # zero is zero in any unit
    "touchdown.theta0_deg=-0.2",      # at the limit
    "touchdown.theta0_deg=-4.2",
    "sim.theta_max_deg=10",
])
def test_plausible_values_are_quiet(override):
    assert warnings_for(override) == []


def test_every_rule_matches_a_key_of_the_schema():
    from fnmatch import fnmatchcase

    from frankctl.cli.config_cmd import schema_rows
    from frankctl.config.schema import ExperimentConfig

    keys = [r[0] for r in schema_rows(ExperimentConfig)]
    for rule in RULES:
        assert any(fnmatchcase(k, rule.pattern) for k in keys), rule.pattern


def test_simulate_warns_on_stderr_and_still_runs(tmp_path):
    from frankctl.cli.main import app

    r = CliRunner().invoke(app, ["simulate", APEX, "-q", "--no-trace", "--set", "commands.hops=1",
                                 "--set", "touchdown.theta0_deg=-0.0733", "--out", str(tmp_path / "run")])
    assert r.exit_code == 0, r.output
    line = ("warning: touchdown.theta0_deg = -0.0733: -0.0733 deg is a very small angle; radians typed into a "
            "degrees key? -0.0733 rad is -4.2 deg")
    assert line in r.output.splitlines()
    assert line in (CONFIGS.parent / "docs" / "limits.md").read_text()  # the example shown there
    assert (tmp_path / "run" / "summary.json").exists()
