"""The apex-height experiment end to end on the shipped configs: tracking, apex error, determinism."""
import csv
import json

import numpy as np
import pytest

from frankctl.experiments.simulate import run_simulation
from tests.conftest import load


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "nominal"
    return run_simulation(load("apex_height.yaml"), out=out)


def _read_csv(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return rows


def test_nominal_run_completes_every_hop_and_writes_the_run_dir(nominal):
    d = nominal.run_dir
    assert nominal.summary["status"] == "completed"
    assert nominal.summary["hops"] == 32
    for name in ("config.yaml", "overrides.yaml", "metadata.json", "status.json", "steps.csv", "trace.csv",
                 "summary.json"):
        assert (d / name).stat().st_size > 0, name
    meta = json.loads((d / "metadata.json").read_text())
    for key in ("seed", "command", "frankctl_version", "git_commit", "git_dirty", "git_untracked"):
        assert key in meta
    assert json.loads((d / "status.json").read_text())["status"] == "completed"
    steps = _read_csv(d / "steps.csv")
    assert len(steps) == 32
    for col in ("step", "h_cmd", "h_apex", "apex_error_pct", "theta_td", "xdot_apex", "foot_x", "step_length",
                "ld_to_des", "ld_to_actual", "u_peak", "plan_ms"):
        assert col in steps[0]


def test_pfl_tracks_leg_length_within_3x_of_its_measured_rms(nominal):
    tr = np.genfromtxt(nominal.run_dir / "trace.csv", delimiter=",", names=True)
    stance = tr[tr["phase"] == 1]
    assert len(stance) > 32 * 150
    rms_mm = 1e3 * np.sqrt(np.mean((stance["L"] - stance["L_ref"]) ** 2))
    # measured 0.0197 mm (this test, `pytest tests/experiments/test_apex_height.py`, issue 23)
    assert rms_mm < 0.06, rms_mm
    # currents stay within u_max always
    assert np.max(np.abs(tr["u_leg"])) <= 15.0 + 1e-12
    assert np.max(np.abs(tr["u_hip"])) <= 15.0 + 1e-12


def test_model_exact_mean_apex_error_within_3x_of_measured(nominal):
    err = np.array([s["apex_error_pct"] for s in nominal.steps])
    # measured 0.0188 % (this test; `frankctl simulate configs/apex_height.yaml` prints it too)
    assert err.mean() < 0.06, err.mean()
    # recomputed from the definition, not trusted from the row
    for s in nominal.steps:
        want = 100 * abs(s["h_apex"] - s["h_cmd"]) / (s["h_cmd"] - 0.543 - s["ground_y"])
        assert s["apex_error_pct"] == pytest.approx(want)


def test_symmetry_option_runs_and_is_worse_than_model_exact(nominal):
    sym = run_simulation(load("apex_height.yaml", "planner.energy=symmetry"), write=False)
    assert sym.summary["status"] == "completed"
    assert sym.summary["apex_error_pct_mean"] > nominal.summary["apex_error_pct_mean"]
    # measured 0.59 % (`frankctl simulate configs/apex_height.yaml --set planner.energy=symmetry`)
    assert sym.summary["apex_error_pct_mean"] < 1.8, sym.summary["apex_error_pct_mean"]


def _without_ms(path):
    rows = _read_csv(path)
    return [{k: v for k, v in r.items() if not k.endswith("_ms")} for r in rows]


def test_same_config_and_seed_give_identical_steps(tmp_path):
    cfg = load("apex_height_realistic.yaml", "commands.hops=6")
    a = run_simulation(cfg, out=tmp_path / "a", trace=False)
    b = run_simulation(cfg, out=tmp_path / "b", trace=False)
    assert _without_ms(a.run_dir / "steps.csv") == _without_ms(b.run_dir / "steps.csv")
    c = run_simulation(load("apex_height_realistic.yaml", "commands.hops=6", "seed=2"), write=False)
    assert [s["h_apex"] for s in c.steps] != [s["h_apex"] for s in a.steps]


def test_realistic_config_hops_on_uneven_ground_with_noise():
    res = run_simulation(load("apex_height_realistic.yaml", "commands.hops=16"), write=False)
    assert res.summary["status"] == "completed"
    ground = np.array([s["ground_y"] for s in res.steps])
    assert ground.std() > 0.003  # the ground really is uneven
    # measured 0.72 % (`frankctl simulate configs/apex_height_realistic.yaml --set commands.hops=16`)
    assert res.summary["apex_error_pct_mean"] < 2.2, res.summary["apex_error_pct_mean"]


def test_a_fall_is_a_result_not_a_crash(tmp_path):
    # an absurd touch-down gain makes the forward speed diverge until the leg angle leaves its range
    res = run_simulation(load("apex_height.yaml", "touchdown.kind=raibert", "touchdown.K=-2.0", "touchdown.theta_max_deg=60",
                              "touchdown.theta_min_deg=-60"), out=tmp_path / "fall", trace=False)
    assert res.summary["status"] == "fell"
    assert res.summary["reason"]
    status = json.loads((res.run_dir / "status.json").read_text())
    assert status["status"] == "fell" and status["hops"] == len(_read_csv(res.run_dir / "steps.csv"))


def test_interrupted_run_keeps_its_rows(tmp_path):
    def stop_after_three(i, row):
        if i == 2:
            raise KeyboardInterrupt
    res = run_simulation(load("apex_height.yaml"), out=tmp_path / "int", on_hop=stop_after_three)
    assert res.summary["status"] == "interrupted"
    assert len(_read_csv(res.run_dir / "steps.csv")) == 3
    assert json.loads((res.run_dir / "status.json").read_text())["status"] == "interrupted"
    tr = np.genfromtxt(res.run_dir / "trace.csv", delimiter=",", names=True)
    assert tr["t"][-1] > res.steps[-1]["t_apex"] - 2e-3
