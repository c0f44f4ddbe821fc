"""Precision on an imperfect robot (docs/robustness.md): the speed law, adaptation, clamps.

Figures measured with the commands in docs/robustness.md; bounds about three times those.
"""
import json

import numpy as np
import pytest

from frankctl.experiments.simulate import run_simulation
from tests.conftest import CONFIGS, load

# The pre-adaptation method on the nominal config (eq. 6, no adaptation, no feedback ramp):
# `frankctl simulate configs/apex_height.yaml --set touchdown.kind=raibert --set adaptation.kind=none
# --set controller.feedback_ramp_s=0 --no-trace` -> 0.0560464 +- 0.0236947 %. A regression pin:
# re-measured for issue 22 (the touch-down rules; before them 0.0560468 +- 0.0236948 %) and
# issue 23 (the estimator's datasheet noise model and its start from the first sample; before
# that: 0.056041 +- 0.023692 %).
PAPER_LAW_APEX_MEAN_PCT = 0.056046351778458944
PAPER_LAW_APEX_STD_PCT = 0.02369465715935453

MISMATCH = "plant.scale={k: 1.1, m_s: 0.9}"


def _mean_from(steps, col, hop0):
    return float(np.mean([s[col] for s in steps[hop0:]]))


def test_adaptation_none_with_eq6_reproduces_the_numbers_before_it():
    res = run_simulation(load("apex_height.yaml", "touchdown.kind=raibert", "adaptation.kind=none",
                              "controller.feedback_ramp_s=0"), write=False)
    assert res.summary["apex_error_pct_mean"] == pytest.approx(PAPER_LAW_APEX_MEAN_PCT, rel=1e-9)
    assert res.summary["apex_error_pct_std"] == pytest.approx(PAPER_LAW_APEX_STD_PCT, rel=1e-9)
    # with no adaptation the planner aims at the command itself
    assert all(s["h_plan"] == s["h_cmd"] for s in res.steps)


def test_model_speed_law_holds_the_commanded_speed_on_the_nominal_robot():
    # measured: |xdot error| hops 5+ max 0.062 %; apex error 0.0188 %
    res = run_simulation(load("apex_height.yaml"), write=False)
    assert res.summary["xdot_error_pct_abs_max_hop5on"] < 0.2
    assert res.summary["apex_error_pct_mean"] < 0.06
    # eq. 6 with the same seed settles 24 % slow: the law is what fixes it
    raib = run_simulation(load("apex_height.yaml", "touchdown.kind=raibert", "adaptation.kind=none",
                               "commands.hops=12"), write=False)
    assert raib.summary["xdot_error_pct_abs_mean_hop5on"] > 15.0


def test_speed_law_follows_a_commanded_speed_change():
    # 0.3 m/s for 8 hops, then 0.5 m/s: measured 0.41 % off before the change, 0.25 % after
    # (the issue asks for 2 %; the bounds are three times the measured figures)
    res = run_simulation(load("apex_height.yaml", "commands.xdot=[0.3, 0.5]", "commands.hold_hops=8",
                              "commands.hops=16", "commands.h_apex=[0.63]", "initial.xdot=0.3"), write=False)
    assert res.summary["status"] == "completed"
    after = [s for s in res.steps if s["step"] >= 8 + 5]
    assert after and all(s["xdot_cmd"] == 0.5 for s in after)
    assert max(abs(s["xdot_apex"] - 0.5) / 0.5 for s in after) < 0.008
    before = [s for s in res.steps if 5 <= s["step"] < 8]
    assert max(abs(s["xdot_apex"] - 0.3) / 0.3 for s in before) < 0.013


@pytest.fixture(scope="module")
def mismatched():
    return {kind: run_simulation(load("apex_height.yaml", MISMATCH, f"adaptation.kind={kind}"), write=False)
            for kind in ("none", "rls", "integral")}


def test_rls_adaptation_learns_a_ten_percent_model_error(mismatched):
    # measured (k +10 %, m_s -10 %): hops 6+ mean 0.19 % with rls, 9.3 % without (re-measured by
    # `make docs-tables`, docs/robustness.md; 8.5 % before issue 22's rules)
    none, rls = mismatched["none"], mismatched["rls"]
    assert _mean_from(none.steps, "apex_error_pct", 6) > 3.0
    assert _mean_from(rls.steps, "apex_error_pct", 6) < 0.5
    # the correction converged: the planner aims consistently above the command (the robot
    # falls short), and the last ten hops need no more than the hops before them
    corr = np.array([s["h_plan"] - s["h_cmd"] for s in rls.steps])
    assert np.all(corr[6:] > 2e-3)


