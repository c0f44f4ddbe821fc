"""The simulated motion obeys the spec's equations of motion, written out here by hand.

Independent of frankctl/model/derive.py and its generated module: the stance equations are the
spec's own "cross-check" equations (docs/spec/model.md, Stance), the flight equations are
Lagrange's equations of the spec's flight T and V worked out on paper (below). A trace of a
closed-loop run gives, per control tick, the state at the tick start and the currents held over
the tick; integrating the hand-written equations over that tick (RK4, 40 substeps, all ticks at
once) must land on the next trace row. A sign or factor wrong in the derivation moves the
landing point by orders of magnitude more than the integrators disagree.
"""
import numpy as np
import pytest

from frankctl.build import make_sim_robot
from frankctl.experiments.simulate import warm_up
from frankctl.experiments.loop import MemorySink, run_hops
from frankctl.params import load_params
from frankctl.sim.plant import TRACE_COLUMNS
from tests.conftest import CONFIGS, load

COL = {c: i for i, c in enumerate(TRACE_COLUMNS)}

# Table I as data; the derived quantities are computed here from the spec's formulas.
TP = load_params(CONFIGS / "frank.yaml")
L0, m_s, m_l, m_e, J_l, k, c_main = TP.L0, TP.m_s, TP.m_l, TP.m_e, TP.J_l, TP.k, TP.c_main
k_p, c_t, K_t, N, gamma = TP.k_p, TP.c_tension, TP.K_t, TP.N, TP.gamma
b1, f1, b2, f2, b3, m_B, g, mu = TP.b1, TP.f1, TP.b2, TP.f2, TP.b3, TP.m_B, TP.g, TP.mu
d_l = L0 / 2
M_h = m_s + m_B / 3
W_h = (m_s + m_B / 2) * g
J_leg = J_l + m_l * d_l ** 2
ell = L0 - d_l  # hip to leg centre of mass in flight


def s(v):
    return 2 / np.pi * np.arctan(v / mu)


def stance_f(X, u_leg, u_hip, b3_sign=1.0):
    th, L, La, thd, Ld, Lad = X.T
    delta = La - L + L0 + c_main
    thdd = (-2 * M_h * L * Ld * thd + (W_h * L + m_l * g * d_l) * np.sin(th) + N * K_t * u_hip
            - b3_sign * b3 * thd) / (M_h * L ** 2 + J_leg)
    Ldd = (M_h * L * thd ** 2 - W_h * np.cos(th) + k * delta - b2 * Ld - f2 * s(Ld)) / M_h
    Ladd = (gamma * u_leg - k * delta - k_p * (La + c_t) - b1 * Lad - f1 * s(Lad)) / m_e
    return np.stack([thd, Ld, Lad, thdd, Ldd, Ladd], axis=1)


def flight_f(X, u_leg, u_hip, b3_sign=1.0):
    # q = (x, y, th, La); leg centre of mass p_lc = p_h - ell*e_r, so v_lc = v_h - ell*thd*e_t,
    # e_r = (sin th, cos th), e_t = (cos th, -sin th). Lagrange's equations of
    # T = M_h|v_h|^2/2 + m_l|v_lc|^2/2 + J_l thd^2/2 + m_e Lad^2/2,
    # V = W_h y + m_l g (y - ell cos th) + k (La + c_main)^2/2 + k_p (La + c_t)^2/2:
    #   (M_h+m_l) xdd - m_l ell cos th thdd = -m_l ell sin th thd^2
    #   (M_h+m_l) ydd + m_l ell sin th thdd = -m_l ell cos th thd^2 - W_h - m_l g
    #   -m_l ell cos th xdd + m_l ell sin th ydd + (J_l + m_l ell^2) thdd = N K_t u_hip - b3 thd - m_l g ell sin th
    #   m_e Ladd = gamma u_leg - b1 Lad - f1 s(Lad) - k (La + c_main) - k_p (La + c_t)
    x, y, th, La, xd, yd, thd, Lad = X.T
    sn, cs = np.sin(th), np.cos(th)
    n = len(X)
    A = np.zeros((n, 3, 3))
    A[:, 0, 0] = A[:, 1, 1] = M_h + m_l
    A[:, 0, 2] = A[:, 2, 0] = -m_l * ell * cs
    A[:, 1, 2] = A[:, 2, 1] = m_l * ell * sn
    A[:, 2, 2] = J_l + m_l * ell ** 2
    rhs = np.stack([-m_l * ell * sn * thd ** 2,
                    -m_l * ell * cs * thd ** 2 - W_h - m_l * g,
                    N * K_t * u_hip - b3_sign * b3 * thd - m_l * g * ell * sn], axis=1)
    xdd, ydd, thdd = np.linalg.solve(A, rhs[..., None])[..., 0].T
    Ladd = (gamma * u_leg - b1 * Lad - f1 * s(Lad) - k * (La + c_main) - k_p * (La + c_t)) / m_e
    return np.stack([xd, yd, thd, Lad, xdd, ydd, thdd, Ladd], axis=1)


