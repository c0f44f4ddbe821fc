"""Symbolic derivation of FRANK's equations of motion and PFL terms (sympy).

Run ``python -m frankctl.model.derive`` to regenerate ``_equations.py``. Nothing in that module
is typed by hand: the Lagrangians below (docs/spec/model.md) are the single source, and
``tests/model/test_equations.py`` checks the generated code against a fresh derivation.

Stance: q = (theta, L, La), foot pinned. Flight: q = (x, y, theta, La) with the leg on its stop
(L = L0). The 4th-order PFL terms follow from differentiating the leg-length acceleration twice
along the vector field: L'''' = beta*u_leg + eps(X). Time derivatives of u_hip are neglected, as
in the paper (the hip is passive in stance).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from frankctl.params import P_NAMES

PAR = {name: sp.Symbol(name, real=True) for name in P_NAMES}
th, L, La, thd, Ld, Lad = sp.symbols("th L La thd Ld Lad", real=True)
x, y, xd, yd = sp.symbols("x y xd yd", real=True)
u_leg, u_hip = sp.symbols("u_leg u_hip", real=True)


def s_fric(v):
    """Smoothed sign, s(v) = (2/pi) atan(v/mu): the paper's differentiable Coulomb model."""
    return 2 / sp.pi * sp.atan(v / PAR["mu"])


def _lagrange(T, V, Q, q, qd):
    """Accelerations qdd solving d/dt dT/dqd - dT/dq + dV/dq = Q."""
    M = sp.Matrix([[sp.diff(T, a, b) for b in qd] for a in qd])
    dTdqd = sp.Matrix([sp.diff(T, a) for a in qd])
    # d/dt(dT/dqd) = M qdd + (d(dT/dqd)/dq) qd
    rest = dTdqd.jacobian(sp.Matrix(q)) * sp.Matrix(qd)
    rhs = sp.Matrix(Q) - rest + sp.Matrix([sp.diff(T, a) for a in q]) - sp.Matrix([sp.diff(V, a) for a in q])
    # The mass matrices here are diagonal (stance) or small (flight): LU solve stays compact.
    return [sp.simplify(e) if M.is_diagonal() else e for e in M.LUsolve(rhs)], M


def stance_model(reduced: bool = False):
    """Stance Lagrangian pieces. ``reduced`` freezes theta = 0 (the paper's Section IV model)."""
    p = PAR
    J_leg = p["J_l"] + p["m_l"] * p["d_l"] ** 2
    delta = La - L + p["L0"] + p["c_main"]
    T = sp.Rational(1, 2) * p["M_h"] * (Ld**2 + L**2 * thd**2) + sp.Rational(1, 2) * J_leg * thd**2 \
        + sp.Rational(1, 2) * p["m_e"] * Lad**2
    V = (p["W_h"] * L + p["m_l"] * p["g"] * p["d_l"]) * sp.cos(th) + sp.Rational(1, 2) * p["k"] * delta**2 \
        + sp.Rational(1, 2) * p["k_p"] * (La + p["c_tension"]) ** 2
    Q = [p["N"] * p["K_t"] * u_hip - p["b3"] * thd,
         -p["b2"] * Ld - p["f2"] * s_fric(Ld),
         p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * s_fric(Lad)]
    qdd, M = _lagrange(T, V, Q, [th, L, La], [thd, Ld, Lad])
    if reduced:
        zero = {th: 0, thd: 0}
        qdd = [sp.Integer(0), qdd[1].subs(zero), qdd[2].subs(zero)]
    return T, V, qdd


