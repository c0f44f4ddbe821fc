"""frankctl's compiled code comes from its own cache directory, keyed on every compiled source
(frankctl/__init__.py), however the process imported numba."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
{first}
import frankctl.planning.apex as A
print(A.predicted_apex_state._cache._cache_path)
"""


@pytest.mark.parametrize("first", ["", "import numba"], ids=["frankctl-first", "numba-first"])
def test_compiled_functions_use_the_source_keyed_cache(first):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = "/nonexistent-xdg"  # where frankctl keys it; nothing is written here
    out = subprocess.run([sys.executable, "-c", PROBE.format(first=first)], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True).stdout.strip()
    # numba's default, __pycache__ beside the sources, is keyed per file only: a function found
    # there may carry a changed callee's old machine code
    assert out.startswith("/nonexistent-xdg/frankctl/numba/"), out
    assert "__pycache__" not in out
