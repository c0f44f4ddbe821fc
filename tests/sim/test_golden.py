"""The speed work (issue 15) must not move results: steps.csv against main's, hop by hop.

The golden steps.csv files are regression snapshots, not physics references: they hold what the
code computed when they were last made, right or wrong, and catch any change of results, meant
or not. That a result is *correct* is for the independent tests (tests/model's hand-derived
equations, tests/sim/test_reference_agreement.py's scipy integration, the closed forms in
tests/planning); a mutant only this file kills is a regression kill, not a physics one.

The golden files come from tests/data/golden/make_golden.py, rerun whenever a change is meant to
move results (last: issue 22 item 4, step_length.yaml's adaptation.touchdown_speed; before it apex_height.yaml's
adaptation.touchdown_speed and step_length.yaml's 100 ms feedback ramp; before that issue 23, the estimator's own noise model and start from a measured state,
the baseline learning from the estimate; the commit says before and after). Wall-time columns are left out; every other value must agree to 1e-9 relative
(absolute 1e-12 near zero), which compiled code reordering a sum would still meet, while any
change to a planner's decisions or the plant's integration moves them far more.
"""
from __future__ import annotations

import csv
import importlib.util
import math
from pathlib import Path

import pytest

GOLDEN_DIR = Path(__file__).resolve().parents[1] / "data" / "golden"
WALL_TIME = {"plan_ms", "replan_ms", "grid_ms", "refine_ms"}
RTOL, ATOL = 1e-9, 1e-12


def _golden():
    spec = importlib.util.spec_from_file_location("make_golden", GOLDEN_DIR / "make_golden.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _close(a: str, b: str) -> bool:
    x, y = float(a), float(b)
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    return abs(x - y) <= ATOL + RTOL * max(abs(x), abs(y))


def compare_steps(got: list[dict], want: list[dict]) -> list[str]:
    """Differences beyond the tolerance, as 'hop column: got vs want' lines."""
    bad = []
    if len(got) != len(want):
        bad.append(f"{len(got)} hops vs {len(want)}")
    if got and want and set(got[0]) != set(want[0]):
        bad.append(f"columns differ: {sorted(set(got[0]) ^ set(want[0]))}")
    for g, w in zip(got, want):
        for k in w:
            if k in WALL_TIME or k not in g:
                continue
            if not _close(g[k], w[k]):
                bad.append(f"hop {w['step']} {k}: {g[k]} vs {w[k]}")
    return bad


@pytest.mark.parametrize("name", sorted(_golden().GOLDEN))
def test_steps_match_golden(name, tmp_path):
    from frankctl.experiments.simulate import simulate

    path, sets = _golden().GOLDEN[name]
    root = Path(__file__).resolve().parents[2]
    r = simulate(root / path, sets, out=tmp_path / name, trace=False)
    bad = compare_steps(_read(r.run_dir / "steps.csv"), _read(GOLDEN_DIR / f"{name}.steps.csv"))
    assert not bad, "\n".join(bad[:20])


def test_compare_steps_sees_a_small_change():
    want = _read(GOLDEN_DIR / "apex_height.steps.csv")
    got = [dict(r) for r in want]
    got[5]["h_apex"] = repr(float(got[5]["h_apex"]) * (1 + 1e-8))
    assert compare_steps(got, want) == [f"hop 5 h_apex: {got[5]['h_apex']} vs {want[5]['h_apex']}"]
    got[5]["h_apex"] = want[5]["h_apex"]
    got[3]["plan_ms"] = "123.0"  # wall time is not a result
    assert compare_steps(got, want) == []
