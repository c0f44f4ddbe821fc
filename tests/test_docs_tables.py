"""docs/paper.md's and docs/robustness.md's figures are what tools/docs_tables.py generates now.

The chain checked, so that no test re-runs the 1440 sweep points of `make robustness`:
docs/robustness.md's sweep tables == what the committed docs/data/robustness_points.csv renders
to (fast, exact), and that file == what today's code simulates, on a few of its points (slow).
docs/paper.md and the single-config figures of docs/robustness.md are regenerated whole (slow).
Comparisons are of the rendered text, so a figure that moves by its last printed digit fails:
simulations are deterministic for a config and seed (the golden steps.csv files are exact), so
the only tolerance is the rounding the docs print. Wall-clock figures (tools/docs_tables.py
`stable`) are left out: they depend on the machine's load.
"""
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    if "docs_tables" in sys.modules:
        return sys.modules["docs_tables"]
    spec = importlib.util.spec_from_file_location("docs_tables", ROOT / "tools" / "docs_tables.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["docs_tables"] = mod  # the sweep points run in worker processes that import it by name
    spec.loader.exec_module(mod)
    return mod


def _stale(doc: str, cmd: str) -> str:
    return f"{doc} is stale: run `{cmd}` and commit it"


def _unchanged(t, blocks, inline, families, cmd):
    """Every doc is what the generators' output makes of it (wall-clock figures aside)."""
    texts = {p: p.read_text(encoding="utf-8") for p in t.ALL_DOCS}
    for path, text in t.fill_all(texts, blocks, inline, families).items():
        assert t.stable(text) == t.stable(texts[path]), _stale(str(path.relative_to(ROOT)), cmd)


def test_robustness_sweep_tables_are_the_committed_points():
    t = _tool()
    rows = t.read_points()
    # every point of every sweep, once
    assert sorted((r["sweep"], int(r["point"])) for r in rows) == sorted(
        (name, i) for name, _, _ in t.SWEEPS for i in range(len(t.sweep_plan(name).configs)))
    mrows = t.read_csv(t.MUJOCO_CSV)
    assert sorted((r["sweep"], int(r["point"])) for r in mrows) == sorted(
        (name, i) for name, _ in t.MUJOCO_SWEEPS for i in range(len(t.mujoco_plan(name).configs)))
    blocks, inline = t.sweep_figures(rows)
    mb, mi = t.mujoco_figures(mrows)
    blocks.update(mb)
    inline.update(mi)
    # no family: the single-config figures share the prefix and come from the slow test below
    _unchanged(t, blocks, inline, (), "make docs-tables DOCS_TABLES=--from-points")


def test_every_marker_belongs_to_a_generator():
    # the slow tests below check each family's markers against what its generator produced
    t = _tool()
    prefixes = tuple(p for f in t.FAMILIES.values() for p in f)
    for path in t.ALL_DOCS:
        for key in t.markers(path.read_text(encoding="utf-8")):
            assert key.startswith(prefixes), (path.name, key)


def test_the_generator_finds_what_it_fills():
    # a figure typed over its markers, or markers dropped, must show up, not pass silently
    t = _tool()
    text = "a <!-- n:x.y -->1.0<!-- /n --> b\n<!-- docs:tbl:begin -->\nold\n<!-- docs:tbl:end -->\n"
    assert t.fill(text, {"tbl": "new"}, {"x.y": "2.0"}) == \
        "a <!-- n:x.y -->2.0<!-- /n --> b\n<!-- docs:tbl:begin -->\nnew\n<!-- docs:tbl:end -->\n"
    with pytest.raises(KeyError):
        t.fill(text, {"tbl": "new"}, {})
    with pytest.raises(KeyError):
        t.fill(text, {"tbl": "new"}, {"x.y": "2.0", "x.z": "3"})
    assert t.stable("<!-- n:wall.a -->0.34<!-- /n --> <!-- n:b -->0.34<!-- /n -->") == \
        "<!-- n:wall.a -->…<!-- /n --> <!-- n:b -->0.34<!-- /n -->"


@pytest.mark.slow
def test_committed_sweep_points_are_what_the_code_simulates():
    # One point per ground profile of every sweep (18 of the 1440): a change to the controller,
    # the plant or a default that moves the sweeps moves these, and the file (so the docs) must
    # be regenerated. The file holds 7 significant figures and the code is deterministic, so
    # the rows must agree as text.
    t = _tool()
    committed = {(r["sweep"], r["point"]): r for r in t.read_points()}
    points = (3, 80 + 41, 160 + 77)  # flat, rough_5mm, rough_10mm
    fresh = t.run_points(points=points, jobs=1)
    assert len(fresh) == len(t.SWEEPS) * len(points)
    for row in fresh:
        assert row == committed[(row["sweep"], row["point"])], \
            _stale("docs/data/robustness_points.csv", "make docs-tables")


@pytest.mark.slow
def test_committed_mujoco_points_are_what_the_code_simulates():
    # two points of each MuJoCo physics sweep (docs/robustness.md's last table); text equality
    # for the reason above
    pytest.importorskip("mujoco")
    t = _tool()
    committed = {(r["sweep"], r["point"]): r for r in t.read_csv(t.MUJOCO_CSV)}
    for row in t.run_mujoco_points(points=(0, 29), jobs=1):
        assert row == committed[(row["sweep"], row["point"])], \
            _stale("docs/data/mujoco_physics_points.csv", "make docs-tables")


@pytest.mark.slow
def test_paper_doc_is_current():
    t = _tool()
    blocks, inline = t.paper()
    _unchanged(t, blocks, inline, ("paper",), "make docs-tables")


@pytest.mark.slow
def test_robustness_doc_is_current():
    # the sweep figures from the committed points (checked against the code above), the single
    # runs and the seed sweep afresh
    t = _tool()
    blocks, inline = t.robustness(from_points=True)
    _unchanged(t, blocks, inline, ("robustness",), "make docs-tables")
