"""The compiled step-length plan (steps ii-v in numba) chooses exactly the Python path's plan.

The Python path (scipy's Nelder-Mead, numpy level-set search) is the reference: same policy,
same prediction, same reference array, bit for bit, for feasible and infeasible commands and
for the warm re-plan at a measured touch-down.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from frankctl.control.reference import new_ref
from frankctl.planning.step_length import plan_step_length

WALL = ("grid_ms", "refine_ms")


def _same(a, b) -> dict:
    da, db = dataclasses.asdict(a), dataclasses.asdict(b)
    return {k: (da[k], db[k]) for k in da if k not in WALL
            and not (da[k] == db[k] or (isinstance(da[k], float) and math.isnan(da[k]) and math.isnan(db[k])))}


@pytest.mark.parametrize("S_ref", [0.05, 0.12, 0.17, 0.21, 0.26, 0.35])
def test_compiled_plan_equals_python_plan(fig7, S_ref):
    cg, p, Xs, foot_x = fig7.cg, fig7.p, fig7.Xs, fig7.foot_x
    r_py, r_nb = new_ref(), new_ref()
    a = plan_step_length(Xs, foot_x, 0.0, S_ref, cg, p, r_py, compiled=False, Ldd_td=0.3, Lddd_td=-2.0)
    b = plan_step_length(Xs, foot_x, 0.0, S_ref, cg, p, r_nb, compiled=True, Ldd_td=0.3, Lddd_td=-2.0)
    assert _same(a, b) == {}
    assert np.array_equal(r_py, r_nb, equal_nan=True)
    assert a.n_eval > 3  # the refinement ran
    Xm = Xs.copy()
    Xm[3] += 0.02
    Xm[4] *= 1.01  # a measured touch-down a little off the prediction
    a2 = plan_step_length(Xm, foot_x, 0.0, S_ref, cg, p, r_py, compiled=False, warm=a)
    b2 = plan_step_length(Xm, foot_x, 0.0, S_ref, cg, p, r_nb, compiled=True, warm=b)
    assert _same(a2, b2) == {}
    assert np.array_equal(r_py, r_nb, equal_nan=True)
