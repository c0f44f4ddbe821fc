"""The closed-form 1D stance reference solves its ODE, and the start blend does what it claims."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from frankctl.params import RobotParams
from frankctl.planning.apex import add_move
from frankctl.control.reference import (new_ref, ref_closed_form, ref_eval, ref_find_takeoff, ref_init,
                                         ref_La, ref_set_blend, ref_start, ref_bottom_time)


def _profile(P, dLa=0.015):
    ref = new_ref()
    p = P.to_array()
    ref_init(ref, p)
    ref_start(ref, P.L0, -1.3, 0.02)
    add_move(ref, dLa, ref_bottom_time(ref), 0.5, 20.0, True)
    return ref, p


@pytest.mark.parametrize("dLa", [0.015, -0.015, 0.004])
def test_closed_form_solves_the_1d_spring_mass_ode(dLa):
    P = RobotParams()
    ref, _ = _profile(P, dLa)
    tau_to = ref_find_takeoff(ref, P.L0, 0.0, 1.0)
    assert 0.12 < tau_to < 0.3

    def f(t, x):
        return [x[1], (-P.W_h + P.k * (ref_La(ref, t) - x[0] + P.L0 + P.c_main)) / P.M_h]
    sol = solve_ivp(f, (0, tau_to), [P.L0, -1.3], rtol=1e-11, atol=1e-13, dense_output=True, max_step=1e-3)
    for t in np.linspace(0, tau_to, 40):
        L, Ld, _, _, _ = ref_closed_form(ref, t)
        assert L == pytest.approx(sol.sol(t)[0], abs=1e-9)
        assert Ld == pytest.approx(sol.sol(t)[1], abs=1e-8)
    assert ref_closed_form(ref, tau_to)[0] == pytest.approx(P.L0, abs=1e-9)


def test_derivatives_are_consistent():
    P = RobotParams()
    ref, _ = _profile(P)
    ref_set_blend(ref, 0.1, 0.0, 0.0, 0.4, -20.0)
    h = 1e-6
    # away from the breakpoints (segment starts, blend end at 0.1 s), where L'''' may jump
    for t in np.linspace(0.013, 0.247, 25):
        d = np.array(ref_eval(ref, t))
        dp, dm = np.array(ref_eval(ref, t + h)), np.array(ref_eval(ref, t - h))
        np.testing.assert_allclose((dp[:4] - dm[:4]) / (2 * h), d[1:], rtol=1e-5, atol=1e-4)


def test_blend_matches_offsets_at_start_and_vanishes_after():
    P = RobotParams()
    ref, _ = _profile(P)
    base0 = np.array(ref_closed_form(ref, 0.0))
    ref_set_blend(ref, 0.1, 0.0, 0.0, 0.4, -20.0)
    start = np.array(ref_eval(ref, 0.0))
    np.testing.assert_allclose(start[:4] - base0[:4], [0.0, 0.0, 0.4, -20.0], atol=1e-9)
    for t in (0.1, 0.15, 0.2):
        np.testing.assert_allclose(ref_eval(ref, t)[:4], ref_closed_form(ref, t)[:4], atol=1e-9)
