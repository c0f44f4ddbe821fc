"""The README's measured figures are what tools/figures.py prints for the shipped configs now."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _figures():
    spec = importlib.util.spec_from_file_location("figures", ROOT / "tools" / "figures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_readme_figures_are_current():
    fig = _figures()
    shipped = fig.current_block((ROOT / "README.md").read_text())
    assert shipped == fig.block(), "README figures are stale: run `make figures` and commit README.md"
