"""steps.csv's value text (frankctl.runs.writers.fmt): the by-type fast path says what the general one
says, for every type a row holds."""
from __future__ import annotations

import numpy as np

from frankctl.runs.writers import _fmt_any, fmt


def test_fast_path_matches_the_general_one():
    values = [None, True, False, np.bool_(True), np.bool_(False), 0, -7, 2 ** 70, np.int64(-3), np.int32(5),
              0.1, -0.0, 1e300, float("nan"), float("inf"), -float("inf"), np.float64(0.1), np.float64("nan"),
              np.float32(0.1), "clamped", 5e-324]
    for v in values:
        assert fmt(v) == _fmt_any(v), v
    assert [fmt(v) for v in (None, True, np.bool_(False), 3, np.int64(4), 0.1, np.float64(0.25), float("nan"))] == \
        ["", "1", "0", "3", "4", "0.1", "0.25", "nan"]
    assert float(fmt(np.float64(1 / 3))) == 1 / 3  # repr: the row reads back to the exact number
