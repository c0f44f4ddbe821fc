"""Robot files that swap, `config show|keys`, did-you-mean and the help text, through the CLI."""
import re
import shutil

import pytest
import yaml
from typer.testing import CliRunner

from frankctl.cli.main import app
from tests.conftest import CONFIGS

runner = CliRunner()
APEX = str(CONFIGS / "apex_height.yaml")


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def one_error_line(r, *needles):
    """Exit 2, no traceback, and one error line holding every needle."""
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    lines = [ln for ln in r.output.splitlines() if "error" in ln]
    assert len(lines) == 1, r.output
    for n in needles:
        assert n in lines[0], r.output
    return lines[0]


@pytest.fixture()
def stiff_robot(tmp_path):
    data = yaml.safe_load((CONFIGS / "frank.yaml").read_text())
    data["k"] = 2600.0
    path = tmp_path / "stiff.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def shown(*args) -> dict:
    r = invoke("config", "show", *args)
    assert r.exit_code == 0, r.output
    return yaml.safe_load(r.output)


def test_config_show_is_the_resolved_config_with_overrides():
    cfg = shown(APEX, "--set", "controller.poles.zeta=0.9", "--seed", "5")
    assert cfg["controller"]["poles"]["zeta"] == 0.9
    assert cfg["seed"] == 5
    assert cfg["robot"]["k"] == yaml.safe_load((CONFIGS / "frank.yaml").read_text())["k"]
    assert cfg["estimator"]["kind"] == "kalman"  # defaults made explicit


def test_robot_option_and_set_robot_path_swap_the_robot(stiff_robot):
    assert shown(APEX, "--robot", stiff_robot)["robot"]["k"] == 2600.0
    assert shown(APEX, "--set", f"robot={stiff_robot}")["robot"]["k"] == 2600.0
    # the file is read first, --set robot.KEY applies on top in either order
    for args in (["--robot", stiff_robot, "--set", "robot.gamma=60"], ["--set", "robot.gamma=60", "--robot", stiff_robot]):
        cfg = shown(APEX, *args)
        assert (cfg["robot"]["k"], cfg["robot"]["gamma"]) == (2600.0, 60.0)


def test_a_copied_config_falls_back_to_the_shipped_robot_file_with_a_note(tmp_path):
    copy = tmp_path / "my_apex.yaml"
    shutil.copy(APEX, copy)
    r = invoke("config", "show", copy)
    assert r.exit_code == 0, r.output
    assert re.search(r"note: robot file frank.yaml is not next to .*my_apex.yaml; using the shipped .*configs/frank.yaml",
                     r.output.replace("\n", " ")), r.output
    # a name that is not shipped either is an error with the hint
    copy.write_text(copy.read_text().replace("robot: frank.yaml", "robot: mine.yaml"))
    one_error_line(invoke("simulate", copy, "-q"), "mine.yaml", "relative to that config's folder", "--robot FILE")


def test_missing_robot_file_on_the_command_line_is_one_line(tmp_path):
    one_error_line(invoke("simulate", APEX, "--robot", tmp_path / "gone.yaml", "-q"), "gone.yaml", "not found")
    bad = tmp_path / "bad.yaml"
    bad.write_text("k: 2600\nspring: 3\n")
    one_error_line(invoke("simulate", APEX, "--robot", bad, "-q"), "robot.spring", "unknown key")


def test_simulate_with_robot_runs_that_robot(tmp_path, stiff_robot):
    out = tmp_path / "run"
    r = invoke("simulate", APEX, "--robot", stiff_robot, "--set", "commands.hops=2", "--out", out, "-q", "--no-trace")
    assert r.exit_code == 0, r.output
    assert yaml.safe_load((out / "config.yaml").read_text())["robot"]["k"] == 2600.0
    assert "--robot" in (out / "metadata.json").read_text()


def test_sweep_takes_robot_and_set(stiff_robot, tmp_path):
    r = invoke("sweep", CONFIGS / "sweep_gains.yaml", "--dry-run", "--robot", stiff_robot,
               "--set", "commands.hops=2")
    assert r.exit_code == 0, r.output
    one_error_line(invoke("sweep", CONFIGS / "sweep_gains.yaml", "--dry-run", "--set", "controler.kind=pfl"),
                   "controler", "did you mean 'controller'?")


