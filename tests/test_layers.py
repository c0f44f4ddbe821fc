"""Dependencies point one way (issue 24): a module imports only from its own layer or below.

Every ``import frankctl.X`` / ``from frankctl.X import`` in the package, at module level or inside
a function, is read from the source (ast), so a back-import anywhere fails here, named by file
and line. The layers, bottom to top:

0. foundations: params, layout (and layout_spec, the tables its constants are generated from),
   userfiles, gformat, the package itself
1. the model: model (the generated equations and hybrid maps)
2. estimation
3. control (the compiled controller, its references and gains)
4. planning (the planners, above the controller they plan for)
5. sim (the plants; they run the controller's compiled tick)
6. config, plausibility, limits, runs and traceio (the schema and its warnings; the run directory and
   its files)
7. build (config -> arrays and the simulated robot)
8. hardware and sysid (robots and fits over the link and logs)
9. experiments and sweep (what runs on the robots)
10. report (figures and pages of finished runs)
11. cli and api (the edges)
"""
from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "frankctl"

LAYER = {
    "__init__": 0, "params": 0, "layout": 0, "layout_spec": 0, "userfiles": 0, "gformat": 0, "terrain": 0,
    "model": 1, "estimation": 2, "control": 3, "planning": 4, "sim": 5,
    "config": 6, "plausibility": 6, "limits": 6, "runs": 6, "traceio": 6, "build": 7, "hardware": 8, "sysid": 8,
    "experiments": 9, "sweep": 9, "report": 10, "cli": 11, "api": 11,
}

# Back-imports still there, each with the reason it is not yet gone. This list only shrinks: a
# new entry is a new back-import. Empty since the replicate page and the sysid fit report moved
# into report/ (report/replicate.py, report/fitpage.py).
KNOWN: set[tuple[str, str]] = set()


def _room(path: Path) -> str:
    rel = path.relative_to(PKG)
    return rel.parts[0].removesuffix(".py")


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "frankctl":
                for alias in node.names:
                    yield node.lineno, alias.name
            elif node.module.startswith("frankctl."):
                yield node.lineno, node.module.split(".")[1]
        elif isinstance(node, ast.ImportFrom) and node.level == 1 and path.parent != PKG:
            continue  # a sibling in the same room
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("frankctl."):
                    yield node.lineno, alias.name.split(".")[1]


def test_every_room_has_a_layer():
    rooms = {_room(p) for p in PKG.rglob("*.py")}
    assert rooms <= set(LAYER), f"rooms without a layer in tests/test_layers.py: {sorted(rooms - set(LAYER))}"


def test_imports_point_down():
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        room = _room(path)
        rel = path.relative_to(PKG).as_posix()
        for line, target in _imports(path):
            if target not in LAYER or target == room:
                continue
            if LAYER[target] > LAYER[room] and (rel, target) not in KNOWN:
                bad.append(f"frankctl/{rel}:{line} ({room}, layer {LAYER[room]}) imports {target} (layer {LAYER[target]})")
    assert not bad, "back-imports:\n" + "\n".join(bad)


def test_known_back_imports_are_still_there():
    """An entry of KNOWN that no longer happens must go from the list (so the list only shrinks)."""
    seen = {(path.relative_to(PKG).as_posix(), t) for path in PKG.rglob("*.py") for _, t in _imports(path)}
    stale = KNOWN - seen
    assert not stale, f"remove from KNOWN, they are fixed: {sorted(stale)}"