def flight_model():
    """Flight Lagrangian pieces, q = (x, y, theta, La), leg held at L0 by its stop."""
    p = PAR
    e_r = sp.Matrix([sp.sin(th), sp.cos(th)])
    hip = sp.Matrix([x, y])
    leg_com = hip - (p["L0"] - p["d_l"]) * e_r
    q, qd = [x, y, th, La], [xd, yd, thd, Lad]
    v_lc = leg_com.jacobian(sp.Matrix(q)) * sp.Matrix(qd)
    T = sp.Rational(1, 2) * p["M_h"] * (xd**2 + yd**2) + sp.Rational(1, 2) * p["m_l"] * (v_lc.T * v_lc)[0] \
        + sp.Rational(1, 2) * p["J_l"] * thd**2 + sp.Rational(1, 2) * p["m_e"] * Lad**2
    V = p["W_h"] * y + p["m_l"] * p["g"] * leg_com[1] + sp.Rational(1, 2) * p["k"] * (La + p["c_main"]) ** 2 \
        + sp.Rational(1, 2) * p["k_p"] * (La + p["c_tension"]) ** 2
    Q = [0, 0, p["N"] * p["K_t"] * u_hip - p["b3"] * thd, p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * s_fric(Lad)]
    qdd, _ = _lagrange(T, V, Q, q, qd)
    return T, V, [sp.simplify(e) for e in qdd]


# Sec. IV prints the reduced model's L-equation with the body mass and weight, m_s and m_s*g,
# where the boom model has M_h and W_h; its friction term -(2 f2/pi) atan(Ld/mu) is printed
# outside the 1/m_s, which cannot be (f2 is a force, the rest an acceleration), so it is read
# inside, as the Lagrangian gives it.
PRINTED_REDUCED = {PAR["M_h"]: PAR["m_s"], PAR["W_h"]: PAR["m_s"] * PAR["g"]}


def pfl_terms(reduced: bool = False, printed: bool = False):
    """(beta, eps, Ldd, Lddd) with L'''' = beta*u_leg + eps along the stance vector field.

    ``printed`` (with ``reduced``): Sec. IV's masses as printed, m_s and m_s*g for M_h and W_h.
    """
    _, _, qdd = stance_model(reduced)
    if printed:
        assert reduced, "only the reduced construction is printed with m_s and g"
        qdd = [e.subs(PRINTED_REDUCED) for e in qdd]
    X = [th, L, La, thd, Ld, Lad]
    Xdot = [thd, Ld, Lad, qdd[0], qdd[1], qdd[2]]
    if reduced:
        X, Xdot = X[1:3] + X[4:], Xdot[1:3] + Xdot[4:]
    Ldd = qdd[1]
    Lddd = sum(sp.diff(Ldd, a) * b for a, b in zip(X, Xdot))
    Ldddd = sp.expand(sum(sp.diff(Lddd, a) * b for a, b in zip(X, Xdot)))
    beta = sp.simplify(sp.diff(Ldddd, u_leg))
    eps = Ldddd.subs(u_leg, 0)
    return beta, eps, Ldd, Lddd


def stance_grf():
    """Ground reaction force on the foot, (F_t, F_n) = d/dt(momentum) + weights [N].

    Written in terms of the accelerations so the integrator's own thdd, Ldd are reused.
    """
    p = PAR
    thdd, Ldd = sp.symbols("thdd Ldd", real=True)
    e_r = sp.Matrix([sp.sin(th), sp.cos(th)])
    e_t = sp.Matrix([sp.cos(th), -sp.sin(th)])
    a_h = (Ldd - L * thd**2) * e_r + (L * thdd + 2 * Ld * thd) * e_t
    a_lc = p["d_l"] * thdd * e_t - p["d_l"] * thd**2 * e_r
    F = p["M_h"] * a_h + p["m_l"] * a_lc + sp.Matrix([0, p["W_h"] + p["m_l"] * p["g"]])
    return [F[0], F[1]], (thdd, Ldd)


