"""Compliant ground in frankctl's own plant (``ground.contact: compliant``; docs/model.md,
"Compliant ground").

The foot is free: the plant integrates the free-foot model of ``_contact_equations`` (derived in
frankctl/model/derive.py from the same Lagrangian as the pinned-foot stance and the flight),
q = (x, y, theta, L, La), with the ground's force on the foot applied through the foot's
Jacobian. There is no impact map at touch-down or take-off: they are where the normal force
starts and ends. The leg's stop at L0 is the flight model's: with the leg on it the plant runs
the locked model (L = L0); the leg leaves it when the free model's L'' at the stop is negative,
and reaches it again through the stop's impact (momenta conjugate to x, y, theta, La kept, L
stops), located inside the substep as the rigid plant locates its events.

The ground law (gp = ground parameters, ``GP_*``), on the penetration delta = ground_y - foot_y:
- normal: F_n = max(0, K*delta + B*delta') for delta > 0, else 0 (a linear spring-damper that
  never pulls);
- tangential: a spring-damper of the same K and B between the foot and an anchor on the ground
  where the foot first touched, F_t = -K*(foot_x - anchor) - B*foot_x', clipped to |F_t| <= mu*F_n
  (Coulomb). While |F_t| < mu*F_n the foot sticks (it moves only by the tangential spring's
  stretch, |F_t|/K); after each substep, when the spring's own force K*|foot_x - anchor| exceeds
  mu*F_n the anchor is moved to where it equals mu*F_n: the foot slips. The anchor is forgotten when
  the normal force ends.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from frankctl.model import _contact_equations as ce
from frankctl.params import P_L0, P_u_max

# compliant plant state cs: time, leg on its stop (1) or free, the tangential spring's anchor and
# whether it is set, the last ground force (normal, tangential), the path slid, the leg's speed
# when it last reached its stop
CS_T, CS_LOCKED, CS_ANCHOR, CS_TOUCH, CS_FN, CS_FT, CS_SLIDE, CS_LD_STOP = range(8)
CS_X = 8             # 10 states: x, y, theta, L, La, xd, yd, thetad, Ld, Lad
CS_LEN = CS_X + 10
# how far above the ground a foot that has just touched down still counts as on it [m]: the
# touch-down's location leaves it within rounding of the surface
TOUCH_TOL_M = 1e-9
# ground parameters gp
GP_K, GP_B, GP_MU, GP_Y = range(4)
GP_LEN = 4


@njit(cache=True, inline="always")
def ground_force(fx, fy, fxd, fyd, anchor, touch, gp):
    """(F_t, F_n) of the ground on a foot at (fx, fy) moving at (fxd, fyd) [N]; ``touch`` = 0: no
    anchor yet (the foot has just arrived), the tangential spring starts unstretched at fx."""
    delta = gp[GP_Y] - fy
    # a touch-down is located to the step (compliant_tick), so the foot then stands at delta = 0
    # to rounding: with the contact begun (touch), its damping acts from that instant
    if delta <= 0.0 and (touch == 0.0 or delta < -TOUCH_TOL_M):
        return 0.0, 0.0
    fn = gp[GP_K] * delta - gp[GP_B] * fyd
    if fn <= 0.0:
        return 0.0, 0.0
    a = anchor if touch != 0.0 else fx
    ft = -gp[GP_K] * (fx - a) - gp[GP_B] * fxd
    lim = gp[GP_MU] * fn
    if ft > lim:
        ft = lim
    elif ft < -lim:
        ft = -lim
    return ft, fn


@njit(cache=True, inline="always")
def field(X, locked, u_leg, u_hip, anchor, touch, p, gp, out):
    """X' of the free-foot model (locked: the leg on its stop, L' = L'' = 0) into ``out``."""
    fx, fy, fxd, fyd = ce.contact_foot(X[0], X[1], X[2], X[3], X[5], X[6], X[7], X[8], p)
    ft, fn = ground_force(fx, fy, fxd, fyd, anchor, touch, gp)
    for i in range(5):
        out[i] = X[5 + i]
    if locked != 0.0:
        xdd, ydd, thdd, Ladd = ce.contact_accel_locked(X[0], X[1], X[2], X[4], X[5], X[6], X[7], X[9],
                                                        ft, fn, u_leg, u_hip, p)
        out[3], out[5], out[6], out[7], out[8], out[9] = 0.0, xdd, ydd, thdd, 0.0, Ladd
    else:
        xdd, ydd, thdd, Ldd, Ladd = ce.contact_accel_free(X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7],
                                                           X[8], X[9], ft, fn, u_leg, u_hip, p)
        out[5], out[6], out[7], out[8], out[9] = xdd, ydd, thdd, Ldd, Ladd


@njit(cache=True)
def rk4(X, locked, u_leg, u_hip, anchor, touch, h, p, gp, k1, k2, k3, k4, tmp, out):
    """One classical RK4 step of ``field`` from X into ``out`` (the anchor held over the step)."""
    field(X, locked, u_leg, u_hip, anchor, touch, p, gp, k1)
    for i in range(10):
        tmp[i] = X[i] + 0.5 * h * k1[i]
    field(tmp, locked, u_leg, u_hip, anchor, touch, p, gp, k2)
    for i in range(10):
        tmp[i] = X[i] + 0.5 * h * k2[i]
    field(tmp, locked, u_leg, u_hip, anchor, touch, p, gp, k3)
    for i in range(10):
        tmp[i] = X[i] + h * k3[i]
    field(tmp, locked, u_leg, u_hip, anchor, touch, p, gp, k4)
    for i in range(10):
        out[i] = X[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, inline="always")
def foot_height(X, p):
    """The foot's height [m] of the state X."""
    return X[1] - X[3] * math.cos(X[2])


