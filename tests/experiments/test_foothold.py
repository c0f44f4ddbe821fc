"""The foothold task (kind: foothold, experiments/foothold.py) on a short stepping-stone course."""
import csv
import json

import pytest
from typer.testing import CliRunner

from frankctl.cli.main import app
from tests.conftest import CONFIGS

runner = CliRunner()

# three stones 6 cm wide, 2 cm below, 2 cm above and level with the start platform
COURSE = f"""kind: foothold
robot: {CONFIGS / 'frank.yaml'}
touchdown: {{theta0_deg: -3.0, K: 0.3, xdot_r: 0.4}}
initial: {{y_apex: 0.62, xdot: 0.4}}
commands: {{}}
terrain:
  kind: stones
  stones: [[-1000, 0.15, 0.0], [0.30, 0.36, -0.02], [0.52, 0.58, 0.02], [0.74, 0.80, 0.0]]
"""


def _run(tmp_path, view):
    cfg = tmp_path / "course.yaml"
    cfg.write_text(COURSE)
    out = tmp_path / view
    r = runner.invoke(app, ["simulate", str(cfg), "--no-trace", "-q", "--out", str(out),
                            "--set", f"planner.terrain={view}"])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(open(out / "steps.csv")))
    return json.loads((out / "summary.json").read_text()), rows[1:]  # foothold 0 is the release's


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("foothold")
    return {v: _run(tmp, v) for v in ("sighted", "blind")}


def test_every_stone_is_a_foothold_and_the_sighted_planner_hits_each_centre(runs):
    summary, rows = runs["sighted"]
    assert summary["status"] == "completed" and summary["success"] == 1
    assert [float(r["foothold_x"]) for r in rows] == pytest.approx([0.33, 0.55, 0.77])
    # docs/terrain.md: at most 0.16 mm off the stone's centre (measured)
    assert summary["foothold_abs_error_max"] < 0.5e-3
    assert all(r["on_stone"] == "1" for r in rows)


def test_the_blind_planner_misses_by_the_unseen_height_change(runs):
    # blind plans each flight down to the ground it stands on: +-2 cm of height moves the foot
    # 5-8 mm (docs/terrain.md), still on the 6 cm stones
    summary, rows = runs["blind"]
    assert summary["success"] == 1
    assert 3e-3 < summary["foothold_abs_error_max"] < 24e-3


@pytest.mark.parametrize("view, rise, max_error_m", [
    # docs/terrain.md: measured 0.15 / 5.9 mm (2 cm treads up), 0.18 / 25.2 mm (5 cm up),
    # 0.11 / 12.8 mm (5 cm down)
    ("sighted", 0.02, 0.15e-3), ("blind", 0.02, 5.9e-3), ("sighted", 0.05, 0.18e-3), ("blind", 0.05, 25.2e-3),
    ("sighted", -0.05, 0.11e-3), ("blind", -0.05, 12.8e-3),
])
def test_stairs(tmp_path, view, rise, max_error_m):
    out = tmp_path / "run"
    r = runner.invoke(app, ["simulate", str(CONFIGS / "stairs.yaml"), "--no-trace", "-q", "--out", str(out),
                            "--set", f"planner.terrain={view}", "--set", f"terrain.height={rise}"])
    assert r.exit_code == 0, r.output
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] == 1 and s["footholds_hit"] == 10
    assert max_error_m / 3 < s["foothold_abs_error_max"] < 3 * max_error_m


def _course(tmp_path, seed, horizon, trace=False):
    out = tmp_path / f"s{seed}_h{horizon}"
    r = runner.invoke(app, ["simulate", str(CONFIGS / "stepping_stones.yaml"), "-q", "--out", str(out),
                            "--seed", str(seed), "--set", f"planner.horizon={horizon}"]
                      + ([] if trace else ["--no-trace"]))
    assert r.exit_code == 0, r.output
    return json.loads((out / "summary.json").read_text()), out


@pytest.mark.slow
@pytest.mark.parametrize("seed, mean_error_m", [(0, 0.84e-3), (10, 1.59e-3)])
def test_the_look_ahead_crosses_seeded_courses_the_paper_s_rule_falls_on(tmp_path, seed, mean_error_m):
    # docs/terrain.md (sh benchmarks/foothold_courses.sh): horizon 2 every foot on its stone,
    # mean |error| 0.84 mm (seed 0) and 1.59 mm (seed 10); horizon 1 falls on both (seed 0 at hop 2:
    # from the apex the paper's point leaves, the next 0.116 m step is out of reach)
    s, _ = _course(tmp_path, seed, 2)
    assert s["success"] == 1 and s["footholds_missed"] == 0 and s["footholds_hit"] >= 18
    assert s["foothold_abs_error_mean"] < 3 * mean_error_m
    if seed == 0:
        s1, _ = _course(tmp_path, seed, 1)
        assert s1["status"] == "fell" and s1["footholds_hit"] == 1


@pytest.mark.slow
def test_on_rough_ground_sighting_it_is_what_keeps_the_robot_up(tmp_path):
    # docs/terrain.md (benchmarks/roughness_sweep.py): seed 0 at +-15 % of L0, sighted horizon 2
    # every foot on its tread; blind horizon 1 (the paper's planner) strikes a riser at hop 4
    def run(view, horizon):
        out = tmp_path / f"{view}_{horizon}"
        r = runner.invoke(app, ["simulate", str(CONFIGS / "rough_ground.yaml"), "--no-trace", "-q", "--out", str(out),
                                "--set", "terrain.height=0.15", "--set", f"planner.terrain={view}",
                                "--set", f"planner.horizon={horizon}"])
        assert r.exit_code == 0, r.output
        return json.loads((out / "summary.json").read_text())

    sighted = run("sighted", 2)
    assert sighted["success"] == 1 and sighted["footholds_hit"] == 10
    blind = run("blind", 1)
    assert blind["status"] == "fell" and "side of a stone" in blind["reason"] and blind["footholds_hit"] == 3