# --- The boom as it is (robot.boom_model: geometric; docs/model.md, "The boom as it is") -----------
# The boom is a rod of length L_B and mass m_B pivoting at height y_pivot; the body sits at its tip,
# so the hip moves on a sphere: pitch psi with y = y_pivot + L_B*sin(psi), yaw phi with x = L_B*phi
# (the boom encoders' coordinates, docs/protocol.md §5). Rod and body have the kinetic energy
# 1/2*(m_s + m_B/3)*L_B^2*(psid^2 + cos(psi)^2*phid^2) = 1/2*M_h*(cos(psi)^2*xd^2 + yd^2/cos(psi)^2)
# and the potential (m_s + m_B/2)*g*L_B*sin(psi) = W_h*(y - y_pivot): the effective model's M_h, W_h
# with cos(psi) = 1. The leg swings in the plane normal to the boom at the hip's radius
# L_B*cos(psi), so a tangential distance d there is d/cos(psi) in x. Left out (each below 0.05 % of
# the hip's mass or of g at FRANK's |psi| <= 5 deg): the leg's radial speed, the yaw rate's
# rotation of the leg, and the foot's radial offset as the hip's radius changes in stance.
fx, fy, fxd, fyd = sp.symbols("foot_x foot_y fxd fyd", real=True)


def boom_cos2(y_hip):
    """cos(psi)^2 of the boom's pitch for a hip at height y_hip [m]."""
    return 1 - ((y_hip - PAR["y_pivot"]) / PAR["L_B"]) ** 2


def _boom_T(x_h, y_h, x_lc, y_lc, q, qd):
    """Kinetic energy of hip (on the sphere), leg (swinging at the hip's radius) and SEA."""
    p = PAR
    c2 = boom_cos2(y_h)
    J = sp.Matrix([x_h, y_h, x_lc, y_lc]).jacobian(sp.Matrix(q)) * sp.Matrix(qd)
    return (sp.Rational(1, 2) * p["M_h"] * (c2 * J[0] ** 2 + J[1] ** 2 / c2)
            + sp.Rational(1, 2) * p["m_l"] * (c2 * J[2] ** 2 + J[3] ** 2)
            + sp.Rational(1, 2) * p["J_l"] * thd ** 2 + sp.Rational(1, 2) * p["m_e"] * Lad ** 2)


def boom_ext_geometry():
    """Hip and leg centre of mass from the foot (foot_x, foot_y) and (theta, L)."""
    p = PAR
    y_h = fy + L * sp.cos(th)
    c = sp.sqrt(boom_cos2(y_h))
    return fx + L * sp.sin(th) / c, y_h, fx + p["d_l"] * sp.sin(th) / c, fy + p["d_l"] * sp.cos(th)


def boom_ext_T():
    """Kinetic energy in the extended coordinates (foot_x, foot_y, theta, L, La): the impacts' metric."""
    q, qd = [fx, fy, th, L, La], [fxd, fyd, thd, Ld, Lad]
    return _boom_T(*boom_ext_geometry(), q, qd), q, qd


def _springs():
    p = PAR
    return sp.Rational(1, 2) * p["k"] * (La - L + p["L0"] + p["c_main"]) ** 2 \
        + sp.Rational(1, 2) * p["k_p"] * (La + p["c_tension"]) ** 2


def stance_model_geometric():
    """Stance with the boom as it is, foot pinned. The stance state carries no foothold height,
    so psi is taken with the foothold at y = 0 (level ground; docs/model.md)."""
    p = PAR
    x_h, y_h, x_lc, y_lc = (e.subs(fy, 0) for e in boom_ext_geometry())
    q, qd = [th, L, La], [thd, Ld, Lad]
    T = _boom_T(x_h, y_h, x_lc, y_lc, q, qd)
    V = p["W_h"] * y_h + p["m_l"] * p["g"] * y_lc + _springs()
    Q = [p["N"] * p["K_t"] * u_hip - p["b3"] * thd,
         -p["b2"] * Ld - p["f2"] * s_fric(Ld),
         p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * s_fric(Lad)]
    qdd, _ = _lagrange(T, V, Q, q, qd)
    return T, V, qdd


