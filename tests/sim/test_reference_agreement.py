"""The fast fixed-step loop against a tight-tolerance solve_ivp integration of the same closed loop."""
import numpy as np
import pytest

from frankctl.experiments.loop import NullSink, run_hops
from frankctl.build import make_sim_robot
from frankctl.experiments.simulate import warm_up
from frankctl.sim.reference import ReferenceRobot
from tests.conftest import load

# Measured (3 hops of configs/apex_height.yaml, this test with the differences printed): apex heights agree
# to 7.2e-10 m (full) and 1.4e-9 m (reduced), event times to 1.5e-9 s and 5.1e-9 s. The bounds are
# about 4-7x that, because the difference depends on the trajectory (a plant a few percent
# heavier already gives 5e-9 m); RK4 weights off by 1 % (1, 2, 1.99, 1.01) give 1.9e-6 m.
APEX_TOL_M = 1e-8
EVENT_TOL_S = 2e-8


@pytest.mark.parametrize("variant", ["full", "reduced"])
def test_fast_integrator_matches_solve_ivp_apex_within_10_nanometres(variant):
    cfg = load("apex_height.yaml", "commands.hops=3", f"controller.variant={variant}")
    warm_up(cfg)
    fast = run_hops(cfg, make_sim_robot(cfg), NullSink())
    base = make_sim_robot(cfg)
    ref_robot = ReferenceRobot(base.p, base.sc, base.sg, base.ground, base.rng, rtol=1e-10, atol=1e-12)
    ref = run_hops(cfg, ref_robot, NullSink())
    assert fast.status == ref.status == "completed"
    h_fast = np.array([s["h_apex"] for s in fast.steps])
    h_ref = np.array([s["h_apex"] for s in ref.steps])
    assert np.max(np.abs(h_fast - h_ref)) < APEX_TOL_M
    for key in ("t_td", "t_to", "t_apex"):
        dt = np.abs(np.array([s[key] for s in fast.steps]) - np.array([s[key] for s in ref.steps]))
        assert dt.max() < EVENT_TOL_S, key
