"""Sweep files: expansion, draws and validation of every point before anything runs."""
from __future__ import annotations

import pytest
import typer
from typer.testing import CliRunner

from frankctl.cli.sweep_cmd import sweep_command
from frankctl.config.load import parse_override
from frankctl.userfiles import ConfigError
from frankctl.sweep.spec import load_sweep, yaml_value

from .conftest import SMALL, write_sweep


def test_expansion_order_and_determinism(tmp_path):
    path = write_sweep(tmp_path, grid={"controller.poles.omega_n": [30.0, 40.0], "controller.poles.zeta": [0.8, 1.0, 1.2]},
                       grounds={"flat": {"kind": "flat"}, "rough": {"kind": "random", "std": 0.005}},
                       seeds={"count": 2, "start": 5})
    a, b = load_sweep(path), load_sweep(path)
    assert len(a.points) == 2 * 3 * 2 * 2
    assert a.fingerprint == b.fingerprint
    assert [p.override_strings() for p in a.points] == [p.override_strings() for p in b.points]
    assert a.columns == ["controller.poles.omega_n", "controller.poles.zeta", "ground", "seed"]
    # last axis fastest
    assert [p.values["seed"] for p in a.points[:4]] == [5, 6, 5, 6]
    assert a.points[2].values == {"controller.poles.omega_n": 30.0, "controller.poles.zeta": 0.8,
                                  "ground": "rough", "seed": 5}
    assert a.configs[2].ground.kind == "random" and a.configs[2].ground.std == 0.005
    assert a.configs[-1].controller.poles.omega_n == 40.0 and a.configs[-1].seed == 6


def test_random_draws_and_perturbations(tmp_path):
    spec = {"random": {"samples": 50, "seed": 3,
                       "perturb": {"k": 10, "m_s": {"pct": 5, "dist": "normal"}},
                       "draws": {"sensors.L.noise_std": {"uniform": [0.0, 1.0e-5]},
                                 "initial.xdot": {"normal": {"mean": 0.42, "std": 0.01, "min": 0.4}},
                                 "seed": {"integers": [0, 1000]}}},
            "set": ["commands.hops=3", "plant.scale={k: 1.02}"]}
    plan = load_sweep(write_sweep(tmp_path, **spec))
    assert len(plan.points) == 50
    ks = [c.plant.scale["k"] for c in plan.configs]
    # on top of the base config's own 1.02
    assert all(1.02 * 0.9 - 1e-9 <= k <= 1.02 * 1.1 + 1e-9 for k in ks) and len(set(ks)) == 50
    assert all(0.85 <= c.plant.scale["m_s"] <= 1.15 for c in plan.configs)
    assert all(0 <= c.sensors.L.noise_std <= 1e-5 for c in plan.configs)
    assert all(c.initial.xdot >= 0.4 for c in plan.configs)
    assert len({c.seed for c in plan.configs}) > 40
    # tiny floats survive the text form recorded in run dirs
    p = plan.points[0]
    for text in p.override_strings():
        key, value = parse_override(text)
        assert value == dict(p.overrides)[".".join(key)]

    # one stream per key: a new draw leaves the others as they were
    spec["random"]["draws"]["sensors.y.noise_std"] = {"uniform": [0.0, 1.0e-5]}
    plan2 = load_sweep(write_sweep(tmp_path, name="more.yaml", **spec))
    assert [c.plant.scale["k"] for c in plan2.configs] == ks
    assert plan2.fingerprint != plan.fingerprint


@pytest.mark.parametrize("value", [1e-05, 0.1, 3, "flat", [0.0, 0.01], {"kind": "random", "std": 2.5e-06}])
def test_yaml_value_round_trip(value):
    assert parse_override(f"a={yaml_value(value)}")[1] == value


def test_bad_axis_key_names_the_key(tmp_path):
    path = write_sweep(tmp_path, grid={"controller.poles.omgea_n": [30.0, 40.0]})
    with pytest.raises(ConfigError) as exc:
        load_sweep(path)
    text = str(exc.value)
    assert "controller.poles.omgea_n" in text and "unknown key" in text


def test_bad_axis_value_names_key_and_point(tmp_path):
    path = write_sweep(tmp_path, grid={"controller.poles.zeta": [1.0, -0.5]})
    with pytest.raises(ConfigError) as exc:
        load_sweep(path)
    text = str(exc.value)
    assert "controller.poles.zeta" in text and "point 1" in text and "-0.5" in text