GUARD_FOOT, GUARD_STOP = 0, 1  # _locate's events: the foot meets the ground; the leg reaches its stop


@njit(cache=True, inline="always")
def _guard(X, which, p, gp):
    """The event's function of X, zero at the event: the foot's height over the ground, or L - L0 [m]."""
    return foot_height(X, p) - gp[GP_Y] if which == GUARD_FOOT else X[3] - p[P_L0]


@njit(cache=True)
def _locate(X, locked, u_leg, u_hip, anchor, touch, h, g0, g1, which, p, gp, k1, k2, k3, k4, tmp, Xn):
    """Regula falsi on the step length for the event inside a step of h [s] whose guard goes from
    g0 to g1: returns the length [s] to the event and leaves the state there in Xn."""
    a, b, ga, gb = 0.0, h, g0, g1
    m = h
    for _ in range(40):
        m = a - ga * (b - a) / (gb - ga)
        if not (a < m < b):
            m = 0.5 * (a + b)
        rk4(X, locked, u_leg, u_hip, anchor, touch, m, p, gp, k1, k2, k3, k4, tmp, Xn)
        gm = _guard(Xn, which, p, gp)
        if gm == 0.0 or b - a < 1e-12:
            break
        if (gm > 0.0) == (ga > 0.0):
            a, ga = m, gm
        else:
            b, gb = m, gm
    return m


@njit(cache=True)
def leaves_stop(X, u_leg, u_hip, anchor, touch, p, gp):
    """True when the leg on its stop would compress: the free model's L'' there is negative."""
    fx, fy, fxd, fyd = ce.contact_foot(X[0], X[1], X[2], p[P_L0], X[5], X[6], X[7], 0.0, p)
    ft, fn = ground_force(fx, fy, fxd, fyd, anchor, touch, gp)
    r = ce.contact_accel_free(X[0], X[1], X[2], p[P_L0], X[4], X[5], X[6], X[7], 0.0, X[9], ft, fn,
                              u_leg, u_hip, p)
    return r[3] < 0.0