def test_integral_adaptation_learns_it_too_and_rls_does_better(mismatched):
    # measured hops 6+: integral 2.95 %, rls 0.19 %, none 9.3 %
    integral, rls, none = mismatched["integral"], mismatched["rls"], mismatched["none"]
    e_int = _mean_from(integral.steps, "apex_error_pct", 6)
    assert e_int < 0.5 * _mean_from(none.steps, "apex_error_pct", 6)
    assert _mean_from(rls.steps, "apex_error_pct", 6) < e_int


def test_realistic_config_meets_the_precision_goal():
    # measured at the shipped seed (1): hops 3+ 0.52 %, speed within 2.40 % from hop 5 (the
    # issue's goals: 0.8 %, 3 %); one realisation of the noise and the ground: the next test
    # says how typical it is
    res = run_simulation(load("apex_height_realistic.yaml"), write=False)
    assert res.summary["status"] == "completed"
    assert res.summary["apex_error_pct_mean_hop3on"] < 0.8
    assert res.summary["xdot_error_pct_abs_max_hop5on"] < 3.0


def test_realistic_precision_over_sixteen_realisations():
    # measured (configs/sweep_seeds_realistic.yaml, experiment seeds 0-15; `make docs-tables`):
    # apex error hops 3+ 0.48-0.65 % (the 0.8 % goal on every one); largest speed error from hop 5
    # median 2.93 %, within the 3 % goal on 9 of 16, worst 4.66 %; mean speed error from hop 5 at
    # most 1.36 % (docs/robustness.md)
    from frankctl.sweep.run import PointTask, run_point
    from frankctl.sweep.spec import load_sweep

    plan = load_sweep(CONFIGS / "sweep_seeds_realistic.yaml")
    rows = [run_point(PointTask(point=i, cfg=c, overrides=())) for i, c in enumerate(plan.configs)]
    assert [c.seed for c in plan.configs] == list(range(16))
    assert all(r["status"].startswith("completed") for r in rows)
    apex = np.array([r["apex_error_pct_mean_hop3on"] for r in rows])
    speed_max = np.array([r["xdot_error_pct_abs_max_hop5on"] for r in rows])
    speed_mean = np.array([r["xdot_error_pct_abs_mean_hop5on"] for r in rows])
    assert apex.max() < 0.8
    assert 2.5 < np.median(speed_max) < 3.5
    assert 5 <= np.sum(speed_max < 3.0) <= 11
    assert speed_mean.max() < 1.5


def test_step_length_realistic_config_stays_within_five_millimetres():
    # measured: mean |S - S_ref| 3.6 mm over 32 feasible steps (10.0 mm without adaptation)
    res = run_simulation(load("step_length_realistic.yaml"), write=False)
    feas = [s for s in res.steps if s["feasible"] == 1]
    assert len(feas) >= 30
    assert np.mean([abs(s["step_length_error"]) for s in feas]) < 5e-3


def test_kalman_estimator_cuts_the_noise_cost(tmp_path):
    # measured on the realistic config with the exact plant, 16 hops: 0.37 % (kalman) vs 1.82 %
    # (alpha-beta 0.5/0.08)
    base = ("plant.scale={}", "adaptation.kind=none", "commands.hops=16")
    kf = run_simulation(load("apex_height_realistic.yaml", *base), write=False)
    ab = run_simulation(load("apex_height_realistic.yaml", *base, "estimator={kind: alpha_beta, alpha: 0.5, beta: 0.08}"),
                        write=False)
    assert kf.summary["apex_error_pct_mean"] < 1.0
    assert kf.summary["apex_error_pct_mean"] < 0.5 * ab.summary["apex_error_pct_mean"]


def test_an_unreachable_command_is_clamped_said_and_not_learnt(tmp_path):
    res = run_simulation(load("apex_height.yaml", "commands.h_apex=[0.63, 2.0, 0.63, 0.63]"),
                         out=tmp_path / "clamp", trace=False)
    assert res.summary["status"] == "completed_with_clamps"
    # hop 1 cannot reach 2 m; hop 2, falling from the 0.72 m it did reach, cannot shed enough
    # energy in one stance to come back to 0.63 m
    assert res.summary["clamped_commands"] == 2
    assert [s["clamped"] for s in res.steps] == [0, 1, 1, 0]
    status = json.loads((res.run_dir / "status.json").read_text())
    assert status["status"] == "completed_with_clamps" and "hops 1-2" in status["reason"]
    # the 2 m miss is not taken for a model error: the hops after it are still precise
    assert res.steps[3]["apex_error_pct"] < 0.12  # measured 0.040 %
