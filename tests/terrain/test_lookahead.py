"""The look-ahead on the step's level set (frankctl/planning/lookahead.py) and the stone rule
(frankctl/terrain.py pick_stones)."""
import math

import numpy as np
import pytest

from frankctl.build import controller_array
from frankctl.config.load import load_experiment
from frankctl.planning.lookahead import Foothold, level_set_points, plan_step_lookahead
from frankctl.planning.reachable import RG_LEN, la0_bounds, reachable_grid
from frankctl.planning.slip import SLIP_NODES, SLIP_ORDER, SLIP_T_SUB
from frankctl.planning.step_length import GRID_SHAPE, _crossing_start, touchdown_prediction
from frankctl.control.reference import R_LEN
from frankctl.terrain import pick_stones
from tests.conftest import CONFIGS


def test_the_rule_steps_on_every_stone_in_range_and_skips_by_the_nominal_step():
    # stones 0.18 m apart: every one, none skipped (0.36 is further from 0.20 than two 0.18s)
    c = np.column_stack((0.18 * np.arange(1, 6), np.zeros(5)))
    assert pick_stones(c, 0.20, 0.0, (0.12, 0.30))[:, 0].tolist() == pytest.approx(c[:, 0].tolist())
    # a stone 0.08 past the last: closer than the range's 0.12, so the rule steps over it
    c = np.array([[0.2, 0.0], [0.28, 0.0], [0.42, 0.0]])
    assert pick_stones(c, 0.20, 0.0, (0.12, 0.30))[:, 0].tolist() == pytest.approx([0.2, 0.42])


def test_the_rule_takes_short_steps_rather_than_one_beyond_the_range():
    # the greedy rule this replaced took 0.20 then had to jump 0.32 (beyond 0.30); the sequence
    # rule takes the stone at 0.13 and then two steps in range
    c = np.array([[0.13, 0.0], [0.20, 0.0], [0.40, 0.0], [0.52, 0.0]])
    x = pick_stones(c, 0.20, 0.0, (0.12, 0.30))[:, 0]
    assert np.all(np.diff(np.r_[0.0, x]) <= 0.30 + 1e-12) and x[-1] == pytest.approx(0.52)
    # nearest the nominal 0.28 m in squared deviation alone is 0.28 then 0.31 (0.0009 m^2), a step
    # 1 cm beyond the range; in range, the rule takes 0.28, 0.15, 0.16 (0.0313 m^2) instead
    c = np.array([[0.28, 0.0], [0.43, 0.0], [0.59, 0.0]])
    assert pick_stones(c, 0.28, 0.0, (0.15, 0.30))[:, 0].tolist() == pytest.approx([0.28, 0.43, 0.59])


@pytest.fixture(scope="module")
def stance():
    cfg = load_experiment(CONFIGS / "stepping_stones.yaml")[0]
    cg, p = controller_array(cfg), cfg.robot.to_array()
    Xf = np.zeros(8)
    Xf[1], Xf[2], Xf[3], Xf[4] = 0.62, math.radians(-3.0), cfg.controller.La_flight, 0.4
    _, Xs, foot_x, _, ok = touchdown_prediction(Xf, 0.0, cg, p)
    assert ok
    return cg, p, Xs, foot_x


def test_level_set_holds_the_paper_s_point(stance):
    # the paper's step iii is the level-set crossing whose apex speed is nearest xdot_r: it must be
    # one of the look-ahead's candidates, at the same (u, sigma)
    cg, p, Xs, foot_x = stance
    n_La, n_sig = GRID_SHAPE
    lo, hi = la0_bounds(Xs[2], cg, p)
    out = np.zeros((n_La * n_sig, RG_LEN))
    reachable_grid(Xs, foot_x, 0.0, lo, hi, n_La, n_sig, cg, p, SLIP_ORDER, SLIP_T_SUB, SLIP_NODES, out)
    u, s, _, _, reached = _crossing_start(out, n_La, n_sig, 0.2, 0.4)
    pts = level_set_points(out, n_La, n_sig, 0.2)
    assert reached and len(pts) > 5
    k = int(np.argmin(np.abs(pts[:, 4] - 0.4)))
    assert (pts[k, 0], pts[k, 1]) == pytest.approx((u, s), abs=1e-12)
    # the level set trades apex speed for height: the same step from a slower, higher apex
    assert np.corrcoef(pts[:, 4], pts[:, 5])[0, 1] < -0.9


def test_the_look_ahead_keeps_a_short_next_step_reachable(stance):
    # from the release (0.62 m, 0.4 m/s) a 0.20 m step, then 0.10 m. The paper's point (apex
    # speed nearest 0.4 m/s: 0.404 m/s at 0.688 m) leaves the 0.10 m step 4.1 cm below the next
    # stance's shortest (on the 20 x 25 grid); the look-ahead takes the faster, lower apex (0.460
    # m/s at 0.596 m), from which it lies 2.8 cm inside (look.margin on the 6 x 7 look-ahead grid,
    # measured)
    cg, p, Xs, foot_x = stance
    ahead = [Foothold(foot_x + 0.20, 0.0, 0.0), Foothold(foot_x + 0.30, 0.0, 0.0)]
    plan, look = plan_step_lookahead(Xs, foot_x, 0.0, 0.20, cg.copy(), p, np.zeros(R_LEN), ahead, 2)
    assert plan.feasible and 0.009 < look.margin < 0.084
    assert plan.xd_apex > 0.44 and plan.y_apex < 0.62
    assert look.clearance >= 0.04  # lookahead.CLEARANCE_MIN_M
    # horizon 1's choice from the same state: the paper's point, the slow and high apex
    paper, _ = plan_step_lookahead(Xs, foot_x, 0.0, 0.20, cg.copy(), p, np.zeros(R_LEN), ahead[:1], 2)
    assert paper.xd_apex == pytest.approx(0.404, abs=0.01) and paper.y_apex > 0.66
