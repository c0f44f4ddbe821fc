"""The step-length experiment (paper Sec. V, Fig. 7) on the full plant."""
import csv

import numpy as np

from frankctl.experiments.simulate import run_simulation
from tests.conftest import load


def test_fig7_scenario_lands_feasible_steps_within_3x_of_measured(tmp_path):
    res = run_simulation(load("step_length.yaml"), out=tmp_path / "sl", trace=False)
    assert res.summary["status"] == "completed"
    assert res.summary["hops"] >= 30
    with open(res.run_dir / "steps.csv") as fh:
        rows = list(csv.DictReader(fh))
    for col in ("step_length_cmd", "step_length_pred", "step_length_error", "feasible", "infeasible_dist",
                "grid_ms", "refine_ms"):
        assert col in rows[0]
    feas = [s for s in res.steps if s["feasible"] == 1]
    assert len(feas) >= 0.9 * (len(res.steps) - 1)
    err = np.array([s["step_length"] - s["step_length_cmd"] for s in feas])
    np.testing.assert_allclose(err, [s["step_length_error"] for s in feas])
    # measured 0.049 mm (`frankctl simulate configs/step_length.yaml` prints it; docs/paper.md's
    # table, `make docs-tables`; 0.040 mm before adaptation.touchdown_speed was on in the config,
    # 0.056 mm before issue 23 item 13 re-measured it)
    assert np.mean(np.abs(err)) < 1.5e-4, np.mean(np.abs(err))
    # the planner's own prediction meets its target (the command, adapted by the RLS step
    # channel) wherever it was reachable: measured 1.0 um at most (this test); README says
    # "within 3 um", which this bound pins
    pred_miss = max(abs(s["step_length_pred"] - s["step_length_plan"]) for s in feas)
    assert pred_miss < 3e-6, pred_miss
    # the command changes every 3 hops
    cmds = [s["step_length_cmd"] for s in res.steps]
    assert cmds[0] == cmds[1] == cmds[2] != cmds[3]
    assert res.summary["step_length_abs_error_mean"] == np.mean(np.abs(err))


def test_infeasible_command_is_marked_not_raised():
    res = run_simulation(load("step_length.yaml", "commands.step_length=[0.22, 0.45, 0.22]", "commands.hops=9"),
                         write=False)
    assert res.summary["status"] == "completed_with_clamps"
    far = [s for s in res.steps if s["step_length_cmd"] == 0.45]
    assert all(s["clamped"] == 1 for s in far)
    assert res.summary["clamped_commands"] == sum(s["feasible"] == 0 for s in res.steps)
    assert far and all(s["feasible"] == 0 and s["infeasible_dist"] > 0.05 for s in far)
    assert all(s["step_length_pred"] < 0.4 for s in far)  # it took the nearest reachable step instead


def test_the_step_fit_on_the_touchdown_speed_is_wired(monkeypatch):
    """step_length.yaml's adaptation.touchdown_speed: the step channel is the three-term fit and
    every step it learns from comes with the leg's speed at the touch-down its plan was made at
    (a compressing leg, negative). Guards the wiring the MuJoCo figure rests on (docs/mujoco.md):
    a channel built without it, or the speed not passed, learns on the target alone."""
    import math

    from frankctl.control import adaptation

    seen = []
    orig = adaptation.RLSTouchdownChannel.record

    def spy(self, command, achieved, target, z=math.nan):
        seen.append(z)
        return orig(self, command, achieved, target, z)

    monkeypatch.setattr(adaptation.RLSTouchdownChannel, "record", spy)
    cfg = load("step_length.yaml", "commands.hops=6")
    assert cfg.adaptation.touchdown_speed
    run_simulation(cfg, write=False, keep_trace=False)
    assert len(seen) >= 3
    assert all(math.isfinite(z) and -3.0 < z < -0.5 for z in seen), seen