@pytest.mark.parametrize("where", ["yaml", "set"])
def test_did_you_mean_for_a_mistyped_key(tmp_path, where):
    if where == "yaml":
        cfg = tmp_path / "typo.yaml"
        cfg.write_text((CONFIGS / "apex_height.yaml").read_text().replace("controller:", "controler:")
                       .replace("robot: frank.yaml", f"robot: {CONFIGS / 'frank.yaml'}"))
        r = invoke("simulate", cfg, "-q")
    else:
        r = invoke("simulate", APEX, "--set", "controller.polse.zeta=1", "-q")
    line = one_error_line(r, "unknown key")
    assert ("did you mean 'controller'?" if where == "yaml" else "controller.polse") in line
    if where == "set":
        assert "did you mean 'poles'?" in line


def test_config_keys_lists_the_schema_with_units_and_defaults():
    r = invoke("config", "keys")
    assert r.exit_code == 0, r.output
    rows = {ln.split()[0]: ln.split() for ln in r.output.splitlines()[1:]}
    assert rows["controller.poles.omega_n"][1:4] == ["float", "rad/s", "40.0"]
    assert rows["robot.k"][1:4] == ["float", "N/m", "2389.0"]
    assert rows["controller.kind"][1:3] == ["pfl|baseline", "'pfl'"]
    from frankctl.config.load import known_keys
    from frankctl.config.schema import ExperimentConfig

    assert {k.split(".")[0] for k in rows} == set(known_keys(ExperimentConfig, ()))
    one_error_line(invoke("config", "keys", "nosuchkey"), "nosuchkey")


def test_every_key_says_what_it_means_and_config_keys_searches_it():
    from frankctl.cli.config_cmd import schema_rows
    from frankctl.config.schema import ExperimentConfig

    rows = list(schema_rows(ExperimentConfig))
    assert not [r[0] for r in rows if not r[4]], "keys without a description"
    numeric = ("float", "int", "float | None", "int | None")
    assert not [r[0] for r in rows if r[1] in numeric and not r[2]], "numbers without a unit ([-] if none)"
    # the meaning is searched, not only the name (issue 26: "no config key contains 'spring'")
    r = invoke("config", "keys", "spring")
    keys = [ln.split()[0] for ln in r.output.splitlines()[1:]]
    assert r.exit_code == 0 and {"robot.k", "robot.k_p", "robot.c_main"} <= set(keys), r.output
    r = invoke("config", "keys", "plant only")
    assert [ln.split()[0] for ln in r.output.splitlines()[1:]] == ["plant.scale"], r.output


def test_version_and_help_text():
    from importlib.metadata import version

    r = invoke("--version")
    assert r.exit_code == 0 and r.output.strip() == f"frankctl {version('frankctl')}"
    for cmd in (["simulate"], ["sweep"], ["run-hardware"], ["sysid", "excite"], ["sysid", "fit"], ["config", "show"]):
        text = invoke(*cmd, "--help").output
        assert "<bool>" not in text, cmd
        assert not re.search(r"\{\w+\}", text), (cmd, text)  # no template-like {config} in usage
    assert "--robot" in invoke("simulate", "--help").output
    assert "--set" in invoke("sweep", "--help").output


def test_a_cold_compile_cache_is_announced_once(monkeypatch, tmp_path):
    import frankctl.experiments.simulate as sim

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    assert sim.compile_cache_cold()
    monkeypatch.setattr(sim, "_WARM", False)
    r = invoke("simulate", APEX, "--set", "commands.hops=1", "--out", tmp_path / "run", "-q", "--no-trace")
    assert r.exit_code == 0, r.output
    assert r.output.count(sim.COMPILE_NOTE) == 1
    # a warm cache (the one this process uses) says nothing
    monkeypatch.undo()
    import os

    assert not sim.compile_cache_cold(), os.environ.get("NUMBA_CACHE_DIR")
    r = invoke("simulate", APEX, "--set", "commands.hops=1", "--out", tmp_path / "run2", "-q", "--no-trace")
    assert "compiling" not in r.output


def test_readme_robot_versus_plant_recipe():
    # README "My robot differs from my model": robot.* moves model and plant, plant.scale the plant only
    from frankctl.config.load import load_experiment

    c, _ = load_experiment(APEX, ["plant.scale={k: 1.1}"])
    assert c.robot.k == 2389.0 and round(c.plant_params().k) == 2628
    c, _ = load_experiment(APEX, ["robot.k=2600"])
    assert c.robot.k == c.plant_params().k == 2600.0


def test_a_missing_config_gets_a_did_you_mean():
    typo = str(CONFIGS / "apex_heigt.yaml")
    one_error_line(invoke("simulate", typo, "-q"), "config file not found; did you mean",
                   str(CONFIGS / "apex_height.yaml"))
    r = invoke("simulate", str(CONFIGS / "zzzz_nothing.yaml"), "-q")
    assert "did you mean" not in r.output