@njit(cache=True)
def compliant_tick(cs, u_leg, u_hip, dt, n_sub, p, gp):
    """Advance the compliant plant one control period under held currents [A] (clipped to u_max)."""
    u_max = p[P_u_max]
    u_leg = min(max(u_leg, -u_max), u_max)
    u_hip = min(max(u_hip, -u_max), u_max)
    k1, k2, k3, k4, tmp = np.empty(10), np.empty(10), np.empty(10), np.empty(10), np.empty(10)
    Xn = np.empty(10)
    X = cs[CS_X:CS_X + 10]
    L0 = p[P_L0]
    h_nom = dt / n_sub
    remaining = dt
    while remaining > 1e-15:
        h = min(h_nom, remaining)
        if cs[CS_LOCKED] != 0.0 and leaves_stop(X, u_leg, u_hip, cs[CS_ANCHOR], cs[CS_TOUCH], p, gp):
            cs[CS_LOCKED] = 0.0
            X[3], X[8] = L0, 0.0
        locked = cs[CS_LOCKED]
        rk4(X, locked, u_leg, u_hip, cs[CS_ANCHOR], cs[CS_TOUCH], h, p, gp, k1, k2, k3, k4, tmp, Xn)
        m = h
        touchdown = False
        if cs[CS_TOUCH] == 0.0:
            g0 = foot_height(X, p) - gp[GP_Y]
            g1 = foot_height(Xn, p) - gp[GP_Y]
            if g0 > 0.0 and g1 <= 0.0:
                # the foot strikes inside the step: the damping's force starts there at B*delta',
                # a jump RK4 must not step across
                m = _locate(X, locked, u_leg, u_hip, cs[CS_ANCHOR], cs[CS_TOUCH], h, g0, g1, GUARD_FOOT, p, gp,
                            k1, k2, k3, k4, tmp, Xn)
                touchdown = True
        if touchdown:
            fx, _, _, _ = ce.contact_foot(Xn[0], Xn[1], Xn[2], Xn[3], Xn[5], Xn[6], Xn[7], Xn[8], p)
            cs[CS_ANCHOR], cs[CS_TOUCH] = fx, 1.0
        elif locked == 0.0 and Xn[3] >= L0 and Xn[8] > 0.0:
            # the leg reaches its stop inside the step
            m = _locate(X, locked, u_leg, u_hip, cs[CS_ANCHOR], cs[CS_TOUCH], h, X[3] - L0, Xn[3] - L0, GUARD_STOP,
                        p, gp, k1, k2, k3, k4, tmp, Xn)
            cs[CS_LD_STOP] = Xn[8]
            xd, yd = ce.contact_stop(Xn[2], Xn[5], Xn[6], Xn[8], p)
            Xn[3], Xn[5], Xn[6], Xn[8] = L0, xd, yd, 0.0
            cs[CS_LOCKED] = 1.0
        if locked != 0.0:
            Xn[3], Xn[8] = L0, 0.0
        fx, fy, fxd, fyd = ce.contact_foot(Xn[0], Xn[1], Xn[2], Xn[3], Xn[5], Xn[6], Xn[7], Xn[8], p)
        ft, fn = ground_force(fx, fy, fxd, fyd, cs[CS_ANCHOR], cs[CS_TOUCH], gp)
        if fn > 0.0:
            if cs[CS_TOUCH] == 0.0:
                cs[CS_ANCHOR], cs[CS_TOUCH] = fx, 1.0
            else:
                cs[CS_SLIDE] += abs(fxd) * m  # the path the foot's point moved over the ground
            s = fx - cs[CS_ANCHOR]
            lim = gp[GP_MU] * fn / gp[GP_K]
            if s > lim:     # slip: the anchor follows the foot to the cone's edge
                cs[CS_ANCHOR] = fx - lim
            elif s < -lim:
                cs[CS_ANCHOR] = fx + lim
        else:
            cs[CS_TOUCH] = 0.0
        cs[CS_FN], cs[CS_FT] = fn, ft
        for i in range(10):
            X[i] = Xn[i]
        remaining -= m
    cs[CS_T] += dt


@njit(cache=True)
def ground_energy(cs, p, gp):
    """Energy stored in the ground's normal and tangential springs [J]."""
    X = cs[CS_X:CS_X + 10]
    fx, fy, _, _ = ce.contact_foot(X[0], X[1], X[2], X[3], X[5], X[6], X[7], X[8], p)
    delta = gp[GP_Y] - fy
    if delta <= 0.0:
        return 0.0
    s = fx - cs[CS_ANCHOR] if cs[CS_TOUCH] != 0.0 else 0.0
    return 0.5 * gp[GP_K] * (delta * delta + s * s)