def flight_model_geometric():
    """Flight with the boom as it is, q = (x, y, theta, La), leg on its stop."""
    p = PAR
    c = sp.sqrt(boom_cos2(y))
    x_lc, y_lc = x - (p["L0"] - p["d_l"]) * sp.sin(th) / c, y - (p["L0"] - p["d_l"]) * sp.cos(th)
    q, qd = [x, y, th, La], [xd, yd, thd, Lad]
    T = _boom_T(x, y, x_lc, y_lc, q, qd)
    V = p["W_h"] * y + p["m_l"] * p["g"] * y_lc + sp.Rational(1, 2) * p["k"] * (La + p["c_main"]) ** 2 \
        + sp.Rational(1, 2) * p["k_p"] * (La + p["c_tension"]) ** 2
    Q = [0, 0, p["N"] * p["K_t"] * u_hip - p["b3"] * thd, p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * s_fric(Lad)]
    qdd, _ = _lagrange(T, V, Q, q, qd)
    return T, V, qdd


def boom_stance_hip():
    """(x, y, xd, yd) of the hip in stance from (theta, L, thetad, Ld) and the foothold."""
    x_h, y_h, _, _ = boom_ext_geometry()
    q, qd = [th, L], [thd, Ld]
    v = sp.Matrix([x_h, y_h]).jacobian(sp.Matrix(q)) * sp.Matrix(qd)
    return [x_h, y_h, v[0], v[1]]


def boom_touchdown():
    """Flight -> stance: (foot_x, thetad+, Ld+). The ground's impulse acts on the foot alone, so the
    momenta conjugate to theta and L (extended metric) are kept; the foot then stands still."""
    p = PAR
    T, q, qd = boom_ext_T()
    M = sp.Matrix([[sp.diff(T, a, b) for b in qd[:4]] for a in qd[:4]])
    x_h, y_h, _, _ = boom_ext_geometry()
    at = {L: p["L0"], fy: y - p["L0"] * sp.cos(th)}
    # the foot's velocity before the strike from the hip's (L held on its stop, Ld = 0)
    fyd_pre = yd + p["L0"] * sp.sin(th) * thd
    fxd_pre = xd - sp.diff(x_h, fy).subs(at) * fyd_pre - sp.diff(x_h, th).subs(at) * thd
    v_pre = sp.Matrix([fxd_pre, fyd_pre, thd, 0])
    Ma = M.subs(at)
    mom = Ma[2:4, :] * v_pre
    post = Ma[2:4, 2:4].LUsolve(mom)
    foot_x = x - (p["L0"] * sp.sin(th) / sp.sqrt(boom_cos2(y)))
    return [foot_x, post[0], post[1]]


def boom_takeoff():
    """Stance -> flight at the leg's stop: (x, y, xd, yd). The stop's impulse acts along L alone,
    so the momenta conjugate to foot_x, foot_y and theta are kept, and L stops (Ld+ = 0)."""
    p = PAR
    T, q, qd = boom_ext_T()
    M = sp.Matrix([[sp.diff(T, a, b) for b in qd[:4]] for a in qd[:4]]).subs(L, p["L0"])
    mom = M[0:3, 2:4] * sp.Matrix([thd, Ld])
    fxd_p, fyd_p, thd_p = M[0:3, 0:3].LUsolve(mom)
    x_h, y_h, _, _ = boom_ext_geometry()
    vq = sp.Matrix([fxd_p, fyd_p, thd_p, 0])
    J = sp.Matrix([x_h, y_h]).jacobian(sp.Matrix(q[:4])).subs(L, p["L0"])
    v = J * vq
    return [x_h.subs(L, p["L0"]), y_h.subs(L, p["L0"]), v[0], v[1], thd_p]


def boom_energies():
    """Stance energy (absolute, foothold at foot_y) and flight energy of the geometric boom [J]."""
    p = PAR
    T, q, qd = boom_ext_T()
    x_h, y_h, x_lc, y_lc = boom_ext_geometry()
    Vs = p["W_h"] * y_h + p["m_l"] * p["g"] * y_lc + _springs()
    Es = (T + Vs).subs({fxd: 0, fyd: 0})
    Tf, Vf, _ = flight_model_geometric()
    return Es, Tf + Vf



