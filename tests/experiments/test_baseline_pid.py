"""The paper's Fig. 2 baseline as printed: a PID on the step-to-step apex error, D term included."""
import numpy as np
import pytest

from frankctl.config.schema import BaselineCfg
from frankctl.userfiles import ConfigError
from frankctl.experiments.planners import BaselineTuner
from frankctl.experiments.simulate import run_simulation
from tests.conftest import load

HOPS = "commands.hops=12"


def test_pid_amplitude_is_the_pid_of_the_apex_errors():
    b = BaselineCfg(law="pid", A0=2.5, Kp=80.0, Ki=10.0, Kd=5.0)
    t = BaselineTuner(b)
    assert t.amplitude(0.70) == 2.5  # no apex measured yet
    errors = [0.02, -0.01, 0.03]     # h_cmd - h_apex of hops 0, 1, 2 [m]
    for e in errors:
        t.record(e)
    want = 2.5 + 80.0 * 0.03 + 10.0 * (0.02 - 0.01 + 0.03) + 5.0 * (0.03 - (-0.01))
    assert t.amplitude(0.99) == pytest.approx(want, abs=1e-12)  # feedback only: h_cmd unused


def test_the_d_term_acts_in_the_expected_direction():
    """A rising apex error (the apex falling behind) adds thrust in proportion to Kd."""
    amps = []
    for Kd in (0.0, 5.0, 20.0):
        t = BaselineTuner(BaselineCfg(law="pid", A0=2.5, Kp=80.0, Ki=10.0, Kd=Kd))
        t.record(0.00)
        t.record(0.02)
        amps.append(t.amplitude(0.7))
    assert amps[0] < amps[1] < amps[2]
    assert amps[2] - amps[0] == pytest.approx(20.0 * 0.02)


def test_the_d_term_changes_the_run():
    base = run_simulation(load("paper/fig2_vertical.yaml", HOPS), write=False)
    more_d = run_simulation(load("paper/fig2_vertical.yaml", HOPS, "controller.baseline.Kd=20"), write=False)
    assert more_d.summary["status"] == "completed" and more_d.summary["hops"] == 12
    a = np.array([s["h_apex"] for s in base.steps])
    b = np.array([s["h_apex"] for s in more_d.steps])
    assert a[0] == b[0]   # no apex error yet at the first stance
    assert np.max(np.abs(a - b)) > 1e-3


def test_vertical_baseline_hops_in_place():
    res = run_simulation(load("paper/fig2_vertical.yaml", HOPS), write=False)
    assert res.summary["status"] == "completed" and res.summary["hops"] == 12
    xd = np.array([s["xdot_apex"] for s in res.steps])
    assert np.max(np.abs(xd)) < 0.02
    assert abs(res.steps[-1]["foot_x"] - res.steps[0]["foot_x"]) < 0.02


def test_forward_baseline_hops_forward_and_both_panels_share_the_pid():
    v, f = load("paper/fig2_vertical.yaml"), load("paper/fig2_forward.yaml")
    assert v.controller.baseline == f.controller.baseline and f.controller.baseline.law == "pid"
    assert f.controller.baseline.Kd > 0
    res = run_simulation(load("paper/fig2_forward.yaml", HOPS), write=False)
    assert np.mean([s["xdot_apex"] for s in res.steps]) > 0.3


def test_a_d_gain_without_the_pid_law_is_refused():
    with pytest.raises(ConfigError, match=r"controller.baseline.Kd = 5.0: .*law: pid"):
        load("apex_height_baseline.yaml", "controller.baseline.Kd=5")
