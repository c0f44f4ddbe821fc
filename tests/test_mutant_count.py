"""The README's mutant count is tools/mutants.py's (issue 23: a number in the docs is a command's)."""
import importlib.util
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_counts_the_mutants_there_are():
    spec = importlib.util.spec_from_file_location("frankctl_mutants", ROOT / "tools" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["frankctl_mutants"] = mod  # dataclasses look their module up there
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.modules.pop("frankctl_mutants", None)
    m = re.search(r"`make mutants` applies (\d+) plausible bugs", (ROOT / "README.md").read_text())
    assert m, "README lost its mutant count"
    assert int(m.group(1)) == len(mod.MUTANTS)


def test_every_mutant_edit_applies_exactly_once():
    # A moved or duplicated text makes `make mutants` report an error for that mutant, which the
    # suite would otherwise only learn when someone runs the (slow) check: the geometric boom's
    # derivation repeated two mutants' texts in derive.py and nothing said so.
    spec = importlib.util.spec_from_file_location("frankctl_mutants", ROOT / "tools" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["frankctl_mutants"] = mod
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.modules.pop("frankctl_mutants", None)
    bad = [(m.name, str(f), (ROOT / f).read_text().count(old)) for m in mod.MUTANTS for f, old, *_ in m.edits
           if (ROOT / f).read_text().count(old) != 1]
    assert not bad, f"mutant edits that do not apply exactly once (name, file, occurrences): {bad}"
