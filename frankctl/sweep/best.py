"""The best points of a finished sweep, ranked by its headline metric (the first of ``metrics``).

One ranking for the terminal table `frankctl sweep` prints and the sweep report's page, so the
two list the same points in the same order. Pure: points.csv's rows in, rows out, SI kept (the
caller shows them in display units).
"""
from __future__ import annotations

import math
from typing import Sequence

from frankctl.runs import COMPLETED_STATUSES

BEST_N = 5  # points listed: enough to see whether the best is a lone point or a plateau


def _num(text: str | None) -> float:
    try:
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def shown_columns(axes: Sequence[dict]) -> list[str]:
    """points.csv columns of the axes a reader chooses between: a Monte Carlo ``sample`` index
    names no setting, so it is left out."""
    return [a["column"] for a in axes if a.get("kind") != "sample"]


def best_points(rows: Sequence[dict[str, str]], headline: str, n: int = BEST_N) -> list[dict[str, str]]:
    """The ``n`` completed points with the smallest finite ``headline``, smallest first; ties in
    point order (points.csv's order), so the table is the same on every run of one sweep."""
    ok = [r for r in rows if r.get("status") in COMPLETED_STATUSES and math.isfinite(_num(r.get(headline)))]
    return sorted(ok, key=lambda r: (_num(r[headline]), _num(r.get("point"))))[:n]
