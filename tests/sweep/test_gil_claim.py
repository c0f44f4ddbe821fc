"""What docs/sweep.md and the README say about the GIL (issue 26): the simulator releases it in
its compiled tick loop and per-hop apex plans, and holds it everywhere else (the hop loop in
Python, the step-length planner), so a sweep runs one process per worker, not threads.

Counted, not timed: the entry points are nogil, the hop loop calls them every hop, and the
step-length planner's compiled functions keep the GIL. The share of time released is measured
by benchmarks/gil_share.py (a wall-clock figure, so not a test)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

from frankctl.planning import step_length

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    spec = importlib.util.spec_from_file_location("gil_share", ROOT / "benchmarks" / "gil_share.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_entry_points_release_the_gil_and_the_loop_calls_them_every_hop():
    bench = _bench()
    for mod, name in bench.ENTRY_POINTS:
        assert getattr(mod, name).targetoptions.get("nogil"), f"{mod.__name__}.{name}"
    _, share, calls = bench.released_share(ROOT / "configs" / "apex_height.yaml", 3)
    assert calls["run_ticks"] >= 3 * 3  # flight, stance, flight of each hop at least
    assert calls["plan_at_touchdown"] >= 3  # the touch-down re-plan, once a hop or more
    assert 0.0 < share < 1.0  # released part of the time, held the rest


def test_the_step_length_planner_holds_the_gil():
    """Its compiled functions are called from scipy's Nelder-Mead in Python, without nogil:
    a step-length sweep in threads would run one point at a time."""
    compiled = [f for f in vars(step_length).values() if hasattr(f, "targetoptions")
                and f.py_func.__module__ == step_length.__name__]
    assert compiled and not any(f.targetoptions.get("nogil") for f in compiled)


def test_the_docs_say_released_in_the_compiled_parts_held_in_python():
    sweep = (ROOT / "docs" / "sweep.md").read_text(encoding="utf-8")
    assert "holds the GIL" not in sweep.replace("holds the GIL in", "")
    assert "benchmarks/gil_share.py" in sweep
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "benchmarks/gil_share.py" in readme
