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


def test_robustness_sweep_tables_are_the_committed_points():
    t = _tool()
    rows = t.read_points()
    # every point of every sweep, once
    assert sorted((r["sweep"], int(r["point"])) for r in rows) == sorted(
        (name, i) for name, _, _ in t.SWEEPS for i in range(len(t.sweep_plan(name).configs)))
    mrows = t.read_csv(t.MUJOCO_CSV)
    assert sorted((r["sweep"], int(r["point"])) for r in mrows) == sorted(
        (name, i) for name, _ in t.MUJOCO_SWEEPS for i in range(len(t.mujoco_plan(name).configs)))
    shipped = t.ROBUSTNESS_DOC.read_text(encoding="utf-8")
    blocks, inline = t.sweep_figures(rows)
    mb, mi = t.mujoco_figures(mrows)
    blocks.update(mb)
    inline.update(mi)
    assert t.fill(shipped, blocks, inline, strict=False, require_all=False) == shipped, \
        _stale("docs/robustness.md", "make docs-tables DOCS_TABLES=--from-points")
    texts = [p.read_text(encoding="utf-8") for p in (t.ROBUSTNESS_DOC, *t.REPEATING_DOCS)]
    assert not t.unmarked(texts, blocks, inline)
    for path in t.REPEATING_DOCS:
        text = path.read_text(encoding="utf-8")
        assert t.fill(text, {}, t.readme_figures(inline, text), strict=False) == text, \
            _stale(path.name, "make docs-tables DOCS_TABLES=--from-points")


def test_every_repeated_figure_names_its_generator():
    # the slow tests below check each prefix's keys against what its generator produced
    t = _tool()
    for path in t.REPEATING_DOCS:
        for key in t.readme_keys(path.read_text(encoding="utf-8")):
            assert key.split(".")[0] in ("paper", "rb", "mj") or key.split(".")[:2] in (["wall", "paper"], ["wall", "rb"]), \
                (path.name, key)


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
    shipped = t.PAPER_DOC.read_text(encoding="utf-8")
    assert t.stable(t.fill(shipped, blocks, inline, require_all=False)) == t.stable(shipped), \
        _stale("docs/paper.md", "make docs-tables")
    assert not t.unmarked([p.read_text(encoding="utf-8") for p in (t.PAPER_DOC, *t.REPEATING_DOCS)], blocks, inline)
    for path in t.REPEATING_DOCS:
        text = path.read_text(encoding="utf-8")
        assert {k for k in t.readme_keys(text) if k.startswith(("paper.", "wall.paper."))} <= set(inline), path.name
        assert t.stable(t.fill(text, {}, t.readme_figures(inline, text), strict=False)) == t.stable(text), \
            _stale(path.name, "make docs-tables")


@pytest.mark.slow
def test_robustness_single_runs_are_current():
    t = _tool()
    blocks, inline = t.singles()
    inline.update(t.seeds())
    shipped = t.ROBUSTNESS_DOC.read_text(encoding="utf-8")
    assert t.stable(t.fill(shipped, blocks, inline, strict=False, require_all=False)) == t.stable(shipped), \
        _stale("docs/robustness.md", "make docs-tables")
    assert not t.unmarked([p.read_text(encoding="utf-8") for p in (t.ROBUSTNESS_DOC, *t.REPEATING_DOCS)], blocks, inline)
    sweep_keys = set(t.sweep_figures(t.read_points())[1]) | set(t.mujoco_figures(t.read_csv(t.MUJOCO_CSV))[1])
    for path in t.REPEATING_DOCS:
        text = path.read_text(encoding="utf-8")
        assert {k for k in t.readme_keys(text) if k.startswith(("rb.", "mj.", "wall.rb."))} <= set(inline) | sweep_keys, \
            path.name
        assert t.stable(t.fill(text, {}, t.readme_figures(inline, text), strict=False)) == t.stable(text), \
            _stale(path.name, "make docs-tables")
