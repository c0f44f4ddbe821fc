"""The RK4 step every loop runs (on scalars) against the same step written on work arrays.

integrate.rk4_stance / rk4_flight replaced the array form for speed (numba keeps scalars in
registers); rk4_into_arrays is that form, kept as the reference. Both evaluate the same terms in
the same order, so they agree to the last bit on any state; a wrong weight or a stage fed the
wrong slope in either is seen at once.
"""
import numpy as np
import pytest

from frankctl.model.hybrid import FLIGHT, STANCE
from frankctl.model.integrate import rk4_into_arrays, rk4_step
from frankctl.params import RobotParams


@pytest.mark.parametrize("phase,n", [(STANCE, 6), (FLIGHT, 8)])
def test_scalar_rk4_equals_the_array_form(phase, n):
    p = RobotParams().to_array()
    rng = np.random.default_rng(3)
    wk = np.empty((6, n))
    for _ in range(200):
        X = rng.normal(0.0, 0.3, n)
        X[1] = 0.5 + 0.05 * rng.normal() if phase == STANCE else 0.8 + 0.1 * rng.normal()
        u_leg, u_hip, h = rng.normal(0.0, 3.0), rng.normal(0.0, 1.0), 10.0 ** rng.uniform(-5, -2.5)
        want = np.empty(n)
        rk4_into_arrays(phase, X, u_leg, u_hip, h, p, wk[0], wk[1], wk[2], wk[3], wk[4], want)
        got = rk4_step(phase, X, u_leg, u_hip, h, p)
        np.testing.assert_array_equal(got, want)