class CompliantPlant:
    """frankctl's own plant with the foot free on a compliant ground, advanced one control period
    at a time: the interface of the MuJoCo plant (``sim.mujoco_plant.MujocoPlant``), so the same
    robot loop and per-hop record (``MujocoHop``) run on it and the two grade alike."""

    def __init__(self, p, stiffness_N_per_m: float, damping_Ns_per_m: float, mu: float, dt_s: float,
                 substeps: int):
        self.p = p
        self.parr = p.to_array()
        self.gp = np.array([stiffness_N_per_m, damping_Ns_per_m, mu, 0.0])
        self.dt = dt_s
        self.n_sub = int(substeps)
        self.cs = np.zeros(CS_LEN)
        self.in_contact = False

    def set_flight_state(self, Xf: np.ndarray, t0: float = 0.0) -> None:
        """Put the robot at a flight state Xf = (x, y, theta, La, xd, yd, thetad, Lad), leg on its stop."""
        x, y, th, La, xd, yd, thd, Lad = (float(v) for v in Xf)
        self.cs[:] = 0.0
        self.cs[CS_T] = t0
        self.cs[CS_LOCKED] = 1.0
        self.cs[CS_X:CS_X + 10] = (x, y, th, self.p.L0, La, xd, yd, thd, 0.0, Lad)

    def set_ground(self, y: float) -> None:
        self.gp[GP_Y] = y

    @property
    def t(self) -> float:
        return float(self.cs[CS_T])

    def state(self) -> tuple[float, ...]:
        """(theta, L, La, x, y, xd, yd, thetad, Ld, Lad)."""
        x, y, th, L, La, xd, yd, thd, Ld, Lad = (float(v) for v in self.cs[CS_X:CS_X + 10])
        return th, L, La, x, y, xd, yd, thd, Ld, Lad

    def foot(self) -> tuple[float, float, float, float]:
        X = self.cs[CS_X:CS_X + 10]
        return ce.contact_foot(X[0], X[1], X[2], X[3], X[5], X[6], X[7], X[8], self.parr)

    def contact(self) -> tuple[float, float, float, float]:
        """(normal force [N], tangential force [N], foot x [m], the foot's sliding speed [m/s])."""
        fx, _, fxd, _ = self.foot()
        fn = float(self.cs[CS_FN])
        self.in_contact = fn > 0.0
        return fn, float(self.cs[CS_FT]), fx, abs(fxd) if self.in_contact else 0.0

    def foot_bottom_z(self) -> float:
        return float(self.foot()[1])

    def energy(self) -> float:
        """Mechanical energy [J]: the free-foot model's T + V and the ground's springs."""
        X = self.cs[CS_X:CS_X + 10]
        e = ce.contact_energy(X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8], X[9], self.parr)
        return float(e + ground_energy(self.cs, self.parr, self.gp))

    def step(self, u_leg: float, u_hip: float) -> None:
        """One control period under held current setpoints [A]."""
        compliant_tick(self.cs, float(u_leg), float(u_hip), self.dt, self.n_sub, self.parr, self.gp)


def compliant_substeps(dt_s: float, substeps: int, stiffness_N_per_m: float, damping_Ns_per_m: float,
                       m_l: float) -> int:
    """Substeps a control period for the compliant plant: at least ``sim.substeps``, and enough
    that the ground's mode on the leg's mass (omega = sqrt(K/m_l)) and its damping rate B/m_l
    are resolved, h * max(omega, B/m_l) <= 0.2 (RK4's error there is below 1e-4 of a period)."""
    rate = max(math.sqrt(stiffness_N_per_m / m_l), damping_Ns_per_m / m_l)
    return max(int(substeps), int(math.ceil(dt_s * rate / 0.2)))


def compliant_robot(p, stiffness_N_per_m: float, damping_Ns_per_m: float, sc: np.ndarray, sg: np.ndarray,
                    ground: np.ndarray, rng: np.random.Generator, substeps: int):
    """The compliant plant as a robot of the hop loop: MuJoCo's robot loop (``MujocoRobot``: the
    same sensor model, contact switch above 5 N, and per-hop record) on this plant, with the
    friction coefficient robot.ground_mu."""
    from frankctl.sim.mujoco_plant import MujocoRobot
    from frankctl.sim import plant as pl

    dt = float(sg[pl.SG_DT])
    n_sub = compliant_substeps(dt, substeps, stiffness_N_per_m, damping_Ns_per_m, p.m_l)
    plant = CompliantPlant(p, stiffness_N_per_m, damping_Ns_per_m, p.ground_mu, dt, n_sub)
    return MujocoRobot(p, None, sc, sg, ground, rng, plant=plant)
