"""docs/robustness.md's headline, on a reduced sweep: under model error and encoder noise the
improved method (configs/sweep_robustness.yaml, as shipped) lands the apex an order of magnitude
closer than the method before docs/robustness.md's additions (configs/sweep_robustness_before.yaml:
the paper's eq. 6 touch-down law, no adaptation, dead-beat estimator gains; frankctl's PFL and
planner in both).

The reduced sweep is the first POINTS samples on flat ground of the same 240-point specs (the
same draws of the ±10 % parameter errors and the noise, 12 hops each), so it measures what the
headline's full sweep does, on fewer robots. The measured figures are these points' rows of
docs/data/robustness_points.csv (`make docs-tables`; sweeps `before` and `after`, points 0-7),
which are what this test simulates; bounds about three times them.
"""
import numpy as np
import pytest

from frankctl.sweep.run import PointTask, run_point
from frankctl.sweep.spec import load_sweep
from tests.conftest import CONFIGS

POINTS = range(8)  # flat ground: points 0-79 of both specs

# measured on POINTS (apex error over hops 3+, % of the commanded clearance): before 0.49-9.5,
# after 0.063-0.31; per robot `before` misses by 5.5-45x what the shipped method does
BEFORE_MEDIAN_PCT = 3.56
AFTER_MEDIAN_PCT = 0.125
MEDIAN_RATIO = 28.6  # median before / median after
RATIO_MIN = 5.48  # the smallest per-robot ratio before / after


@pytest.fixture(scope="module")
def errors():
    out = {}
    for name in ("sweep_robustness_before", "sweep_robustness"):
        plan = load_sweep(CONFIGS / f"{name}.yaml")
        assert all(plan.points[i].values["ground"] == "flat" for i in POINTS)
        rows = [run_point(PointTask(point=i, cfg=plan.configs[i], overrides=())) for i in POINTS]
        assert all(r["status"].startswith("completed") for r in rows), [r["status"] for r in rows]
        out[name] = np.array([r["apex_error_pct_mean_hop3on"] for r in rows])
    return out["sweep_robustness_before"], out["sweep_robustness"]


def test_improved_method_beats_the_one_before_on_every_mismatched_robot(errors):
    before, after = errors
    ratio = before / after
    print("before", before, "after", after, "ratio", ratio)
    # direction: on every robot of the reduced sweep, not only on the median
    assert np.all(after < before)
    # size: the medians within 3x of what they measured; the headline's order of magnitude
    # between the medians (> 9.5x), and each robot's gain at least a third of the smallest measured
    assert BEFORE_MEDIAN_PCT / 3 < np.median(before) < 3 * BEFORE_MEDIAN_PCT
    assert np.median(after) < 3 * AFTER_MEDIAN_PCT
    assert np.median(before) / np.median(after) > MEDIAN_RATIO / 3
    assert ratio.min() > RATIO_MIN / 3