# --- Compliant ground (ground.contact: compliant; docs/model.md, "Compliant ground") -------------
# The foot is free: hip (x, y), leg angle theta, leg length L and SEA La, the leg's mass at d_l from
# the foot as in stance, the foot a massless point at L from the hip. The Lagrangian is the stance
# and flight one; it is written in the coordinates of the hip-and-leg centre of mass G, where the
# mass matrix is diagonal (T = 1/2 M (xG'^2 + yG'^2) + 1/2 m_r (L'^2 + (L - d_l)^2 theta'^2)
# + 1/2 J_l theta'^2 + 1/2 m_e La'^2, M = M_h + m_l, m_r = M_h m_l / M), then mapped back to the
# hip. The ground's force (F_x, F_y) on the foot enters through the foot's Jacobian, Q_i +=
# (d foot/d q_i) . F; its law (a spring-damper on the penetration, Coulomb friction with a slip
# limit) is the plant's (frankctl/sim/compliant.py). With the leg on its stop (L = L0) the same
# Lagrangian is the flight model plus the foot force; with the foot pinned, the stance model.
Fx, Fy = sp.symbols("Fx Fy", real=True)
xg, yg, xgd, ygd = sp.symbols("xg yg xgd ygd", real=True)


def _contact_coords(L_leg):
    """(a, r, hip, foot) in G's coordinates: a = m_l / M, r = L - d_l, the hip a*r*e_r above G."""
    p = PAR
    a = p["m_l"] / (p["M_h"] + p["m_l"])
    r = L_leg - p["d_l"]
    e_r = sp.Matrix([sp.sin(th), sp.cos(th)])
    hip = sp.Matrix([xg, yg]) + a * r * e_r
    return a, r, hip, hip - L_leg * e_r


def contact_lagrangian(locked: bool):
    """(T, V, Q, q, qd) of the free-foot model in G's coordinates; ``locked``: the leg on its stop."""
    p = PAR
    L_leg = p["L0"] if locked else L
    a, r, hip, foot = _contact_coords(L_leg)
    m_r = p["M_h"] * p["m_l"] / (p["M_h"] + p["m_l"])
    q = [xg, yg, th, La] if locked else [xg, yg, th, L, La]
    qd = [xgd, ygd, thd, Lad] if locked else [xgd, ygd, thd, Ld, Lad]
    T = sp.Rational(1, 2) * (p["M_h"] + p["m_l"]) * (xgd**2 + ygd**2) \
        + sp.Rational(1, 2) * m_r * ((0 if locked else Ld**2) + r**2 * thd**2) \
        + sp.Rational(1, 2) * p["J_l"] * thd**2 + sp.Rational(1, 2) * p["m_e"] * Lad**2
    # the weights: W_h at the hip, m_l*g at the leg's centre of mass r*(1 - a) below G
    V = p["W_h"] * hip[1] + p["m_l"] * p["g"] * (yg - (1 - a) * r * sp.cos(th)) \
        + sp.Rational(1, 2) * p["k"] * (La - L_leg + p["L0"] + p["c_main"]) ** 2 \
        + sp.Rational(1, 2) * p["k_p"] * (La + p["c_tension"]) ** 2
    joint = {xg: 0, yg: 0, th: p["N"] * p["K_t"] * u_hip - p["b3"] * thd,
             L: -p["b2"] * Ld - p["f2"] * s_fric(Ld),
             La: p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * s_fric(Lad)}
    Jf = foot.jacobian(sp.Matrix(q))
    Q = [joint[c] + Jf[0, i] * Fx + Jf[1, i] * Fy for i, c in enumerate(q)]
    return T, V, Q, q, qd


def _to_hip(e, locked: bool):
    """An expression in G's coordinates in the hip's (x, y, xd, yd)."""
    a, r, _, _ = _contact_coords(PAR["L0"] if locked else L)
    rd = 0 if locked else Ld
    vx = a * (rd * sp.sin(th) + r * thd * sp.cos(th))
    vy = a * (rd * sp.cos(th) - r * thd * sp.sin(th))
    return e.subs({xg: x - a * r * sp.sin(th), yg: y - a * r * sp.cos(th), xgd: xd - vx, ygd: yd - vy})


