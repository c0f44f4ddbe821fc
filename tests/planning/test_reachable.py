"""The reachable grid and the closed-form flight back-solve (reachable.py)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from frankctl.layout import CG_LA_FLIGHT, CG_XDOT_R
from frankctl.model.hybrid import takeoff_map, touchdown_map
from frankctl.params import P_L0
from frankctl.planning.flight import STOP_APEX, STOP_TOUCHDOWN, predict_flight
from frankctl.planning.reachable import (PT_NO_ROOM, PT_OK, RG_LA0, RG_LD_TO, RG_LEN, RG_OK, RG_S, RG_SIGMA, RG_T_FLIGHT,
                                         RG_TH_NEXT, RG_TH_TO, RG_THD_TO, RG_X_FOOT, RG_XD_APEX, RG_Y_APEX,
                                         SIGMA_MAX, SIGMA_MIN, _servo_response, evaluate_policy,
                                         flight_servo_constants, integrate_flight, reachable_grid,
                                         servo_saturates)
from frankctl.control.reference import new_ref
from frankctl.planning.slip import SLIP_NODES, SLIP_ORDER, SLIP_T_SUB, new_workspace
from frankctl.planning.step_length import GRID_SHAPE
from tests.planning.conftest import Scenario


def _flight_from(row, fig7):
    Xf = np.empty(8)
    takeoff_map(np.array([row[RG_TH_TO], fig7.p[P_L0], 0.0, row[RG_THD_TO], row[RG_LD_TO], 0.0]),
                fig7.foot_x, 0.0, fig7.p, Xf)
    return Xf


@pytest.mark.parametrize("alpha,w0sq", [(20.0, 900.0), (31.0, 900.0), (40.0, 900.0)])
def test_servo_response_solves_its_ode(alpha, w0sq):
    sol = solve_ivp(lambda t, x: [x[1], -2 * alpha * x[1] - w0sq * x[0]], (0, 0.3), [0.1, 0.6],
                    rtol=1e-12, atol=1e-14, dense_output=True)
    for t in (0.01, 0.1, 0.3):
        np.testing.assert_allclose(_servo_response(0.1, 0.6, t, alpha, w0sq), sol.sol(t), atol=1e-10)


def test_flight_backsolve_is_exact_for_the_continuous_servo(fig7, fig7_grid):
    """Against the flight integrated by solve_ivp under the same servos (measured max 35 nm)."""
    rows, _ = fig7_grid
    for r in rows[::12]:
        Xf = _flight_from(r, fig7)
        assert not servo_saturates(Xf, r[RG_TH_NEXT], fig7.cg)
        x_foot = integrate_flight(Xf, r[RG_TH_NEXT], 0.0, fig7.cg, fig7.p)
        assert r[RG_X_FOOT] == pytest.approx(x_foot, abs=1e-6)


def test_flight_backsolve_matches_predict_flight(fig7, fig7_grid):
    """predict_flight holds the servo currents per step: 0.08 mm at a 0.25 ms hold in the
    shortest flights (0.31 mm at the controller's 1 ms), micrometres in typical ones."""
    rows, _ = fig7_grid
    cg, p = fig7.cg, fig7.p
    for r in rows[::6]:
        Xf = _flight_from(r, fig7)
        Xf_td, t_fl, ok = predict_flight(Xf, r[RG_TH_NEXT], cg[CG_LA_FLIGHT], 0.0, STOP_TOUCHDOWN, 2.5e-4, 3.0,
                                         cg, p)
        assert ok
        assert r[RG_X_FOOT] == pytest.approx(touchdown_map(Xf_td, p, np.empty(6)), abs=1e-4)
        assert r[RG_T_FLIGHT] == pytest.approx(t_fl, abs=2e-5)
        Xa, _, _ = predict_flight(Xf, r[RG_TH_NEXT], cg[CG_LA_FLIGHT], 0.0, STOP_APEX, 2.5e-4, 3.0, cg, p)
        assert r[RG_Y_APEX] == pytest.approx(Xa[1], abs=1e-5)
        assert r[RG_XD_APEX] == pytest.approx(Xa[4], abs=5e-4)


def test_servo_equilibrium_is_the_commanded_angle_up_to_the_boom_tilt(fig7):
    th_eq, alpha, w0sq = flight_servo_constants(-0.05, fig7.cg, fig7.p)
    assert th_eq == pytest.approx(-0.05, rel=0.01) and alpha > 0 and w0sq > 0


def test_grid_layout_and_reach(fig7):
    out = fig7.grid()
    n_La, n_sig = GRID_SHAPE
    assert out.shape == (n_La * n_sig, RG_LEN)
    g = out.reshape(n_La, n_sig, RG_LEN)
    np.testing.assert_allclose(g[:, 0, RG_LA0], np.linspace(fig7.lo, fig7.hi, n_La))
    np.testing.assert_allclose(g[0, :, RG_SIGMA], np.linspace(SIGMA_MIN, SIGMA_MAX, n_sig))
    ok = out[:, RG_OK] == PT_OK
    assert ok.sum() > 400
    S = out[ok, RG_S]
    # the Fig. 7 commands need both shorter and longer steps than the passive hop
    assert S.min() < 0.15 and S.max() > 0.25
    xd = out[ok, RG_XD_APEX]
    assert xd.min() < fig7.cg[CG_XDOT_R] < xd.max()


def test_no_thrust_is_continuous_from_both_directions(fig7):
    ref, wk, row = new_ref(), new_workspace(), np.zeros(RG_LEN)
    for L_a0 in (0.01, 0.03, 0.05):
        S = []
        for sigma in (-1e-7, 0.0, 1e-7):
            assert evaluate_policy(fig7.Xs, fig7.foot_x, 0.0, L_a0, sigma, fig7.cg, fig7.p, SLIP_ORDER,
                                   SLIP_T_SUB, SLIP_NODES, ref, wk, row)
            S.append(row[RG_S])
        np.testing.assert_allclose(S, S[1], atol=1e-6)


def test_thrust_direction_sets_the_energy(fig7):
    """Up-thrust takes off faster than no thrust, a drop slower: sigma's sign is the direction."""
    ref, wk, row = new_ref(), new_workspace(), np.zeros(RG_LEN)
    ld = {}
    for sigma in (-0.5, 0.0, 0.5):
        assert evaluate_policy(fig7.Xs, fig7.foot_x, 0.0, 0.04, sigma, fig7.cg, fig7.p, SLIP_ORDER, SLIP_T_SUB,
                               SLIP_NODES, ref, wk, row)
        ld[sigma] = row[RG_LD_TO]
    assert ld[-0.5] < ld[0.0] < ld[0.5]
    assert math.isfinite(ld[0.0])


def test_every_point_of_the_500_point_grid_has_room(fig7):
    """No policy of the Fig. 7 grid is dropped for want of reference segments (PT_NO_ROOM)."""
    out = fig7.grid()
    assert out.shape[0] == 500
    assert not np.any(out[:, RG_OK] == PT_NO_ROOM)
    assert (out[:, RG_OK] == PT_OK).sum() > 480


@pytest.mark.parametrize("scenario,shape", [((0.62, 0.4, -3.0), GRID_SHAPE), ((0.70, 0.8, -8.0), (6, 8))])
def test_grid_rows_are_each_policy_evaluated_alone(scenario, shape):
    """The grid shares the first move's stance per L_a0 and the hold per sigma pair; every row must
    still be, bit for bit, what evaluate_policy (slip_stance from scratch) gives for that policy."""
    sc = Scenario(*scenario)
    n_La, n_sig = shape
    out = np.zeros((n_La * n_sig, RG_LEN))
    reachable_grid(sc.Xs, sc.foot_x, 0.0, sc.lo, sc.hi, n_La, n_sig, sc.cg, sc.p, SLIP_ORDER, SLIP_T_SUB,
                   SLIP_NODES, out)
    ref, wk, row = new_ref(), new_workspace(), np.zeros(RG_LEN)
    for r in out:
        evaluate_policy(sc.Xs, sc.foot_x, 0.0, r[RG_LA0], r[RG_SIGMA], sc.cg, sc.p, SLIP_ORDER, SLIP_T_SUB,
                        SLIP_NODES, ref, wk, row)
        np.testing.assert_array_equal(r, row)
    assert (out[:, RG_OK] == PT_OK).sum() > 0.9 * len(out)