def rk4(f, X, u_leg, u_hip, dt, n_sub=40, **kw):
    h = dt / n_sub
    for _ in range(n_sub):
        k1 = f(X, u_leg, u_hip, **kw)
        k2 = f(X + 0.5 * h * k1, u_leg, u_hip, **kw)
        k3 = f(X + 0.5 * h * k2, u_leg, u_hip, **kw)
        k4 = f(X + h * k3, u_leg, u_hip, **kw)
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return X


STANCE_COLS = ("theta", "L", "La", "thetad", "Ld", "Lad")
FLIGHT_COLS = ("x", "y", "theta", "La", "xd", "yd", "thetad", "Lad")


@pytest.fixture(scope="module")
def ticks():
    cfg = load("apex_height.yaml", "commands.hops=6")
    assert cfg.plant_params() == cfg.robot and cfg.robot == TP  # the plant is Table I, no mismatch
    warm_up(cfg)
    sink = MemorySink()
    res = run_hops(cfg, make_sim_robot(cfg), sink)
    assert res.status == "completed"
    tr = sink.trace_array
    dt = 1.0 / cfg.controller.rate_hz
    a, b = tr[:-1], tr[1:]
    # pairs of consecutive ticks without a contact change in between
    same = (a[:, COL["phase"]] == b[:, COL["phase"]]) & np.isclose(b[:, COL["t"]] - a[:, COL["t"]], dt)
    return a[same], b[same], dt


def _one_tick(a, b, dt, phase, cols, f, **kw):
    sel = a[:, COL["phase"]] == phase
    idx = [COL[c] for c in cols]
    X0, X1 = a[sel][:, idx], b[sel][:, idx]
    pred = rk4(f, X0, a[sel][:, COL["u_leg"]], a[sel][:, COL["u_hip"]], dt, **kw)
    return np.abs(pred - X1).max(axis=0), len(X0)


# Largest one-tick disagreement measured between the plant (RK4, 2 substeps per 1 ms tick) and
# these equations, per state component (the assertion prints them on failure). The
# SEA and leg rates are the loosest: the smoothed Coulomb friction is steep near zero speed.
MEASURED = {
    1: dict(theta=1.3e-13, L=3.3e-11, La=7.3e-11, thetad=8.8e-11, Ld=4.4e-8, Lad=6.7e-8),
    0: dict(x=1e-14, y=1e-14, theta=7.5e-13, La=1.8e-10, xd=3e-13, yd=4.3e-13, thetad=1.7e-11, Lad=2.7e-7),
}
# 3x the measured figure, but not below what round-off alone can reach
FLOOR = dict(theta=1e-12, L=1e-12, La=1e-12, x=1e-12, y=1e-12, thetad=1e-10, Ld=1e-10, Lad=1e-10, xd=1e-10,
             yd=1e-10)
TOL = {ph: {c: max(3 * v, FLOOR[c]) for c, v in m.items()} for ph, m in MEASURED.items()}
CASES = [(1, STANCE_COLS, stance_f), (0, FLIGHT_COLS, flight_f)]


@pytest.mark.parametrize("phase, cols, f", CASES, ids=["stance", "flight"])
def test_each_tick_follows_the_hand_written_equations(ticks, phase, cols, f):
    a, b, dt = ticks
    err, n = _one_tick(a, b, dt, phase, cols, f)
    assert n > 6 * 100
    over = {c: (e, TOL[phase][c]) for c, e in zip(cols, err) if not e < TOL[phase][c]}
    assert not over, f"(residual, bound) per component: {over}"


@pytest.mark.parametrize("phase, cols, f", CASES, ids=["stance", "flight"])
def test_the_check_sees_a_flipped_hip_friction(ticks, phase, cols, f):
    # the same comparison with b3's sign flipped in the hand-written equations fails by far:
    # the check is sensitive to a derivation error of that size in either phase
    a, b, dt = ticks
    err, _ = _one_tick(a, b, dt, phase, cols, f, b3_sign=-1.0)
    assert err[cols.index("thetad")] > 1e3 * TOL[phase]["thetad"]
