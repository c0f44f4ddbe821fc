"""The previous code path for the benchmarks: frankctl as of a git revision, run beside this one.

``export(rev)`` unpacks that revision's tree (``git archive``) once into the temp directory;
``run(tree, code)`` runs a snippet there in a fresh interpreter (its own numba cache, since
frankctl keys the cache directory on its sources) and returns the JSON it prints last.
BEFORE is the commit the speed work (issue 15) started from.
"""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "6be09a3"


def export(rev: str = BEFORE) -> Path:
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", rev], capture_output=True, text=True,
                         check=True).stdout.strip()
    tree = Path(tempfile.gettempdir()) / f"frankctl-baseline-{sha}"
    if not (tree / "frankctl" / "__init__.py").exists():
        data = subprocess.run(["git", "-C", str(ROOT), "archive", sha], capture_output=True, check=True).stdout
        with tarfile.open(fileobj=io.BytesIO(data)) as tf:
            tf.extractall(tree, filter="data")
    return tree


def run(tree: Path, code: str, timeout: float = 1800) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("NUMBA_CACHE_DIR", None)
    r = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True,
                       timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"baseline run failed:\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])
