"""Physics of the hybrid model: energy with losses off, momentum and energy at the impacts."""
import math

import numpy as np
import pytest

from frankctl.model.hybrid import (FLIGHT, STANCE, flight_energy, stance_energy, takeoff_map,
                                   touchdown_map)
from frankctl.params import RobotParams
from frankctl.sim import plant as pl

LOSSLESS = dict(b1=0.0, f1=0.0, b2=0.0, f2=0.0, b3=0.0)


def _energy(ps, p):
    if int(ps[pl.PS_PHASE]) == STANCE:
        return stance_energy(ps[pl.PS_XS:pl.PS_XS + 6], ps[pl.PS_FOOTY], p)
    return flight_energy(ps[pl.PS_XF:pl.PS_XF + 8], p)


# Passive SEA at its spring equilibrium, La = -(k c_main + k_p c_tension)/(k + k_p).
LA_EQ = -(2389.0 * 0.002 + 245.18 * 0.114) / (2389.0 + 245.18)


@pytest.mark.parametrize("boom", [True, False])
@pytest.mark.parametrize("start, min_phases", [
    ([0.0, 0.60, 0.0, LA_EQ, 0.0, 0.0, 0.0, 0.0], 5),       # vertical hopping: several full hops
    # forward: the unactuated leg tips over in its first stance, which is checked up to |theta| = 0.5
    ([0.0, 0.60, -0.06, LA_EQ, 0.35, 0.0, 0.2, 0.0], 1),
])
def test_energy_constant_within_each_phase_when_lossless(boom, start, min_phases):
    """No friction, no damping, zero currents: E = T + V is constant through every phase (1e-6)."""
    p = RobotParams(boom=boom, **LOSSLESS).to_array()
    ps = np.zeros(pl.PS_LEN)
    ps[pl.PS_XF:pl.PS_XF + 8] = start
    sg = np.zeros(pl.SG_LEN)
    sg[pl.SG_DT], sg[pl.SG_SUBSTEPS] = 1e-3, 2
    hs = np.full(pl.HS_LEN, np.nan)
    phases = []  # (phase, [energies])
    for _ in range(4000):
        ph = int(ps[pl.PS_PHASE])
        th = ps[pl.PS_XS] if ph == STANCE else ps[pl.PS_XF + 2]
        if abs(th) > 0.5:  # unactuated, the leg eventually tips over: stop before that
            break
        if not phases or phases[-1][0] != ph:
            phases.append((ph, []))
        phases[-1][1].append(_energy(ps, p))
        pl.integrate_tick(ps, 0.0, 0.0, sg, p, hs)
    complete = phases[:-1]  # the last phase may have been cut short
    assert len(complete) >= min_phases, [ph for ph, _ in phases]
    assert [ph for ph, _ in phases[:3]] == [FLIGHT, STANCE, FLIGHT][:len(phases)]
    for ph, E in phases:
        E = np.array(E)
        assert len(E) > 20
        assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-6, (ph, np.ptp(E))


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _flight_momenta(Xf, P, foot):
    """Linear momentum and angular momentum about ``foot`` of a flight state, from first principles."""
    d_l = P.d_l_value
    th, thd = Xf[2], Xf[6]
    e_r, e_t = np.array([math.sin(th), math.cos(th)]), np.array([math.cos(th), -math.sin(th)])
    hip, v_h = Xf[0:2], Xf[4:6]
    lc = hip - (P.L0 - d_l) * e_r
    v_lc = v_h - (P.L0 - d_l) * thd * e_t
    lin = P.M_h * v_h + P.m_l * v_lc
    ang = P.M_h * _cross(hip - foot, v_h) + P.m_l * _cross(lc - foot, v_lc) - P.J_l * thd
    return lin, ang


def _stance_momenta(Xs, P, foot):
    th, L, thd, Ld = Xs[0], Xs[1], Xs[3], Xs[4]
    e_r, e_t = np.array([math.sin(th), math.cos(th)]), np.array([math.cos(th), -math.sin(th)])
    v_h = Ld * e_r + L * thd * e_t
    v_lc = P.d_l_value * thd * e_t
    lin = P.M_h * v_h + P.m_l * v_lc
    ang = P.M_h * _cross(L * e_r, v_h) + P.m_l * _cross(P.d_l_value * e_r, v_lc) - P.J_l * thd
    return lin, ang


