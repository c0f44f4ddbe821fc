"""The closed-form SLIP stance (slip.py) against its own equations and the integrated template.

Bounds are the measured errors (docs/slip.md, "Accuracy") with a margin of about 3x.
"""
import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from frankctl.layout import CG_LA_ACCEL, CG_LA_SPEED
from frankctl.params import P_J_l, P_L0, P_M_h, P_W_h, P_b3, P_c_main, P_d_l, P_g, P_k, P_m_l
from frankctl.planning.reachable import (RG_LA0, RG_LA_LIMIT, RG_LD_TO, RG_OK, RG_TAU_TO, RG_TH_TO, RG_THD_TO,
                                         RG_TS)
from frankctl.control.reference import MAX_SEG, R_NSEG, new_ref, ref_closed_form, ref_La, ref_push_segment
from frankctl.planning.slip import (HOLD_LEN, HOLD_TS, SLIP_NODES, SLIP_T_SUB, STANCE_NO_TAKEOFF, STANCE_OK, _coeffs,
                                    _series, _series_low, integrate_template, new_prefix, new_workspace,
                                    slip_prefix, slip_profile, slip_stance, slip_stance_prefixed, template_rhs)
from tests.planning.conftest import Scenario

# measured on the Fig. 7 grid (426 points): 0.0005 / 0.0022 deg, 0.00006 / 0.0002 rad/s
THETA_MEDIAN_DEG, THETA_MAX_DEG = 0.002, 0.008
THETAD_MEDIAN, THETAD_MAX = 3e-4, 1e-3


def _stance(sc, row, order=2, t_sub=SLIP_T_SUB, n_nodes=SLIP_NODES):
    ref = new_ref()
    return slip_stance(ref, sc.Xs[1], sc.Xs[4], sc.Xs[2], sc.Xs[0], sc.Xs[3], row[RG_LA0], row[RG_TS],
                       sc.cg[CG_LA_SPEED], sc.cg[CG_LA_ACCEL], row[RG_LA_LIMIT], 0.4, order, t_sub, n_nodes,
                       sc.p, new_workspace())


def test_coefficients_match_a_fresh_sympy_derivation(fig7):
    """y = L*theta turns the linearised theta equation into y'' + c1*y' - c0*y = 0."""
    t = sp.symbols("t")
    M, J, b3, W, q = sp.symbols("M J b3 W q", positive=True)
    L, y = sp.Function("L")(t), sp.Function("y")(t)
    th = y / L
    ode = (M * L ** 2 + J) * th.diff(t, 2) + (2 * M * L * L.diff(t) + b3) * th.diff(t) - (W * L + q) * th
    ydd = sp.solve(sp.Eq(ode, 0), y.diff(t, 2))[0]
    Ls, Lds, Ldds = sp.symbols("L Ld Ldd")
    sub = {L.diff(t, 2): Ldds, L.diff(t): Lds}
    c1 = sp.lambdify((Ls, Lds, Ldds, M, J, b3, W, q), -ydd.diff(y.diff(t)).subs(sub).subs(L, Ls))
    c0 = sp.lambdify((Ls, Lds, Ldds, M, J, b3, W, q), ydd.diff(y).subs(sub).subs(L, Ls))
    p = fig7.p
    Mh, Jl = p[P_M_h], p[P_J_l] + p[P_m_l] * p[P_d_l] ** 2
    consts = (Mh, Jl, p[P_b3], p[P_W_h], p[P_m_l] * p[P_g] * p[P_d_l])
    rng = np.random.default_rng(0)
    for L_, Ld_, Ldd_ in zip(rng.uniform(0.4, 0.55, 20), rng.uniform(-2, 2, 20), rng.uniform(-10, 30, 20)):
        mine = _coeffs(L_, Ld_, Ldd_, Jl / Mh, p[P_b3] / Mh, p[P_W_h] / Mh, consts[4] / Mh)
        assert mine[0] == pytest.approx(c0(L_, Ld_, Ldd_, *consts), rel=1e-12)
        assert mine[1] == pytest.approx(c1(L_, Ld_, Ldd_, *consts), rel=1e-12)


@pytest.mark.parametrize("lam2,Dr,Di,T", [(20.0, 30.0, 0.0, 0.1), (20.0, 10.0, 20.0, 0.04),
                                          (-22.0, 30.0, 10.0, 0.05), (1e-3, 5.0, -3.0, 0.04),
                                          (66.0, -40.0, 7.0, 0.025)])
def test_written_out_series_equals_the_general_recursion(lam2, Dr, Di, T):
    w = 17.3
    for order in (0, 1, 2):
        a = _series(lam2, Dr, Di, 0.3, -0.2, T, w, order)
        b = _series_low(lam2, Dr, Di, 0.3, -0.2, T, w, math.cos(w * T), math.sin(w * T), order)
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("lam2,Dr,Di,T", [(20.0, 30.0, 0.0, 0.1), (-22.0, 30.0, 10.0, 0.05)])
def test_series_converges_to_its_ode(lam2, Dr, Di, T):
    """u0 + u1 + ... solves U'' = (lam^2 - Re(D e^{iwt}))U: each order closer, order 6 to 1e-9."""
    w = 17.3
    sol = solve_ivp(lambda s, x: [x[1], (lam2 - (Dr * math.cos(w * s) - Di * math.sin(w * s))) * x[0]],
                    (0.0, T), [0.3, -0.2], rtol=1e-12, atol=1e-14)
    errs = [np.abs(np.array(_series(lam2, Dr, Di, 0.3, -0.2, T, w, n)) - sol.y[:, -1]).max() for n in range(7)]
    assert all(b < a for a, b in zip(errs[:4], errs[1:5]))
    assert errs[6] < 1e-9


