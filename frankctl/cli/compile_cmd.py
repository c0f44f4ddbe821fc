"""`frankctl compile`: build numba's cache with progress (run by `make setup`)."""
from __future__ import annotations

import time
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape

from frankctl.cli.common import error_line

err = Console(stderr=True, highlight=False, soft_wrap=True)  # a progress line is one line


def compile_command(
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1,
                                       help="processes (default 1: on 2 cores two processes compile the shared "
                                            "core twice; benchmarks/cold_start.py measures it)"),
    every: float = typer.Option(5.0, "--every", min=0.0, help="seconds between progress lines without a terminal"),
    only: list[str] = typer.Option([], "--only", metavar="STAGE",
                                   help="compile only this stage (its config's stem: apex_height, step_length, "
                                        "...; repeatable); default all"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="only the closing line"),
) -> None:
    """Compile the simulator (numba's on-disk cache) for every shipped code path, with progress.

    Runs each stage's config for one hop; on a warm cache it only loads and takes seconds."""
    import os

    from frankctl.experiments.compile import compile_all, functions, select

    try:
        stages = select(only)
    except ValueError as exc:
        error_line(str(exc))
        raise typer.Exit(2)
    n = len(stages)
    jobs = jobs or 1
    t0 = time.monotonic()
    live = err.is_terminal and not quiet
    last = {"t": -every}
    status = err.status("") if live else None

    def on_function(i: int, name: str, done: int, elapsed: float) -> None:
        text = f"[{i + 1}/{n}] {stages[i].name}: compiling {name} ({done} done, {time.monotonic() - t0:.0f} s)"
        if status is not None:
            status.update(escape(text))
        elif not quiet and time.monotonic() - last["t"] >= every:
            last["t"] = time.monotonic()
            err.print(escape("  " + text))

    def on_stage(i: int, res) -> None:
        if quiet:
            return
        what = f"{functions(res.compiled)} compiled" if res.compiled else "loaded from the cache"
        err.print(escape(f"[{i + 1}/{n}] {res.stage.name} ({res.stage.config}): {what}, {res.wall_s:.0f} s "
                         f"({res.cpu_s:.0f} s CPU; total {time.monotonic() - t0:.0f} s)"))

    if not quiet:
        err.print(escape(f"compiling the simulator: {n} stages in {jobs} process{'es' if jobs > 1 else ''}, "
                         f"cache {os.environ.get('NUMBA_CACHE_DIR')}"))
    try:
        if status is not None:
            status.start()
        results = compile_all(jobs, on_stage=on_stage, on_function=on_function, stages=stages)
    except KeyboardInterrupt:
        error_line("compile interrupted; what finished is cached, `frankctl compile` again resumes")
        raise typer.Exit(130) from None
    finally:
        if status is not None:
            status.stop()
    total = sum(r.compiled for r in results)
    err.print(escape(f"compile done: {functions(total)} compiled, {time.monotonic() - t0:.0f} s"))
