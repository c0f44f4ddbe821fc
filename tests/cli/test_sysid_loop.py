"""docs/sysid.md's loop as one command sequence through the CLI: excite, fit, simulate --robot."""
import re
from pathlib import Path

import yaml
from typer.testing import CliRunner

from frankctl.cli.main import app
from tests.conftest import CONFIGS

runner = CliRunner()
DOC = Path(__file__).resolve().parents[2] / "docs" / "sysid.md"


def test_fit_then_simulate_with_the_fitted_robot(tmp_path):
    # the documented sequence uses exactly these commands (and --robot, not an edited YAML)
    block = DOC.read_text().split("```sh", 1)[1].split("```", 1)[0]
    assert re.search(r"^frankctl simulate configs/apex_height.yaml --robot results/sysid_demo_fitted.yaml", block, re.M)
    assert "sed " not in block
    log, fitted, run = tmp_path / "excite", tmp_path / "fitted.yaml", tmp_path / "run"
    r = runner.invoke(app, ["sysid", "excite", str(CONFIGS / "sysid_excite.yaml"), "--out", str(log), "--seed", "3",
                            "--set", "plant.scale.k=1.2", "--set", "plant.scale.gamma=0.85"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["sysid", "fit", str(log), "--params", str(CONFIGS / "frank.yaml"), "--fit", "k,gamma",
                            "--out", str(fitted)])
    assert r.exit_code == 0, r.output
    k_fit = yaml.safe_load(fitted.read_text())["k"]
    assert abs(k_fit / (1.2 * 2389.0) - 1) < 0.05  # the fit found the stiffer spring
    r = runner.invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--robot", str(fitted),
                            "--set", "commands.hops=2", "--out", str(run), "-q", "--no-trace"])
    assert r.exit_code == 0, r.output
    assert yaml.safe_load((run / "config.yaml").read_text())["robot"]["k"] == k_fit