def test_template_rhs_cancels_the_nonlinear_radial_terms(fig7):
    p = fig7.p
    ref = new_ref()
    slip_profile(ref, p[P_L0], -1.2, 0.02, 0.03, 0.08, 0.5, 20.0, 0.12, p)
    out = np.empty(4)
    for th, L, thd, Ld, t in ((0.1, 0.5, 0.8, -0.5, 0.03), (-0.2, 0.45, -1.5, 0.9, 0.12)):
        template_rhs(ref, t, np.array([th, L, thd, Ld]), p, out)
        lin = (-p[P_W_h] + p[P_k] * (ref_La(ref, t) - L + p[P_L0] + p[P_c_main])) / p[P_M_h]
        assert out[3] == pytest.approx(lin, rel=1e-12)


def test_profile_respects_the_actuator_limits(fig7):
    """L_lin starts at rest at La_td, moves within v_max and a_max, holds L_a0 until t_s."""
    p, v, a = fig7.p, 0.5, 20.0
    for L_a0, t_s, top in ((0.05, 0.12, 0.12), (0.0, 0.08, 0.12), (0.04, 0.10, 0.0), (0.02, 0.05, 0.12)):
        ref = new_ref()
        ts, full = slip_profile(ref, p[P_L0], -1.2, 0.02, L_a0, t_s, v, a, top, p)
        assert ts == t_s
        tt = np.linspace(0.0, min(full, 0.3), 3001)   # segments past ``full`` are not stored
        La = np.array([ref_La(ref, t) for t in tt])
        assert La[0] == pytest.approx(0.02)
        Lad = np.gradient(La, tt)
        assert np.abs(Lad).max() <= v * (1 + 1e-6) and abs(Lad[0]) < 0.02
        assert np.abs(np.diff(Lad) / np.diff(tt)).max() <= a * 1.02
        hold = (tt > abs(L_a0 - 0.02) / v + v / a) & (tt < ts)
        np.testing.assert_allclose(La[hold], L_a0, atol=1e-12)
        # the closed-form L solves M_h L'' = -W_h + k(L_lin - L + L0 + c_main)
        h = 1e-5
        for t in (0.011, 0.087, 0.163):
            L = [ref_closed_form(ref, t + d)[0] for d in (-h, 0.0, h)]
            rhs = (-p[P_W_h] + p[P_k] * (ref_La(ref, t) - L[1] + p[P_L0] + p[P_c_main])) / p[P_M_h]
            assert (L[0] - 2 * L[1] + L[2]) / h ** 2 == pytest.approx(rhs, abs=2e-3)


def test_the_longest_profile_of_the_family_fits_the_reference(fig7):
    """An early drop that reaches its travel limit mid-stance needs 7 segments (a profile is at most
    two moves of accelerate, cruise, decelerate, hold: 8); with 6 it was dropped as PT_NO_ROOM."""
    p = fig7.p
    ref = new_ref()
    _, full = slip_profile(ref, p[P_L0], fig7.Xs[4], 0.02, 0.04, 0.0, 0.5, 20.0, 0.0, p)
    assert MAX_SEG == 8 and 6 < int(ref[R_NSEG]) <= MAX_SEG and full == math.inf
    res = slip_stance(ref, p[P_L0], fig7.Xs[4], 0.02, fig7.Xs[0], fig7.Xs[3], 0.04, 0.0, 0.5, 20.0, 0.0, 0.4,
                      2, SLIP_T_SUB, SLIP_NODES, p, new_workspace())
    assert res[6] == STANCE_OK and math.isfinite(res[0])


def test_a_reference_without_room_says_so(fig7):
    """The capacity check itself: a segment past MAX_SEG is refused, the reference left intact."""
    ref = new_ref()
    slip_profile(ref, fig7.p[P_L0], fig7.Xs[4], 0.02, 0.04, 0.0, 0.5, 20.0, 0.0, fig7.p)
    while int(ref[R_NSEG]) < MAX_SEG:
        assert ref_push_segment(ref, 0.4 + 0.01 * int(ref[R_NSEG]), 0.0)
    before = ref.copy()
    assert not ref_push_segment(ref, 0.5, 1.0)
    np.testing.assert_array_equal(ref, before)


def test_leg_length_and_takeoff_are_exact(fig7_grid):
    """The radial template is linear, so the closed form's take-off time and speed are exact."""
    rows, ex = fig7_grid
    np.testing.assert_allclose(rows[:, RG_TAU_TO], ex[:, 0], atol=1e-9)
    np.testing.assert_allclose(rows[:, RG_LD_TO], ex[:, 3], atol=1e-8)


