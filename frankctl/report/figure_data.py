"""What the figure builders read from a run: its stance hops, the hops to show, a hop's trace
rows and time since touch-down, the columns a figure requires, and shared legend handles."""
from __future__ import annotations

import math
import re
from typing import Sequence

import numpy as np
from matplotlib.lines import Line2D

from .rundir import LoadedRun
from .tables import stance_mask
from .canvas import COLORS, Skip


# --- helpers --------------------------------------------------------------------------------


def _require(table, names: Sequence[str], file: str) -> None:
    if table is None:
        raise Skip(f"no {file}")
    missing = [n for n in names if n not in table]
    if missing:
        raise Skip(f"{file} lacks {', '.join(missing)}")
    if table.n_rows == 0:
        raise Skip(f"{file} has no rows")


def safe_stem(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "run"


def stance_hops(run: LoadedRun) -> list[int]:
    """Hop indices that have stance ticks in trace.csv."""
    stance = stance_mask(run)
    if stance is None or "step" not in run.trace:
        return []
    steps = run.trace["step"][stance]
    return sorted({int(s) for s in steps[np.isfinite(steps)]})


def default_hops(available: list[int], n: int = 3) -> list[int]:
    """A few hops spread over the run, skipping hop 0 (its start state is set, not controlled)."""
    if len(available) <= n:
        return list(available)
    pool = available[1:]
    idx = np.linspace(0, len(pool) - 1, n).round().astype(int)
    return sorted({pool[i] for i in idx})


def select_hops(run: LoadedRun, hops: Sequence[int] | None, warnings: list[str], n: int = 3) -> list[int]:
    available = stance_hops(run)
    if hops is None:
        return default_hops(available, n)
    chosen = [h for h in hops if h in available]
    missing = [h for h in hops if h not in available]
    if missing:
        warnings.append(
            f"{run.name}: hops {', '.join(map(str, missing))} have no stance in trace.csv "
            f"(available {available[0] if available else '–'}…{available[-1] if available else '–'})"
        )
    return chosen


def _stance_rows(run: LoadedRun, hop: int) -> np.ndarray:
    stance = stance_mask(run)
    return np.flatnonzero(stance & (run.trace["step"] == hop))


def _time_since_td(run: LoadedRun, hop: int, rows: np.ndarray) -> np.ndarray:
    t = run.trace["t"][rows]
    t0 = t[0]
    if run.steps is not None and run.steps.has("step", "t_td"):
        match = np.flatnonzero(run.steps["step"] == hop)
        if match.size and np.isfinite(run.steps["t_td"][match[0]]):
            t0 = run.steps["t_td"][match[0]]
    return t - t0


def hop_stances(run: LoadedRun, hops: Sequence[int]):
    """(hop, its trace rows in stance, time since its touch-down [s], its colour) of each hop in
    ``hops`` that has stance rows; the colour is the hop's place in ``hops``, as in every figure."""
    for k, hop in enumerate(hops):
        rows = _stance_rows(run, hop)
        if rows.size == 0:
            continue
        yield hop, rows, _time_since_td(run, hop, rows), COLORS[k % len(COLORS)]


def _style_legend(ax, extra: list[Line2D] | None = None, **kw) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if extra:
        handles += extra
        labels += [h.get_label() for h in extra]
    if handles:
        ax.legend(handles, labels, **kw)


_REF_STYLE = Line2D([], [], color="k", ls="--", lw=0.7, label="reference (black dashed)")
_ACT_STYLE = Line2D([], [], color="0.3", ls="-", label="actual")


# The x label of every per-hop axis: hops counted from 1, the word legends and captions use
# ("hop 17"); steps.csv's "step" column counts from 0 (docs/run-format.md).
HOP_AXIS = "hop"

WHOLE_RUN_MAX_POINTS = 40_000


def _thin(values: np.ndarray) -> np.ndarray:
    """Every k-th sample of a whole-run line: a 1 kHz trace of a long run would bloat the PDF."""
    k = max(1, math.ceil(values.size / WHOLE_RUN_MAX_POINTS))
    return values[::k]


def _list(hops: Sequence[int]) -> str:
    """Hop indices (0-based, as in the CSVs) as a person reads them: counted from 1."""
    return ", ".join(str(h + 1) for h in hops) if hops else "–"