def contact_model(locked: bool):
    """Hip-coordinate accelerations (xdd, ydd, thdd, [Ldd,] Ladd) under the foot force (Fx, Fy)."""
    T, V, Q, q, qd = contact_lagrangian(locked)
    qdd, M = _lagrange(T, V, Q, q, qd)
    assert M.is_diagonal()
    acc = dict(zip(q, qdd))
    a, r, _, _ = _contact_coords(PAR["L0"] if locked else L)
    Ldd = 0 if locked else acc[L]
    rdd_er = sp.Matrix([sp.sin(th), sp.cos(th)]) * (Ldd - r * thd**2) \
        + sp.Matrix([sp.cos(th), -sp.sin(th)]) * (r * acc[th] + (0 if locked else 2 * Ld * thd))
    hip_acc = sp.Matrix([acc[xg], acc[yg]]) + a * rdd_er
    out = [hip_acc[0], hip_acc[1], acc[th]] + ([] if locked else [acc[L]]) + [acc[La]]
    return [_to_hip(e, locked) for e in out]


def contact_stop():
    """The leg reaching its stop with the foot free: the stop's impulse acts along L alone, so the
    momenta conjugate to xG, yG, theta, La are kept (the mass matrix is diagonal: their rates are)
    and L stops: the hip loses a*Ld along the leg. Returns (xd+, yd+)."""
    a, _, _, _ = _contact_coords(L)
    return [xd - a * Ld * sp.sin(th), yd - a * Ld * sp.cos(th)]


def contact_foot():
    """Foot position and velocity (foot_x, foot_y, fxd, fyd) from the hip and the leg."""
    e_r = sp.Matrix([sp.sin(th), sp.cos(th)])
    foot = sp.Matrix([x, y]) - L * e_r
    q, qdot = [x, y, th, L], [xd, yd, thd, Ld]
    v = foot.jacobian(sp.Matrix(q)) * sp.Matrix(qdot)
    return [foot[0], foot[1], v[0], v[1]]


def contact_energy():
    """T + V of the free-foot model [J] in the hip's coordinates (potential from y = 0; the
    ground's own spring energy is the plant's ground law)."""
    T, V, _, _, _ = contact_lagrangian(False)
    return _to_hip(T + V, False)


def contact_functions() -> list[Generated]:
    """The compliant ground's functions (ground.contact: compliant), in _contact_equations.py."""
    C = ["x", "y", "th", "L", "La", "xd", "yd", "thd", "Ld", "Lad"]
    F = ["x", "y", "th", "La", "xd", "yd", "thd", "Lad"]
    return [
        Generated("contact_accel_free", C + ["Fx", "Fy", "u_leg", "u_hip"], contact_model(False),
                  "Free-foot accelerations (xdd, ydd, thdd, Ldd, Ladd) under the foot force (Fx, Fy) [N].",
                  inline=True),
        Generated("contact_accel_locked", F + ["Fx", "Fy", "u_leg", "u_hip"], contact_model(True),
                  "Accelerations (xdd, ydd, thdd, Ladd) with the leg on its stop, foot force (Fx, Fy) [N].",
                  inline=True),
        Generated("contact_stop", ["th", "xd", "yd", "Ld"], contact_stop(),
                  "The leg reaching its stop with the foot free: the hip's (xd+, yd+); Ld+ = 0, the rest kept."),
        Generated("contact_foot", ["x", "y", "th", "L", "xd", "yd", "thd", "Ld"], contact_foot(),
                  "Foot (foot_x, foot_y, fxd, fyd) [m, m/s] from the hip and the leg.", inline=True),
        Generated("contact_energy", C, [contact_energy()],
                  "Free-foot mechanical energy T + V [J], without the ground's spring."),
    ]

