"""`make lint`'s configuration (pyproject.toml, docs/testing.md "Lint and type check") stays true:
CI runs it before the tests, the mypy baseline names only modules that exist, and the
import-linter contract is the layer table of tests/test_layers.py."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.test_layers import LAYER

tomllib = pytest.importorskip("tomllib")  # Python 3.11+ (CI's)
ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_ci_lints_before_the_tests():
    lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert "make lint" in lines and lines.index("make lint") < lines.index("make test")


def test_lint_target_runs_the_three_checks():
    make = (ROOT / "Makefile").read_text()
    recipe = make.split("\nlint:", 1)[1].split("\n\n", 1)[0]
    for tool in ("ruff check", "mypy", "lint-imports"):
        assert tool in recipe, f"make lint does not run {tool}"


def test_mypy_baseline_names_existing_modules():
    """An entry whose module is gone (split, renamed, fixed and removed) must leave the list."""
    (override,) = [o for o in PYPROJECT["tool"]["mypy"]["overrides"] if o.get("ignore_errors")]
    missing = []
    for mod in override["module"]:
        rel = Path(*mod.split("."))
        if not ((ROOT / rel).with_suffix(".py").is_file() or (ROOT / rel / "__init__.py").is_file()):
            missing.append(mod)
    assert not missing, f"remove from [[tool.mypy.overrides]]: {missing}"


def test_import_contract_is_the_layer_table():
    (contract,) = PYPROJECT["tool"]["importlinter"]["contracts"]
    layers = contract["layers"]  # top first
    by_contract = {}
    for depth, line in enumerate(reversed(layers)):
        for mod in line.split(":"):
            by_contract[mod.strip().removeprefix("frankctl.")] = depth
    table = {room: layer for room, layer in LAYER.items() if room != "__init__"}
    # same rooms, same order (the contract numbers its layers densely, the table need not)
    assert set(by_contract) == set(table)
    for a in table:
        for b in table:
            assert (table[a] < table[b]) == (by_contract[a] < by_contract[b]), (a, b)


def test_architecture_page_shows_the_layer_table():
    """docs/architecture.md's layer table is tests/test_layers.py's LAYER, room for room."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    shown = {}
    for line in text.split("<!-- layers:", 1)[1].splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].isdigit():
            for room in cells[1].replace("`", "").split(","):
                shown[room.strip()] = int(cells[0])
    assert shown == {room: layer for room, layer in LAYER.items() if room != "__init__"}


def test_docs_index_links_every_page():
    index = (ROOT / "docs" / "index.md").read_text()
    pages = [p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md") if p.name != "index.md"]
    missing = [p for p in pages if f"({p})" not in index]
    assert not missing, f"docs/index.md does not link {missing}"
