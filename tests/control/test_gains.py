"""Pole placement: the PFL error dynamics have exactly the configured poles."""
import numpy as np
import pytest

from frankctl import layout as lay
from frankctl.control.gains import pfl_gains
from frankctl.build import controller_array
from tests.conftest import load


def configured_poles(omega_n, zeta, p3, p4):
    """(s^2 + 2 zeta omega_n s + omega_n^2)(s + p3)(s + p4) = 0, roots written out."""
    d = complex(zeta * zeta - 1.0) ** 0.5
    return np.array([omega_n * (-zeta + d), omega_n * (-zeta - d), -p3, -p4])


def closed_loop_roots(Kp, Kd, Kdd, Kddd):
    # With L'''' = v_L exactly (the PFL), e = L_ref - L obeys
    # e'''' + Kddd e''' + Kdd e'' + Kd e' + Kp e = 0 when the reference's L'''' is fed forward.
    return np.roots([1.0, Kddd, Kdd, Kd, Kp])


def _match(roots, poles, rel):
    # pair each root with its nearest configured pole; every pole is used once
    left = list(poles)
    for r in roots:
        i = int(np.argmin([abs(r - p) for p in left]))
        assert abs(r - left[i]) <= rel * abs(left[i]), (roots, poles)
        left.pop(i)


@pytest.mark.parametrize("omega_n, zeta, p3, p4", [
    (40.0, 0.7, 100.0, 150.0),   # complex pair
    (60.0, 0.3, 120.0, 90.0),
    (40.0, 1.6, 100.0, 250.0),   # overdamped: two real roots from the pair
    (25.0, 0.9, 60.0, 200.0),
])
def test_characteristic_roots_are_the_configured_poles(omega_n, zeta, p3, p4):
    g = pfl_gains(omega_n, zeta, p3, p4)
    _match(closed_loop_roots(g.Kp, g.Kd, g.Kdd, g.Kddd), configured_poles(omega_n, zeta, p3, p4), 1e-9)


def test_shipped_config_gains_reach_the_controller_array():
    # the shipped poles are a double real pair (zeta = 1) and a double real pole: repeated roots
    # are found only to about sqrt(machine eps), hence the looser match
    cfg = load("apex_height.yaml", "controller.poles.p4=130")
    cg = controller_array(cfg)
    roots = closed_loop_roots(cg[lay.CG_KP], cg[lay.CG_KD], cg[lay.CG_KDD], cg[lay.CG_KDDD])
    po = cfg.controller.poles
    _match(roots, configured_poles(po.omega_n, po.zeta, po.p3, po.p4), 1e-5)