@pytest.mark.parametrize("spec, needle", [
    ({"grid": {"plant.scale.d_l": [1.0, 3.0]}}, "d_l"),  # valid schema, impossible plant
    ({"gird": {"seed": [1]}}, "gird"),
    ({"random": {"samples": 3, "perturb": {"kk": 10}}}, "kk"),
    ({"random": {"samples": 3, "perturb": {"k": 10}}, "grid": {"plant.scale.k": [1.0]}}, "plant.scale.k"),
    ({"seeds": [0, 1], "grid": {"seed": [2]}}, "seed"),
    ({"grounds": {"g": {"kind": "bumpy"}}}, "ground.kind"),
    ({"base": "no_such.yaml"}, "no_such.yaml"),
])
def test_rejected_before_running(tmp_path, spec, needle):
    with pytest.raises(ConfigError) as exc:
        load_sweep(write_sweep(tmp_path, **spec))
    assert needle in str(exc.value)


def _app() -> typer.Typer:
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    app.command("sweep")(sweep_command)
    app.callback()(lambda: None)
    return app


def test_cli_bad_axis_key_exits_2_and_runs_nothing(tmp_path):
    path = write_sweep(tmp_path, grid={"controller.poles.omgea_n": [30.0]}, seeds=[0, 1])
    out = tmp_path / "sw"
    res = CliRunner().invoke(_app(), ["sweep", str(path), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 2
    assert "controller.poles.omgea_n" in res.output
    assert not out.exists()  # no sweep dir, no cluster, no point


def test_cli_dry_run(tmp_path):
    path = write_sweep(tmp_path, **SMALL)
    res = CliRunner().invoke(_app(), ["sweep", str(path), "--dry-run", "--out", str(tmp_path / "sw")])
    assert res.exit_code == 0, res.output
    assert "4 points validated" in res.output
    assert not (tmp_path / "sw").exists()


def test_cli_workers_and_scheduler_exclusive(tmp_path):
    path = write_sweep(tmp_path, **SMALL)
    res = CliRunner().invoke(_app(), ["sweep", str(path), "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"])
    assert res.exit_code == 2 and "--workers" in res.output


def test_step_length_metrics_only_for_step_length_runs(tmp_path):
    from frankctl.sweep.run import columns

    with pytest.raises(ConfigError, match="step_length"):
        load_sweep(write_sweep(tmp_path, metrics=["step_length_error_mean"]))
    plan = load_sweep(write_sweep(tmp_path, name="sl.yaml", metrics=["step_length_error_mean"],
                                  set=["kind=step_length", "touchdown.kind=raibert", "commands.step_length=[0.3]",
                                       "commands.hops=3"]))
    assert "step_length_error_mean" in columns(plan)
    assert "step_length_error_mean" not in columns(load_sweep(write_sweep(tmp_path, name="a.yaml", **SMALL)))


def test_set_overrides_every_point_and_is_recorded(tmp_path):
    from frankctl.sweep.run import sweep_meta

    plan = load_sweep(write_sweep(tmp_path, **SMALL), ["adaptation.kind=integral", "touchdown.kind=raibert"])
    assert {c.adaptation.kind for c in plan.configs} == {"integral"}
    assert {c.touchdown_law for c in plan.configs} == {"raibert"}
    assert sweep_meta(plan)["fixed_overrides"][-2:] == ["adaptation.kind=integral", "touchdown.kind=raibert"]
    # an override changes the sweep's identity, so --resume cannot mix the two
    assert plan.fingerprint != load_sweep(write_sweep(tmp_path, **SMALL)).fingerprint
    with pytest.raises(ConfigError, match="adaptation.kind"):
        load_sweep(write_sweep(tmp_path, **SMALL), ["adaptation.kind=sometimes"])


def test_robustness_sweep_draws_plant_noise_the_estimator_is_not_told():
    """Each point's sensors draw their own noise; the estimator's noise model (its Kalman gains)
    is the same datasheet figure at every point, as on a robot that knows only its datasheet."""
    from frankctl.build import estimator_gains
    from tests.conftest import CONFIGS

    plan = load_sweep(CONFIGS / "sweep_robustness.yaml")
    noise = {c.sensors.L.noise_std for c in plan.configs}
    assert len(noise) > 50
    gains = {tuple(map(tuple, estimator_gains(c))) for c in plan.configs}
    assert len(gains) == 1
