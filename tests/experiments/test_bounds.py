"""End-to-end figures on the shipped configs, bounded at about three times what was measured.

The bounds are tight on purpose: each of the plausible bugs of tools/mutants.py (reduced PFL in
place of the full one, the reference's 4th-derivative feed-forward dropped, an impact placed at
the sample time in the estimator, ...) moves one of these figures by 3-80x, so each fails here.

Re-measure after changing a default (the configs run with OVERRIDES so that a new default of,
say, the touch-down law does not silently change what these tests measure; add the new key to
OVERRIDES to keep the old behaviour under test, or re-measure and update MEASURED):

    frankctl simulate configs/apex_height.yaml --no-trace --set <each of OVERRIDES>
    frankctl simulate configs/apex_height.yaml --no-trace --set controller.variant=reduced
    frankctl simulate configs/apex_height.yaml --no-trace --set planner.energy=symmetry
    frankctl simulate configs/step_length.yaml --no-trace --set <each of OVERRIDES>

and read summary.json (apex_error_pct_mean/max, L_rms_mm_mean, step_length_error_mean,
step_length_abs_error_max). Measured on 2026-12-16, commit 67e7c53.
"""
import pytest

from frankctl.experiments.simulate import run_simulation
from tests.conftest import load

# The settings these figures depend on, spelled out rather than taken from the defaults.
# The improvements of docs/robustness.md (model touch-down law, adaptation) are off here: they
# are bounded in test_robustness.py, and the mutants of tools/mutants.py are judged on the
# planner without them, where a bug cannot be learnt away.
OVERRIDES = ["controller.variant=full", "controller.feedforward=true", "planner.energy=model_exact",
             "planner.replan_at_touchdown=true", "estimator.kind=alpha_beta", "estimator.alpha=1.0",
             "estimator.beta=1.0", "sim.substeps=2", "touchdown.kind=raibert", "adaptation.kind=none"]

MEASURED = {
    # configs/apex_height.yaml, 32 hops
    "apex_error_pct_mean": 0.0560,
    "apex_error_pct_max": 0.0984,
    "L_rms_mm_mean": 0.0171,
    # ... with controller.variant=reduced
    "reduced_L_rms_mm_mean": 0.19,
    # ... with planner.energy=symmetry
    "symmetry_apex_error_pct_mean": 1.16,
    # configs/step_length.yaml, 33 hops
    "step_length_error_mean_mm": 0.057,    # signed: achieved minus commanded
    "step_length_abs_error_max_mm": 0.133,
    "step_L_rms_mm_mean": 0.0220,
}
FACTOR = 3.0


def bound(key: str) -> float:
    return FACTOR * MEASURED[key]


@pytest.fixture(scope="module")
def apex():
    res = run_simulation(load("apex_height.yaml", *OVERRIDES), write=False)
    assert res.summary["status"] == "completed" and res.summary["hops"] == 32
    return res.summary


@pytest.fixture(scope="module")
def step():
    res = run_simulation(load("step_length.yaml", *OVERRIDES), write=False)
    assert res.summary["status"] == "completed" and res.summary["hops"] == 33
    return res


def test_apex_error_within_three_times_measured(apex):
    assert apex["apex_error_pct_mean"] < bound("apex_error_pct_mean")
    assert apex["apex_error_pct_max"] < bound("apex_error_pct_max")


def test_leg_length_tracking_within_three_times_measured(apex):
    assert apex["L_rms_mm_mean"] < bound("L_rms_mm_mean")


def test_full_pfl_tracks_an_order_of_magnitude_better_than_reduced(apex):
    # The reduced PFL leaves out the theta terms of eps, so it tracks about 11x worse; a full PFL
    # that is quietly the reduced one (or vice versa) has a ratio near 1.
    red = run_simulation(load("apex_height.yaml", *OVERRIDES, "controller.variant=reduced"), write=False).summary
    assert red["status"] == "completed"
    assert red["L_rms_mm_mean"] > 4.0 * apex["L_rms_mm_mean"]
    assert red["L_rms_mm_mean"] < bound("reduced_L_rms_mm_mean")


def test_symmetry_planner_apex_error_within_three_times_measured():
    s = run_simulation(load("apex_height.yaml", *OVERRIDES, "planner.energy=symmetry"), write=False).summary
    assert s["status"] == "completed"
    assert s["apex_error_pct_mean"] < bound("symmetry_apex_error_pct_mean")


def test_step_length_bias_is_pinned(step):
    # An estimator that places the touch-down at the sample time instead of where the predicted
    # motion crosses the guard starts stance up to a tick late: +1.4 mm of step-length bias.
    s = step.summary
    feas = [r for r in step.steps if r["feasible"] == 1]
    assert len(feas) == len(step.steps) - 1  # the last step has no next foothold
    assert abs(1e3 * s["step_length_error_mean"]) < bound("step_length_error_mean_mm")
    assert 1e3 * s["step_length_abs_error_max"] < bound("step_length_abs_error_max_mm")
    assert s["L_rms_mm_mean"] < bound("step_L_rms_mm_mean")
