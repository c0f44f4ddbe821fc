"""The boom's effective mass and weight at the hip, against the numbers of the spec.

docs/spec/model.md, "Boom": M_h = m_s + m_B/3, W_h = (m_s + m_B/2)*g; with the boom off,
M_h = m_s and W_h = m_s*g. Table I: m_s = 7.59 kg, m_B = 1.15 kg; g = 9.81 m/s^2. The values
are typed out here so that a wrong factor in params.py cannot also be in the expectation.
"""
import pytest

from frankctl.params import P_M_h, P_W_h, RobotParams, load_params
from tests.conftest import CONFIGS

M_H = 7.59 + 1.15 / 3            # 7.97333... kg
W_H = (7.59 + 1.15 / 2) * 9.81   # 80.09865 N


@pytest.mark.parametrize("params", [RobotParams(), load_params(CONFIGS / "frank.yaml")], ids=["defaults", "frank.yaml"])
def test_boom_on(params):
    assert params.M_h == pytest.approx(7.973333333, abs=1e-9)
    assert params.M_h == pytest.approx(M_H, rel=1e-15)
    assert params.W_h == pytest.approx(80.09865, abs=1e-9)
    assert params.W_h == pytest.approx(W_H, rel=1e-15)
    p = params.to_array()
    assert p[P_M_h] == pytest.approx(M_H, rel=1e-15) and p[P_W_h] == pytest.approx(W_H, rel=1e-15)


def test_boom_off():
    params = RobotParams(boom=False)
    assert params.M_h == pytest.approx(7.59, rel=1e-15)
    assert params.W_h == pytest.approx(7.59 * 9.81, rel=1e-15)