@dataclass
class Generated:
    name: str
    args: list[str]
    outputs: list[sp.Expr]
    doc: str
    # inlined where they are called: numba then keeps each RK4 stage in registers and LLVM
    # shares the parameter-only terms between the four stages (a nominal run 14 % faster)
    inline: bool = False


def all_functions() -> list[Generated]:
    """Every generated function: name, argument names, output expressions."""
    Ts, Vs, qdd_s = stance_model()
    Tf, Vf, qdd_f = flight_model()
    beta, eps, Ldd, Lddd = pfl_terms(False)
    beta_r, eps_r, Ldd_r, Lddd_r = pfl_terms(True)
    beta_p, eps_p, Ldd_p, Lddd_p = pfl_terms(True, printed=True)
    grf, _ = stance_grf()
    S = ["th", "L", "La", "thd", "Ld", "Lad"]
    F = ["x", "y", "th", "La", "xd", "yd", "thd", "Lad"]
    return [
        Generated("stance_accel_effective", S + ["u_leg", "u_hip"], qdd_s, "Stance accelerations (thdd, Ldd, Ladd).",
                  inline=True),
        Generated("flight_accel_effective", F + ["u_leg", "u_hip"], qdd_f, "Flight accelerations (xdd, ydd, thdd, Ladd).",
                  inline=True),
        Generated("pfl_full", S + ["u_hip"], [beta, eps, Ldd, Lddd],
                  "Full 4th-order PFL terms (beta, eps, Ldd, Lddd): L'''' = beta*u_leg + eps."),
        Generated("pfl_reduced", ["L", "La", "Ld", "Lad"], [beta_r, eps_r, Ldd_r, Lddd_r],
                  "Reduced PFL terms (theta terms dropped, paper Sec. IV): (beta, eps, Ldd, Lddd)."),
        Generated("pfl_reduced_printed", ["L", "La", "Ld", "Lad"], [beta_p, eps_p, Ldd_p, Lddd_p],
                  "Reduced PFL terms as Sec. IV prints them, m_s and m_s*g for M_h and W_h: "
                  "(beta, eps, Ldd, Lddd)."),
        Generated("stance_energy", S, [Ts + Vs], "Stance mechanical energy T + V [J]."),
        Generated("flight_energy", F, [Tf + Vf], "Flight mechanical energy T + V [J]."),
        Generated("stance_grf", ["th", "L", "thd", "Ld", "thdd", "Ldd"], grf,
                  "Ground reaction force on the foot (F_tangential_x, F_normal_y) [N]."),
    ] + boom_functions()


def boom_functions() -> list[Generated]:
    """The geometric boom's functions (robot.boom_model: geometric), called through DISPATCH."""
    _, _, qdd_s = stance_model_geometric()
    _, _, qdd_f = flight_model_geometric()
    Es, Ef = boom_energies()
    S = ["th", "L", "La", "thd", "Ld", "Lad"]
    F = ["x", "y", "th", "La", "xd", "yd", "thd", "Lad"]
    return [
        Generated("stance_accel_geometric", S + ["u_leg", "u_hip"], qdd_s,
                  "Stance accelerations (thdd, Ldd, Ladd), the boom as it is (foothold at y = 0)."),
        Generated("flight_accel_geometric", F + ["u_leg", "u_hip"], qdd_f,
                  "Flight accelerations (xdd, ydd, thdd, Ladd), the boom as it is."),
        Generated("touchdown_geometric", ["x", "y", "th", "xd", "yd", "thd"], boom_touchdown(),
                  "Touch-down, the boom as it is: (foot_x, thetad+, Ld+)."),
        Generated("takeoff_geometric", ["th", "thd", "Ld", "foot_x", "foot_y"], boom_takeoff(),
                  "Take-off at the leg's stop, the boom as it is: (x, y, xd, yd, thetad+)."),
        Generated("stance_hip_geometric", ["th", "L", "thd", "Ld", "foot_x", "foot_y"], boom_stance_hip(),
                  "Hip (x, y, xd, yd) in stance, the boom as it is."),
        Generated("stance_energy_geometric", S + ["foot_y"], [Es],
                  "Stance mechanical energy T + V [J], the boom as it is, potential from y = 0."),
        Generated("flight_energy_geometric", F, [Ef], "Flight mechanical energy T + V [J], the boom as it is."),
    ]