def _kinetic(P, v_f, th, L, thd, Ld, Lad):
    """Kinetic energy in coordinates (foot x, foot y, theta, L, La): the full impact model."""
    e_r, e_t = np.array([math.sin(th), math.cos(th)]), np.array([math.cos(th), -math.sin(th)])
    v_h = v_f + Ld * e_r + L * thd * e_t
    v_lc = v_f + P.d_l_value * thd * e_t
    return 0.5 * (P.M_h * v_h @ v_h + P.m_l * v_lc @ v_lc + P.J_l * thd ** 2 + P.m_e * Lad ** 2)


def _mass_matrix(P, th, L):
    def T(q):
        return _kinetic(P, q[0:2], th, L, q[2], q[3], q[4])
    E = np.eye(5)
    return np.array([[T(E[i] + E[j]) - T(E[i]) - T(E[j]) for j in range(5)] for i in range(5)])


def _random_flight(rng):
    return np.array([rng.uniform(-1, 1), 0.56, rng.uniform(-0.25, 0.1), rng.uniform(0, 0.04),
                     rng.uniform(0.0, 0.8), rng.uniform(-1.8, -0.5), rng.uniform(-1.5, 1.5), rng.uniform(-0.3, 0.3)])


@pytest.mark.parametrize("seed", range(5))
def test_touchdown_keeps_angular_momentum_about_foot_and_loses_carnot_energy(seed):
    P = RobotParams()
    p = P.to_array()
    rng = np.random.default_rng(seed)
    Xf = _random_flight(rng)
    Xs = np.empty(6)
    foot_x = touchdown_map(Xf, p, Xs)
    foot = np.array([foot_x, Xf[1] - P.L0 * math.cos(Xf[2])])
    _, H_before = _flight_momenta(Xf, P, foot)
    _, H_after = _stance_momenta(Xs, P, foot)
    assert H_after == pytest.approx(H_before, rel=1e-12, abs=1e-12)
    # Carnot: the kinetic energy lost is that of the velocity jump, measured by the mass matrix.
    th = Xf[2]
    e_t = np.array([math.cos(th), -math.sin(th)])
    v_f = Xf[4:6] - P.L0 * Xf[6] * e_t
    q_minus = np.array([*v_f, Xf[6], 0.0, Xf[7]])
    q_plus = np.array([0.0, 0.0, Xs[3], Xs[4], Xs[5]])
    M = _mass_matrix(P, th, P.L0)
    T_minus, T_plus = q_minus @ M @ q_minus / 2, q_plus @ M @ q_plus / 2
    dq = q_minus - q_plus
    assert T_minus - T_plus == pytest.approx(dq @ M @ dq / 2, rel=1e-9)
    assert T_minus - T_plus > 0
    # and the stance/flight energy functions agree with it (potential is continuous)
    E_loss = flight_energy(Xf, p) - stance_energy(Xs, foot[1], p)
    assert E_loss == pytest.approx(dq @ M @ dq / 2, rel=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_takeoff_keeps_linear_momentum_and_loses_closed_form_energy(seed):
    P = RobotParams()
    p = P.to_array()
    rng = np.random.default_rng(100 + seed)
    Xs = np.array([rng.uniform(0.0, 0.2), P.L0, rng.uniform(0, 0.04), rng.uniform(0.0, 1.2),
                   rng.uniform(0.8, 2.0), rng.uniform(-0.3, 0.3)])
    foot = np.array([rng.uniform(-1, 1), rng.uniform(-0.02, 0.02)])
    Xf = np.empty(8)
    takeoff_map(Xs, foot[0], foot[1], p, Xf)
    P_before, H_before = _stance_momenta(Xs, P, foot)
    P_after, H_after = _flight_momenta(Xf, P, foot)
    np.testing.assert_allclose(P_after, P_before, rtol=1e-12, atol=1e-12)
    assert H_after == pytest.approx(H_before, rel=1e-12, abs=1e-12)  # no external impulse at all
    closed_form = 0.5 * P.M_h * P.m_l / (P.M_h + P.m_l) * Xs[4] ** 2
    loss = stance_energy(Xs, foot[1], p) - flight_energy(Xf, p)
    assert loss == pytest.approx(closed_form, rel=1e-10)
