"""The generated module is what a fresh sympy derivation gives, and agrees with the spec's EOMs."""
import math

import numpy as np
import pytest
import sympy as sp

from frankctl.model import _equations as eq
from frankctl.model import derive
from frankctl.params import P_NAMES, RobotParams

S_ARGS = ["th", "L", "La", "thd", "Ld", "Lad"]


def _random_state(rng):
    return dict(th=rng.uniform(-0.3, 0.3), L=rng.uniform(0.42, 0.543), La=rng.uniform(-0.02, 0.08),
                thd=rng.uniform(-2, 2), Ld=rng.uniform(-2, 2), Lad=rng.uniform(-0.6, 0.6),
                x=rng.uniform(-1, 1), y=rng.uniform(0.55, 0.7), xd=rng.uniform(-1, 1), yd=rng.uniform(-2, 2),
                u_leg=rng.uniform(-15, 15), u_hip=rng.uniform(-15, 15), thdd=rng.uniform(-50, 50),
                Ldd=rng.uniform(-50, 50), foot_x=rng.uniform(-1, 1), foot_y=rng.uniform(-0.05, 0.05))


@pytest.mark.slow
def test_generated_module_matches_fresh_derivation():
    """Every generated function equals a fresh lambdified derivation at random states."""
    p = RobotParams().to_array()
    par = {derive.PAR[n]: p[i] for i, n in enumerate(P_NAMES)}
    rng = np.random.default_rng(7)
    for fn in derive.all_functions():
        fresh = [sp.lambdify([sp.Symbol(a, real=True) for a in fn.args], e.subs(par), "math") for e in fn.outputs]
        gen = getattr(eq, fn.name)
        for _ in range(20):
            s = _random_state(rng)
            args = [s[a] for a in fn.args]
            want = [f(*args) for f in fresh]
            got = gen(*args, p)
            got = got if isinstance(got, tuple) else (got,)
            for w, g in zip(want, got):
                assert g == pytest.approx(w, rel=1e-10, abs=1e-9), fn.name


def _s(v, mu):
    return 2 / math.pi * math.atan(v / mu)


def test_stance_accelerations_match_spec_cross_check():
    """The spec's hand-written stance equations, evaluated independently of sympy."""
    P = RobotParams()
    p = P.to_array()
    rng = np.random.default_rng(3)
    J_leg = P.J_l + P.m_l * P.d_l_value ** 2
    for _ in range(50):
        s = _random_state(rng)
        th, L, La, thd, Ld, Lad, u, uh = (s[k] for k in ("th", "L", "La", "thd", "Ld", "Lad", "u_leg", "u_hip"))
        delta = La - L + P.L0 + P.c_main
        thdd = (-2 * P.M_h * L * Ld * thd + (P.W_h * L + P.m_l * P.g * P.d_l_value) * math.sin(th)
                + P.N * P.K_t * uh - P.b3 * thd) / (P.M_h * L ** 2 + J_leg)
        Ldd = (P.M_h * L * thd ** 2 - P.W_h * math.cos(th) + P.k * delta - P.b2 * Ld - P.f2 * _s(Ld, P.mu)) / P.M_h
        Ladd = (P.gamma * u - P.k * delta - P.k_p * (La + P.c_tension) - P.b1 * Lad - P.f1 * _s(Lad, P.mu)) / P.m_e
        got = eq.stance_accel(th, L, La, thd, Ld, Lad, u, uh, p)
        assert got == pytest.approx((thdd, Ldd, Ladd), rel=1e-12, abs=1e-12)


def test_pfl_terms_are_the_fourth_derivative_along_the_flow():
    """L'''' = beta*u + eps: compare with finite differences of Lddd along the vector field."""
    P = RobotParams()
    p = P.to_array()
    assert eq.pfl_full(0.1, 0.5, 0.01, 0.3, -0.5, 0.1, 0.0, p)[0] == pytest.approx(P.gamma * P.k / (P.M_h * P.m_e))
    rng = np.random.default_rng(11)
    for _ in range(10):
        s = _random_state(rng)
        X = np.array([s[a] for a in S_ARGS])
        u = s["u_leg"]
        beta, eps, Ldd, Lddd = eq.pfl_full(*X, 0.0, p)
        assert Ldd == pytest.approx(eq.stance_accel(*X, u, 0.0, p)[1], rel=1e-12)

        def f(X):
            a = eq.stance_accel(*X, u, 0.0, p)
            return np.array([X[3], X[4], X[5], *a])
        h = 1e-6
        Lddd_fd = (eq.pfl_full(*(X + h * f(X)), 0.0, p)[2] - eq.pfl_full(*(X - h * f(X)), 0.0, p)[2]) / (2 * h)
        assert Lddd == pytest.approx(Lddd_fd, rel=1e-5, abs=1e-6)
        L4_fd = (eq.pfl_full(*(X + h * f(X)), 0.0, p)[3] - eq.pfl_full(*(X - h * f(X)), 0.0, p)[3]) / (2 * h)
        assert beta * u + eps == pytest.approx(L4_fd, rel=1e-4, abs=1e-3)


def test_reduced_printed_is_the_reduced_pfl_with_m_s_and_g():
    """Sec. IV prints m_s and g where the boom model has M_h, W_h: without the boom the two
    reduced constructions are the same function, with it they differ."""
    rng = np.random.default_rng(11)
    no_boom, boom = RobotParams(boom=False).to_array(), RobotParams().to_array()
    for _ in range(20):
        s = _random_state(rng)
        args = [s[a] for a in ("L", "La", "Ld", "Lad")]
        assert eq.pfl_reduced_printed(*args, no_boom) == pytest.approx(eq.pfl_reduced(*args, no_boom), rel=1e-12)
        # the printed construction never reads M_h or W_h: it is the boomless one on any robot
        assert eq.pfl_reduced_printed(*args, boom) == pytest.approx(eq.pfl_reduced(*args, no_boom), rel=1e-12)
        assert eq.pfl_reduced_printed(*args, boom)[0] != pytest.approx(eq.pfl_reduced(*args, boom)[0], rel=1e-3)
