"""The controller side of a simulated run (estimator, planners, baseline tuner) reads the robot
only through its sensor samples: poisoning every plant-only value it could reach leaves the run
unchanged.

Poisoned: the plant's initial state once the plant has it (the estimator used to start from it),
and every value of the hop rows handed to the planners' ``on_apex`` (steps.csv's h_apex is the
plant's truth; the baseline used to learn from it).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from frankctl.experiments.loop import Controller, NullSink, run_hops
from frankctl.build import make_sim_robot
from frankctl.sim.robot import SimRobot
from tests.conftest import load

CASES = [("apex_height_baseline.yaml", "commands.hops=8"), ("apex_height_realistic.yaml", "commands.hops=6"),
         ("step_length.yaml", "commands.hops=5")]


def _run(cfg):
    res = run_hops(cfg, make_sim_robot(cfg), NullSink())
    assert res.status.startswith("completed"), res.reason
    return res.steps


@pytest.mark.parametrize("name, hops", CASES)
def test_the_controller_never_reads_the_plant(name, hops, monkeypatch):
    cfg = load(name, hops)
    clean = _run(cfg)

    reset, on_apex = SimRobot.reset, Controller.on_apex

    def poisoned_reset(self, Xf0, t0=0.0):
        reset(self, Xf0, t0)
        Xf0[:] = np.nan  # the plant has its copy; anyone else reading this array reads NaN

    def poisoned_on_apex(self, hop, row, plan):
        on_apex(self, hop, {k: (v if k == "step" else math.nan) for k, v in row.items()}, plan)

    monkeypatch.setattr(SimRobot, "reset", poisoned_reset)
    monkeypatch.setattr(Controller, "on_apex", poisoned_on_apex)
    poisoned = _run(cfg)
    assert len(poisoned) == len(clean)
    for a, b in zip(clean, poisoned):
        for k in ("h_apex", "xdot_apex", "theta_td", "foot_x", "u_peak"):
            assert math.isfinite(b[k]) and b[k] == a[k], (b["step"], k, a[k], b[k])
