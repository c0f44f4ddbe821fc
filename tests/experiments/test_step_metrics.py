"""steps.csv's per-hop metrics against the controller-rate trace they summarise, and
summary.json's figures against the rows: each recomputed here the plain way."""
from __future__ import annotations

import math
import statistics
from types import SimpleNamespace

import numpy as np
import pytest

from frankctl.build import ground_heights, measured_flight_state
from frankctl.experiments.loop import MemorySink, run_hops
from frankctl.build import make_sim_robot
from frankctl.experiments.summary import SETTLED_APEX_HOP, SETTLED_SPEED_HOP, summarize
from frankctl.model.hybrid import STANCE
from frankctl.sim.plant import TRACE_COLUMNS
from tests.conftest import load

COL = {c: i for i, c in enumerate(TRACE_COLUMNS)}


@pytest.fixture(scope="module")
def run():
    cfg = load("apex_height.yaml", "commands.hops=4", "sensors.contact_delay_ticks=1",
               "sensors.contact_debounce_ticks=2")
    sink = MemorySink()
    res = run_hops(cfg, make_sim_robot(cfg), sink)
    assert res.status == "completed"
    return cfg, res, sink.trace_array


def test_l_rms_sat_share_and_u_peak_are_the_traces(run):
    cfg, res, tr = run
    for row in res.steps:
        st = tr[(tr[:, COL["step"]] == row["step"]) & (tr[:, COL["phase"]] == STANCE)]
        # over every stance tick of the plant; before the (late) contact flag the controller is
        # still in flight and has no reference: no error, no saturation counted there
        pfl = np.isfinite(st[:, COL["L_ref"]])
        assert 0 < pfl.sum() < len(st)
        err = (st[:, COL["L"]] - st[:, COL["L_ref"]])[pfl]
        assert row["L_rms_mm"] == pytest.approx(1e3 * math.sqrt(np.sum(err ** 2) / len(st)), rel=1e-9)
        u = np.abs(st[:, COL["u_leg"]])
        assert row["u_peak"] == pytest.approx(u.max(), rel=1e-12)
        assert row["sat_share"] == pytest.approx(np.sum(u[pfl] >= cfg.robot.u_max) / len(st), rel=1e-12)


def test_the_contact_flag_is_late_by_delay_plus_debounce(run):
    _, _, tr = run
    phase_edges = np.flatnonzero(np.diff(tr[:, COL["phase"]]))
    flag_edges = np.flatnonzero(np.diff(tr[:, COL["m_contact"]]))
    assert len(phase_edges) >= 6
    np.testing.assert_array_equal(flag_edges, phase_edges[:len(flag_edges)] + 1 + 2)


def _row(i, err, xdot_err, rms):
    return dict(step=i, apex_error_pct=err, xdot_error_pct=xdot_err, L_rms_mm=rms, plan_ms=0.1, replan_ms=0.1,
                u_peak=1.0, sat_share=0.0, slip=0, clamped=0)


def test_summary_figures_are_the_rows():
    cfg = load("apex_height.yaml", "commands.hops=8")
    errs = [5.0, math.nan, 2.0, 0.5, 0.25, 0.75, 0.3, 0.2]
    xds = [-9.0, 8.0, 7.0, 6.0, 5.0, -0.5, 0.25, -0.125]
    rows = [_row(i, e, x, 0.01 * i) for i, (e, x) in enumerate(zip(errs, xds))]
    s = summarize(cfg, SimpleNamespace(steps=rows, status="completed", reason="", sim_time_s=1.0, wall_s=1.0))
    finite = [e for e in errs if e == e]
    assert s["apex_error_pct_mean"] == pytest.approx(statistics.mean(finite))
    assert s["apex_error_pct_std"] == pytest.approx(statistics.stdev(finite))
    assert s["apex_error_pct_mean_hop3on"] == pytest.approx(statistics.mean(errs[SETTLED_APEX_HOP:]))
    tail = [abs(x) for x in xds[SETTLED_SPEED_HOP:]]
    assert s["xdot_error_pct_abs_mean_hop5on"] == pytest.approx(statistics.mean(tail))
    assert s["xdot_error_pct_abs_max_hop5on"] == max(tail)


def test_the_estimate_starts_from_the_sample_and_the_release_speed():
    cfg = load("apex_height.yaml", "initial.xdot=0.37")
    meas = np.array([0.0, -0.07, 0.5, 0.021, 0.003, 0.618, 0.0])  # t, theta, L, La, x, y, contact
    Xf = measured_flight_state(cfg, meas)
    np.testing.assert_array_equal(Xf, [0.003, 0.618, -0.07, 0.021, 0.37, 0.0, 0.0, 0.0])


def test_rough_ground_is_clipped_to_max_abs():
    cfg = load("apex_height.yaml", "ground={kind: random, std: 0.05, max_abs: 0.01}", "commands.hops=200")
    g = ground_heights(cfg, np.random.default_rng(0))
    assert np.max(np.abs(g)) == pytest.approx(0.01) and np.std(g) > 0.005
