"""planner.replan_delay_ticks: the touch-down re-plan applies only after a planning latency."""
import numpy as np
import pytest

from frankctl.userfiles import ConfigError
from frankctl.experiments.simulate import run_simulation
from tests.conftest import load

DELAY = 20  # ticks (20 ms at 1 kHz)


def _first_stance_Lref(cfg, out):
    run_simulation(cfg, out=out)
    tr = np.genfromtxt(out / "trace.csv", delimiter=",", names=True)
    st = tr[(tr["phase"] == 1) & (tr["step"] == 0)]
    return st["L_ref"]


def test_the_flight_plan_runs_until_the_delayed_replan_takes_over(tmp_path):
    hops = "commands.hops=2"
    flight_only = _first_stance_Lref(load("apex_height.yaml", hops, "planner.replan_at_touchdown=false"),
                                     tmp_path / "a")
    at_once = _first_stance_Lref(load("apex_height.yaml", hops), tmp_path / "b")
    delayed = _first_stance_Lref(load("apex_height.yaml", hops, f"planner.replan_delay_ticks={DELAY}"),
                                 tmp_path / "c")
    # the two plans differ (else the test shows nothing) ...
    assert np.max(np.abs(flight_only[:DELAY] - at_once[:DELAY])) > 1e-6
    # ... the delayed run follows the flight's plan for DELAY ticks, then the re-plan
    np.testing.assert_array_equal(delayed[:DELAY], flight_only[:DELAY])
    n = min(len(delayed), len(at_once))
    np.testing.assert_allclose(delayed[DELAY:n - 5], at_once[DELAY:n - 5], rtol=0, atol=1e-12)


def test_zero_delay_is_todays_behaviour():
    a = run_simulation(load("apex_height.yaml", "commands.hops=4"), write=False)
    b = run_simulation(load("apex_height.yaml", "commands.hops=4", "planner.replan_delay_ticks=0"), write=False)
    assert [s["h_apex"] for s in a.steps] == [s["h_apex"] for s in b.steps]


def test_a_delay_without_touchdown_replanning_is_refused():
    with pytest.raises(ConfigError, match=r"planner.replan_delay_ticks = 5: .*replan_at_touchdown"):
        load("apex_height.yaml", "planner.replan_at_touchdown=false", "planner.replan_delay_ticks=5")
    with pytest.raises(ConfigError, match=r"planner.replan_delay_ticks = -1"):
        load("apex_height.yaml", "planner.replan_delay_ticks=-1")
