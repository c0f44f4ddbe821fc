"""The Fig. 2 baseline: same experiment as apex_height.yaml, only the controller differs."""
import yaml

from frankctl.config.load import dump_config
from frankctl.experiments.simulate import run_simulation
from tests.conftest import load


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_baseline_config_matches_pfl_config_but_for_the_controller():
    a = _flat(yaml.safe_load(dump_config(load("apex_height.yaml"))))
    b = _flat(yaml.safe_load(dump_config(load("apex_height_baseline.yaml"))))
    differing = {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)}
    # the baseline has no stance model for the model-based touch-down law or the adaptation, and
    # no planned thrust for the settled-foot re-plan to re-solve
    assert differing == {"controller.kind", "touchdown.kind", "adaptation.kind", "adaptation.touchdown_speed",
                         "planner.replan_settled_s"}


def test_baseline_hops_but_tracks_step_to_step_commands_far_worse_than_pfl():
    base = run_simulation(load("apex_height_baseline.yaml", "commands.hops=16"), write=False)
    pfl = run_simulation(load("apex_height.yaml", "commands.hops=16"), write=False)
    assert base.summary["status"] == "completed"
    assert base.summary["apex_error_pct_mean"] > 5.0
    assert base.summary["apex_error_pct_mean"] > 20 * pfl.summary["apex_error_pct_mean"]
    # and its integral action does its job on a constant command
    const = run_simulation(load("apex_height_baseline.yaml", "commands.h_apex=[0.63]", "commands.hops=30"),
                           write=False)
    assert const.steps[-1]["apex_error_pct"] < 3.0