# The effective and geometric fields behind one name, so every caller (plant, estimator, planners'
# flight prediction) follows robot.boom_model; the effective branch is the same arithmetic as before.
DISPATCH = [("stance_accel", "th, L, La, thd, Ld, Lad, u_leg, u_hip, p"),
            ("flight_accel", "x, y, th, La, xd, yd, thd, Lad, u_leg, u_hip, p")]


def _emit_dispatch(name: str, args: str) -> str:
    i = P_NAMES.index("boom_geo")
    return (f'@njit(cache=True, inline="always")\ndef {name}({args}):\n'
            f'    """{name}_effective or, with p[{i}] (boom_geo) set, {name}_geometric."""\n'
            f"    if p[{i}] != 0.0:\n        return {name}_geometric({args})\n"
            f"    return {name}_effective({args})\n")


class _Printer(PythonCodePrinter):
    def _print_Symbol(self, expr):
        return expr.name


def _emit(fn: Generated) -> str:
    printer = _Printer({"fully_qualified_modules": True})
    used = set().union(*(e.free_symbols for e in fn.outputs)) if fn.outputs else set()
    params = [n for n in P_NAMES if PAR[n] in used]
    repl, reduced = sp.cse(fn.outputs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    deco = '@njit(cache=True, inline="always")' if fn.inline else "@njit(cache=True)"
    lines = [deco, f"def {fn.name}({', '.join(fn.args)}, p):", f'    """{fn.doc}"""']
    lines += [f"    {n} = p[{P_NAMES.index(n)}]" for n in params]
    lines += [f"    {s} = {printer.doprint(e)}" for s, e in repl]
    outs = [printer.doprint(e) for e in reduced]
    lines.append(f"    return {outs[0]}" if len(outs) == 1 else "    return (" + ", ".join(outs) + ")")
    return "\n".join(lines) + "\n"


def generate_source() -> str:
    header = (
        '"""GENERATED by frankctl/model/derive.py from the Lagrangians of docs/spec/model.md.\n\n'
        "Do not edit: run `python -m frankctl.model.derive` to regenerate. Every function takes the\n"
        "parameter vector p laid out as frankctl.params.P_NAMES.\n"
        '"""\n'
        "import math\n\n"
        "from numba import njit\n\n\n"
    )
    return header + "\n\n".join([_emit(fn) for fn in all_functions()] + [_emit_dispatch(*d) for d in DISPATCH])


def generate_contact_source() -> str:
    """The compliant ground's module: a file of its own, so the pinned-foot core's generated
    module (and every function compiled from it) stays as it was."""
    header = (
        '"""GENERATED by frankctl/model/derive.py (contact_functions): the free-foot model of\n'
        "ground.contact: compliant (docs/model.md, \"Compliant ground\").\n\n"
        "Do not edit: run `python -m frankctl.model.derive` to regenerate. Every function takes the\n"
        "parameter vector p laid out as frankctl.params.P_NAMES.\n"
        '"""\n'
        "import math\n\n"
        "from numba import njit\n\n\n"
    )
    return header + "\n\n".join(_emit(fn) for fn in contact_functions())


TARGET = Path(__file__).with_name("_equations.py")
TARGET_CONTACT = Path(__file__).with_name("_contact_equations.py")


def main() -> None:
    TARGET.write_text(generate_source())
    print(f"wrote {TARGET}", file=sys.stderr)
    TARGET_CONTACT.write_text(generate_contact_source())
    print(f"wrote {TARGET_CONTACT}", file=sys.stderr)


if __name__ == "__main__":
    main()
