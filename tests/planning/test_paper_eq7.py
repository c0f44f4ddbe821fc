"""planner.energy: paper_eq7 is the paper's take-off formula (Sec. IV) exactly as printed."""
import math

import numpy as np
import pytest

from frankctl.layout import CG_ENERGY_MODE, ENERGY_PAPER_EQ7, ENERGY_PAPER_EQ7_PLUS
from frankctl.build import controller_array
from frankctl.planning.apex import ld_to_paper_eq7, ld_to_paper_eq7_signed, ld_to_symmetry, plan_apex
from frankctl.control.reference import R_LD_TO, new_ref
from tests.conftest import load


def _printed(h_des, thetad_td, L0=0.543, m_s=7.59, m_l=0.548, g=9.81):
    """m_s/(m_l+m_s) Ld_TO = sqrt(2g(h_des - L0)) - L0 thetad_TO m_l/(2(m_l+m_s)), thetad_TO = thetad_TD:
    Table I values, written out again here rather than read from the code under test."""
    rhs = math.sqrt(2 * g * (h_des - L0)) - L0 * thetad_td * m_l / (2 * (m_l + m_s))
    return rhs / (m_s / (m_l + m_s))


@pytest.mark.parametrize("h_cmd, theta_td, thetad_td, foot_y", [
    (0.62, -0.07, 0.9, 0.0),     # a forward touch-down of the Fig. 5 scenario
    (0.70, 0.03, -1.4, 0.012),   # another state, on a raised foothold
])
def test_paper_eq7_is_the_printed_formula(h_cmd, theta_td, thetad_td, foot_y):
    p = load("apex_height.yaml").robot.to_array()
    assert load("apex_height.yaml").robot.g == pytest.approx(9.81)
    got = ld_to_paper_eq7(h_cmd, thetad_td, foot_y, p)
    assert got == pytest.approx(_printed(h_cmd - foot_y, thetad_td), rel=1e-12)
    # and it is not the re-derived symmetry option (whose theta-dot term vanishes at theta = 0)
    assert abs(got - ld_to_symmetry(h_cmd, theta_td, thetad_td, foot_y, p)) > 1e-3


def test_paper_eq7_term_in_thetad_does_not_vanish_at_zero_angle():
    p = load("apex_height.yaml").robot.to_array()
    a, b = ld_to_paper_eq7(0.65, 0.0, 0.0, p), ld_to_paper_eq7(0.65, 1.0, 0.0, p)
    assert b - a == pytest.approx(-0.543 * 0.548 / (2 * 7.59), rel=1e-9)


def test_planner_hits_the_paper_eq7_take_off_speed():
    cfg = load("apex_height.yaml", "planner.energy=paper_eq7")
    cg, p = controller_array(cfg), cfg.robot.to_array()
    assert int(cg[CG_ENERGY_MODE]) == ENERGY_PAPER_EQ7
    Xs = np.array([-0.07, 0.543, 0.02, 0.9, -1.1, 0.0])  # theta, L, La, thetad, Ld, Lad
    ref = new_ref()
    _, status, _ = plan_apex(ref, Xs, 0.0, 0.0, 0.64, 0.0, 0.0, 0.0, 0.0, cg, p)
    assert status == 0
    assert ref[R_LD_TO] == pytest.approx(_printed(0.64, 0.9), abs=1e-6)


def test_paper_eq7_plus_flips_only_the_sign_of_the_thetad_term():
    """The text says the offset commands "a slightly higher" L'_TO; the printed sign lowers it for
    thetad_TD > 0. paper_eq7_plus is the other sign, and raises it."""
    p = load("apex_height.yaml").robot.to_array()
    base = ld_to_paper_eq7(0.65, 0.0, 0.0, p)
    printed, plus = ld_to_paper_eq7(0.65, 0.9, 0.0, p), ld_to_paper_eq7_signed(0.65, 0.9, 0.0, 1.0, p)
    assert printed < base < plus
    assert plus - base == pytest.approx(base - printed, rel=1e-12)
    cfg = load("apex_height.yaml", "planner.energy=paper_eq7_plus")
    assert int(controller_array(cfg)[CG_ENERGY_MODE]) == ENERGY_PAPER_EQ7_PLUS
    Xs = np.array([-0.07, 0.543, 0.02, 0.9, -1.1, 0.0])
    ref = new_ref()
    _, status, _ = plan_apex(ref, Xs, 0.0, 0.0, 0.64, 0.0, 0.0, 0.0, 0.0, controller_array(cfg), p)
    assert status == 0
    rhs = math.sqrt(2 * 9.81 * (0.64 - 0.543)) + 0.543 * 0.9 * 0.548 / (2 * (0.548 + 7.59))
    assert ref[R_LD_TO] == pytest.approx(rhs / (7.59 / (0.548 + 7.59)), abs=1e-6)
