"""A report names the plant a run was judged on (docs/mujoco.md): figures of a MuJoCo run say so."""
from pathlib import Path

from frankctl.report.rundir import LoadedRun


def _run(name, config):
    return LoadedRun(path=Path("/nonexistent"), name=name, config=config, metadata={}, status={}, summary=None,
                  overrides=None, steps=None, trace=None)


def test_label_names_a_mujoco_plant_and_nothing_twice():
    assert _run("r", {"controller": {"kind": "pfl"}}).label == "r (pfl)"
    assert _run("r", {"controller": {"kind": "pfl"}, "plant": {"engine": "mujoco"}}).label == "r (pfl, MuJoCo plant)"
    assert _run("baseline", {"controller": {"kind": "baseline"}, "plant": {"engine": "frankctl"}}).label == "baseline"
    assert _run("old", {}).label == "old"  # a run directory from before plant.engine existed
