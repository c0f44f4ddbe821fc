"""The compliant ground's generated module (frankctl/model/_contact_equations.py): what a fresh
derivation gives, and the same physics as the pinned-foot stance and the flight where they meet."""
import math

import numpy as np
import pytest
import sympy as sp

from frankctl.model import _contact_equations as ce
from frankctl.model import _equations as eq
from frankctl.model import derive
from frankctl.params import P_NAMES, RobotParams


def _state(rng):
    return dict(x=rng.uniform(-1, 1), y=rng.uniform(0.5, 0.7), th=rng.uniform(-0.3, 0.3), L=rng.uniform(0.42, 0.543),
                La=rng.uniform(-0.02, 0.08), xd=rng.uniform(-1, 1), yd=rng.uniform(-2, 2), thd=rng.uniform(-2, 2),
                Ld=rng.uniform(-2, 2), Lad=rng.uniform(-0.6, 0.6), Fx=rng.uniform(-200, 200),
                Fy=rng.uniform(0, 800), u_leg=rng.uniform(-15, 15), u_hip=rng.uniform(-15, 15))


@pytest.mark.slow
def test_generated_contact_module_matches_fresh_derivation():
    p = RobotParams().to_array()
    par = {derive.PAR[n]: p[i] for i, n in enumerate(P_NAMES)}
    rng = np.random.default_rng(11)
    for fn in derive.contact_functions():
        fresh = [sp.lambdify([sp.Symbol(a, real=True) for a in fn.args], e.subs(par), "math") for e in fn.outputs]
        for _ in range(10):
            s = _state(rng)
            args = [s[a] for a in fn.args]
            got = getattr(ce, fn.name)(*args, p)
            got = got if isinstance(got, tuple) else (got,)
            for w, g in zip([f(*args) for f in fresh], got):
                assert g == pytest.approx(w, rel=1e-10, abs=1e-9), fn.name


def test_leg_on_its_stop_without_ground_is_the_flight_model():
    p = RobotParams().to_array()
    rng = np.random.default_rng(5)
    for _ in range(30):
        s = _state(rng)
        X = [s[k] for k in ("x", "y", "th", "La", "xd", "yd", "thd", "Lad")]
        got = ce.contact_accel_locked(*X, 0.0, 0.0, s["u_leg"], s["u_hip"], p)
        want = eq.flight_accel_effective(*X, s["u_leg"], s["u_hip"], p)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-9)


def test_foot_held_by_the_stance_ground_force_is_the_stance_model():
    """The free foot under the force that pins it (the stance model's ground reaction) moves as
    the pinned-foot stance says: the same theta'' and L'', and the foot does not accelerate."""
    P = RobotParams()
    p = P.to_array()
    rng = np.random.default_rng(9)
    for _ in range(30):
        s = _state(rng)
        th, L, La, thd, Ld, Lad = (s[k] for k in ("th", "L", "La", "thd", "Ld", "Lad"))
        u, uh = s["u_leg"], s["u_hip"]
        thdd, Ldd, Ladd = eq.stance_accel_effective(th, L, La, thd, Ld, Lad, u, uh, p)
        Ft, Fn = eq.stance_grf(th, L, thd, Ld, thdd, Ldd, p)
        # the hip of a foot pinned at the origin
        x, y = L * math.sin(th), L * math.cos(th)
        xd = Ld * math.sin(th) + L * thd * math.cos(th)
        yd = Ld * math.cos(th) - L * thd * math.sin(th)
        xdd, ydd, thdd_f, Ldd_f, Ladd_f = ce.contact_accel_free(x, y, th, L, La, xd, yd, thd, Ld, Lad, Ft, Fn, u, uh, p)
        assert thdd_f == pytest.approx(thdd, rel=1e-8, abs=1e-8)
        assert Ldd_f == pytest.approx(Ldd, rel=1e-8, abs=1e-8)
        assert Ladd_f == pytest.approx(Ladd, rel=1e-8, abs=1e-8)
        # the foot's acceleration: hip'' - d^2/dt^2 (L e_r) = 0
        fxdd = xdd - (Ldd_f - L * thd ** 2) * math.sin(th) - (L * thdd_f + 2 * Ld * thd) * math.cos(th)
        fydd = ydd - (Ldd_f - L * thd ** 2) * math.cos(th) + (L * thdd_f + 2 * Ld * thd) * math.sin(th)
        assert abs(fxdd) < 1e-8 and abs(fydd) < 1e-8
