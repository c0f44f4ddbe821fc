"""Eq. 7's take-off speed gives the commanded apex under the boom's effective gravity.

With the symmetry assumption (theta_TO = -theta_TD, thetad_TO = thetad_TD) the planner picks the
take-off leg speed whose ballistic flight peaks at h_cmd. Hip and leg share the radial speed
after take-off, v_r = M_h*Ld/(M_h + m_l); the hip then rises at ydot = v_r cos(th) - L0 thd sin(th),
and the hip-plus-leg system falls at g_eff = (W_h + m_l g)/(M_h + m_l), the boom's effective
gravity (docs/spec/model.md, Boom). Numbers from Table I, typed out here.
"""
import math

import pytest

from frankctl.params import RobotParams
from frankctl.planning.apex import ld_to_symmetry

L0, m_s, m_l, m_B, g = 0.543, 7.59, 0.548, 1.15, 9.81
M_h = m_s + m_B / 3
W_h = (m_s + m_B / 2) * g
G_EFF = (W_h + m_l * g) / (M_h + m_l)   # 10.03 m/s^2, not g


@pytest.mark.parametrize("h_cmd, th_td_deg, thd_td, foot_y", [
    (0.62, -4.0, 0.3, 0.0), (0.66, -3.0, -0.2, 0.0), (0.60, -5.5, 0.6, 0.015), (0.64, -2.0, 0.0, -0.02),
])
def test_take_off_speed_reaches_the_commanded_apex(h_cmd, th_td_deg, thd_td, foot_y):
    th_td = math.radians(th_td_deg)
    Ld = ld_to_symmetry(h_cmd, th_td, thd_td, foot_y, RobotParams().to_array())
    th_to = -th_td
    v_r = M_h * Ld / (M_h + m_l)
    yd = v_r * math.cos(th_to) - L0 * thd_td * math.sin(th_to)
    apex = foot_y + L0 * math.cos(th_to) + yd ** 2 / (2 * G_EFF)
    assert apex == pytest.approx(h_cmd, abs=1e-9)
