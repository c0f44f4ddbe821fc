"""Cold start: a fresh clone's `make demo` and `make test`, and the compile options, timed.

    .venv/bin/python benchmarks/cold_start.py [--rev HEAD] [--skip-test] [--skip-demo]
                                              [--options] [--workdir /tmp/frankctl-cold]

Fresh clone: ``git clone`` of this repository at --rev into --workdir, with its own empty
XDG_CACHE_HOME (so numba's cache is cold, as on a new machine; pip's download cache is the
user's, as a second install on a machine would find it), then each step of `make demo` timed:
the venv and pip install, ``frankctl compile --only apex_height`` (the demo's stage of numba's
cache), the demo run with its report; then `make test` (the remaining stages, then pytest). --options times the compile alone from an empty
NUMBA_CACHE_DIR three ways: the stages in 1 process, in 2 processes, and only the demo's stage
(what a lazy first run compiles before its first hop).

Printed with the machine's load average and CPU count: on a shared machine wall time scales
with load, CPU time much less (both are printed).
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(label: str, argv: list[str], cwd: Path, env: dict, log: Path) -> tuple[float, float, int]:
    """Run argv, output to log; print and return (wall s, CPU s of the children, exit code)."""
    c0, t0 = _cpu_children(), time.monotonic()
    with open(log, "ab") as f:
        f.write(f"\n$ {' '.join(argv)}\n".encode())
        f.flush()
        rc = subprocess.run(argv, cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT).returncode
    wall, cpu = time.monotonic() - t0, _cpu_children() - c0
    print(f"  {label:<46} {wall:8.1f} s wall {cpu:8.1f} s CPU  exit {rc}  (load {os.getloadavg()[0]:.1f})",
          flush=True)
    return wall, cpu, rc


def fresh_clone(rev: str, workdir: Path, skip_demo: bool, skip_test: bool) -> None:
    clone = workdir / "clone"
    cache = workdir / "xdg_cache"
    shutil.rmtree(workdir, ignore_errors=True)
    workdir.mkdir(parents=True)
    cache.mkdir()
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    subprocess.run(["git", "-C", str(clone), "checkout", "-q", rev], check=True)
    env = {**os.environ, "XDG_CACHE_HOME": str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("VIRTUAL_ENV", None)
    # pip's download cache is kept: a fresh clone on a machine that has installed the
    # dependencies once; without it the figure is the network's
    env.setdefault("PIP_CACHE_DIR", str(Path.home() / ".cache" / "pip"))
    log = workdir / "log.txt"
    print(f"fresh clone of {rev} in {clone} (log {log}); empty numba cache under {cache}")
    total = 0.0
    if not skip_demo:
        print("make demo, stage by stage:")
        # make demo = the venv's stamp, `frankctl compile` (make setup), the run: timed apart
        w, _, rc = timed("venv and pip install -e (make .venv/.installed)", ["make", ".venv/.installed"],
                         clone, env, log)
        total += w
        w, _, rc = timed("frankctl compile --only apex_height (demo's stage)",
                         [".venv/bin/frankctl", "compile", "--only", "apex_height"], clone, env, log)
        total += w
        w2, _, rc2 = timed("frankctl simulate configs/apex_height.yaml --report",
                           [".venv/bin/frankctl", "simulate", "configs/apex_height.yaml", "--report", "-q"],
                           clone, env, log)
        total += w2
        print(f"  {'make demo in all':<46} {total:8.1f} s wall")
    if not skip_test:
        # make setup's `frankctl compile` (the stages the demo left) and pytest, as `make test` runs them
        timed("make test (CI=true): frankctl compile, then pytest", ["make", "test"], clone, {**env, "CI": "true"}, log)


def compile_options(workdir: Path) -> None:
    """The compile alone, from an empty cache, each option in a fresh interpreter."""
    py = sys.executable
    print("compile from an empty NUMBA_CACHE_DIR (fresh interpreter each):")
    for label, argv in (
        ("frankctl compile --jobs 1 (all stages)", [py, "-m", "frankctl.cli.main", "compile", "-q", "--jobs", "1"]),
        ("frankctl compile --jobs 2 (all stages)", [py, "-m", "frankctl.cli.main", "compile", "-q", "--jobs", "2"]),
        ("demo's stage only (a first run's compile)",
         [py, "-c", "from frankctl.experiments.compile import STAGES, run_stage; "
                    "r = run_stage(STAGES[0]); print(r.compiled, 'functions')"]),
    ):
        cache = Path(tempfile.mkdtemp(prefix="numba_", dir=workdir))
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
        timed(label, argv, ROOT, env, workdir / "options_log.txt")
        shutil.rmtree(cache, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rev", default="HEAD")
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "frankctl-cold")
    ap.add_argument("--skip-demo", action="store_true")
    ap.add_argument("--skip-test", action="store_true", help="no `make test` (ten minutes of two cores)")
    ap.add_argument("--options", action="store_true", help="time the compile options too")
    ap.add_argument("--no-clone", action="store_true", help="only --options")
    a = ap.parse_args()
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start")
    a.workdir.mkdir(parents=True, exist_ok=True)
    if not a.no_clone:
        fresh_clone(a.rev, a.workdir, a.skip_demo, a.skip_test)
    if a.options:
        compile_options(a.workdir)


if __name__ == "__main__":
    main()
