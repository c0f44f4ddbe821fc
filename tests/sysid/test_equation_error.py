"""Equation error: regressors read off the generated model; non-linear parameters left alone."""
import numpy as np
import pytest

from frankctl.sysid import paramspace as ps
from frankctl.sysid.equation_error import equation_error
from frankctl.sysid.model import KIND_FLIGHT, KIND_HELD, KIND_STANCE


def test_nonlinear_parameters_are_left_to_output_error(fit0):
    res, truth = fit0
    ds = res.dataset
    ee = equation_error(ds, np.ones(len(ds.t), dtype=bool), res.prior, ["k", "c_main", "m_e", "gamma", "b3"])
    # k*c_main is bilinear and m_e divides the SEA equation: both stay at the prior here
    assert ee.names == ["k", "gamma", "b3"] and ee.skipped == ["c_main", "m_e"]
    assert ee.values["b3"] == pytest.approx(truth.b3, rel=0.05)


def test_influence_map(prior):
    assert ps.influence(prior, "b2") == {(KIND_STANCE, 1)}
    assert ps.influence(prior, "gamma") == {(KIND_STANCE, 2), (KIND_FLIGHT, 2), (KIND_HELD, 2)}
    assert ps.influence(prior, "b3") == {(KIND_STANCE, 0), (KIND_FLIGHT, 0)}
    assert ps.influence(prior, "u_max") == set()