def test_closed_form_matches_the_template_over_the_grid(fig7_grid):
    rows, ex = fig7_grid
    assert len(rows) > 400
    e_th = np.degrees(np.abs(rows[:, RG_TH_TO] - ex[:, 1]))
    e_thd = np.abs(rows[:, RG_THD_TO] - ex[:, 2])
    assert np.median(e_th) < THETA_MEDIAN_DEG and e_th.max() < THETA_MAX_DEG
    assert np.median(e_thd) < THETAD_MEDIAN and e_thd.max() < THETAD_MAX


def test_the_order_buys_accuracy_up_to_two(fig7, fig7_grid):
    """Why order 2: each order up to 2 cuts the error several-fold, order 3 adds nothing."""
    rows, ex = fig7_grid
    sub = slice(None, None, 9)
    med = []
    for order in (0, 1, 2, 3):
        th = np.array([_stance(fig7, r, order)[1] for r in rows[sub]])
        med.append(np.median(np.abs(th - ex[sub, 1])))
    assert med[0] > 20 * med[1] and med[1] > 2 * med[2]
    assert med[3] == pytest.approx(med[2], rel=0.1)


@pytest.mark.slow
@pytest.mark.parametrize("y_apex,xd,theta_td_deg", [(0.66, 0.5, -6.0), (0.60, 0.3, -1.5)])
def test_closed_form_matches_the_template_off_nominal(y_apex, xd, theta_td_deg):
    """Faster and slower touch-downs (measured median / max: 0.0011 / 0.0026 deg, 0.0006 / 0.0014)."""
    sc = Scenario(y_apex, xd, theta_td_deg)
    out = sc.grid()
    rows = out[out[:, RG_OK] > 0]
    ex = np.array([sc.template(r) for r in rows])
    e_th = np.degrees(np.abs(rows[:, RG_TH_TO] - ex[:, 1]))
    assert np.median(e_th) < THETA_MEDIAN_DEG and e_th.max() < THETA_MAX_DEG
    assert np.median(np.abs(rows[:, RG_THD_TO] - ex[:, 2])) < THETAD_MEDIAN


def test_template_integration_takes_off_like_the_reference_closed_form(fig7):
    """integrate_template is a faithful numerical reference: it reproduces reference.py's L(t)."""
    ref = new_ref()
    sc = fig7
    slip_profile(ref, sc.Xs[1], sc.Xs[4], sc.Xs[2], 0.03, 0.1, 0.5, 20.0, 0.12, sc.p)
    tau, _, _, Ld = integrate_template(ref, sc.Xs, sc.p)
    L, Ld_cf, _, _, _ = ref_closed_form(ref, tau)
    assert L == pytest.approx(sc.p[P_L0], abs=1e-10) and Ld == pytest.approx(Ld_cf, abs=1e-8)


def test_stance_from_a_prefix_and_a_held_hold_is_slip_stance_bit_for_bit(fig7):
    """The grid's shortcuts (the first move's stance once per L_a0, the hold before a thrust once per
    sigma pair) are the very numbers of slip_stance, and a held state for another t_s is not used.

    Covers a thrust from the end of the first move (no hold), take-offs before, at and after the
    thrust's start, a drop and a raise, no first move at all, and no take-off by tau_max.
    """
    Xs, cg, p = fig7.Xs, fig7.cg, fig7.p
    v, a = cg[CG_LA_SPEED], cg[CG_LA_ACCEL]
    wk = new_workspace()
    pre, hold = new_prefix(), np.full(HOLD_LEN, np.nan)
    statuses = set()
    for L_a0 in (Xs[2], 0.012, 0.03, 0.05):
        for tau_max in (0.4, 0.08):
            slip_prefix(pre, Xs[1], Xs[4], Xs[2], Xs[0], Xs[3], L_a0, v, a, tau_max, 2, SLIP_T_SUB, SLIP_NODES, p,
                        wk)
            hold[HOLD_TS] = np.nan
            # each t_s twice, the drop after the raise: the second uses what the first held
            for t_s in (0.0, 0.05, 0.12, 0.12, 0.18, 0.3, 0.05):
                for La_top in (0.12, 0.0):
                    ref_a, ref_b = new_ref(), new_ref()
                    want = slip_stance(ref_a, Xs[1], Xs[4], Xs[2], Xs[0], Xs[3], L_a0, t_s, v, a, La_top, tau_max,
                                       2, SLIP_T_SUB, SLIP_NODES, p, new_workspace())
                    got = slip_stance_prefixed(pre, ref_b, hold, Xs[0], Xs[3], L_a0, t_s, v, a, La_top, 2,
                                               SLIP_T_SUB, SLIP_NODES, p, wk)
                    np.testing.assert_array_equal(np.array(got), np.array(want))
                    np.testing.assert_array_equal(ref_b, ref_a)
                    statuses.add(want[6])
                    if want[6] == STANCE_OK:
                        statuses.add("before t_s" if want[0] < t_s else "after t_s")
    assert {STANCE_OK, STANCE_NO_TAKEOFF, "before t_s", "after t_s"} <= statuses
