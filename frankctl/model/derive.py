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
        Generated("stance_accel", S + ["u_leg", "u_hip"], qdd_s, "Stance accelerations (thdd, Ldd, Ladd).",
                  inline=True),
        Generated("flight_accel", F + ["u_leg", "u_hip"], qdd_f, "Flight accelerations (xdd, ydd, thdd, Ladd).",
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
    ]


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
    return header + "\n\n".join(_emit(fn) for fn in all_functions())


TARGET = Path(__file__).with_name("_equations.py")


def main() -> None:
    TARGET.write_text(generate_source())
    print(f"wrote {TARGET}", file=sys.stderr)


if __name__ == "__main__":
    main()
