"""docs/model.md "Parameters not in Table I": the flight servo gains are pole placements.

The gains are frankctl's choice; the table says which poles they place. Recomputed here from
Table I: a changed gain or parameter that moves the poles fails until the table says so.
"""
import math

import pytest

from frankctl.config.schema import ControllerCfg
from frankctl.params import RobotParams


def test_hip_servo_places_30_rad_s_critically_damped():
    P, c = RobotParams(), ControllerCfg()
    J = P.J_l + P.m_l * (P.L0 - P.d_l_value) ** 2  # the leg about the hip
    torque_per_A = P.N * P.K_t
    omega = math.sqrt(c.hip_kp * torque_per_A / J)
    zeta = (c.hip_kd * torque_per_A + P.b3) / (2 * omega * J)
    assert J == pytest.approx(0.0554, abs=5e-5) and torque_per_A == pytest.approx(2.44, abs=5e-3)
    assert omega == pytest.approx(30.0, abs=0.05) and zeta == pytest.approx(1.0, abs=0.01)


def test_sea_servo_places_40_rad_s_critically_damped():
    P, c = RobotParams(), ControllerCfg()
    stiffness = c.sea_kp * P.gamma + P.k + P.k_p  # the servo plus both springs on m_e
    omega = math.sqrt(stiffness / P.m_e)
    zeta = (c.sea_kd * P.gamma + P.b1) / (2 * omega * P.m_e)
    assert omega == pytest.approx(40.0, abs=0.05) and zeta == pytest.approx(1.0, abs=0.01)
