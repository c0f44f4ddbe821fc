"""`frankctl compile`: numba's on-disk cache built as a visible setup step.

A fresh install (or an edit to compiled source: frankctl keys NUMBA_CACHE_DIR on that source)
has no machine code; the first run compiles for minutes. Here the compile is split into stages,
one per code path a shipped config takes, each a one-hop run (``warm_up``) that compiles, or
loads from the cache, what that path calls. Numba fires its ``numba:compile`` event only on a
cache miss, so :class:`CompileCounter` counts functions actually compiled and names the one
compiling now; a warm cache compiles nothing and the stages take seconds.

Stages share most of the core (plant, controller, model), so a stage after the first compiles
only its own additions. Measured from an empty NUMBA_CACHE_DIR (`NUMBA_CACHE_DIR=$(mktemp -d)
frankctl compile`, on the shared 2-core machine at load 8-12, CPU seconds as it prints them):
apex height 54 functions, 173 s CPU; step length 41 more, 38 s; the other simulated stages 0-1
function, about a second; hardware 9, 64 s. Two processes (``--jobs 2``, not timed cold: inferred from these
figures) cannot beat one: the second stage would compile the same shared core again while the
first has not cached it yet (numba never waits for another process), about twice the CPU for
a wall time no shorter than the first stage's. Hence ``jobs=1`` by default and `make demo`
compiling only the stage it runs (``--only apex_height``).
"""
from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@dataclass(frozen=True)
class Stage:
    """One code path: a shipped config (relative to configs/) run for one hop."""

    name: str
    config: str
    why: str
    hardware: bool = False   # the host loop and emulator entry points instead of a simulated hop


# In order of need: `make demo` runs apex_height.yaml, so its stage comes first and a demo can
# start as soon as it is done.
STAGES = (
    Stage("apex height", "apex_height.yaml", "the default run: PFL, model touch-down law, trace writer"),
    Stage("step length", "step_length.yaml", "the step-length planner (grid and Nelder-Mead, compiled)"),
    Stage("baseline", "apex_height_baseline.yaml", "the Fig. 2 baseline controller"),
    Stage("realistic", "apex_height_realistic.yaml", "sensor noise, the Kalman-gain estimator, RLS, rough ground"),
    Stage("step length, realistic", "step_length_realistic.yaml", "the step-length path with noise and Raibert"),
    Stage("paper", "paper/fig2_forward.yaml", "the paper's method as printed (reduced PFL)"),
    # the host loop calls the controller's tick, the horizon and the event location one by one
    # from Python, and the emulator the plant: entry points a simulated run never calls alone
    Stage("hardware", "apex_height.yaml", "run-hardware's host loop and the emulator's plant", hardware=True),
)


def _name(dispatcher) -> str:
    f = dispatcher.py_func
    return f"{f.__module__.removeprefix('frankctl.')}.{f.__qualname__}"


class CompileCounter:
    """Listens to numba's ``numba:compile`` event (fired only when numba compiles, never on a
    cache hit). ``on_function(name, n_done, elapsed_s)`` is called as each function starts
    compiling; callees compile inside their caller, so ``current`` is the innermost one. Only
    functions outside numba itself are counted."""

    def __init__(self, on_function: Callable[[str, int, float], None] | None = None):
        from numba.core import event

        class _Listener(event.Listener):
            def on_start(inner, ev):
                name = _name(ev.data["dispatcher"])
                # numba's own helpers (array allocation, ...) compile inside frankctl's functions;
                # they are not what a person waits for, and their number varies with numba
                ours = not name.startswith("numba.")
                self.stack.append(name if ours else None)
                if ours and self.on_function is not None:
                    self.on_function(name, self.done, time.monotonic() - self.t0)

            def on_end(inner, ev):
                if self.stack.pop() is not None:
                    self.done += 1

        self.on_function = on_function
        self.stack: list[str] = []
        self.done = 0
        self.t0 = time.monotonic()
        self._listener = _Listener()

    @property
    def current(self) -> str | None:
        return next((n for n in reversed(self.stack) if n is not None), None)

    def __enter__(self) -> "CompileCounter":
        from numba.core import event

        self.t0 = time.monotonic()
        event.register("numba:compile", self._listener)
        return self

    def __exit__(self, *exc) -> None:
        from numba.core import event

        event.unregister("numba:compile", self._listener)


@dataclass
class StageResult:
    stage: Stage
    compiled: int        # functions numba compiled (0: all loaded from the cache)
    wall_s: float
    cpu_s: float


def run_stage(stage: Stage, on_function: Callable[[str, int, float], None] | None = None) -> StageResult:
    """Compile (or load) one stage's code path in this process."""
    from frankctl.config.load import load_experiment
    from frankctl.experiments import simulate

    t0, c0 = time.monotonic(), time.process_time()
    cfg, _ = load_experiment(CONFIGS / stage.config, [])
    with CompileCounter(on_function) as counter:
        if stage.hardware:
            from frankctl.experiments.hardware import warm_host
            from frankctl.hardware.emulated_plant import warm_plant

            warm_host(cfg)
            warm_plant(cfg)
        else:
            simulate._WARM = False  # warm_up runs once per process; every stage runs its own path
            simulate.warm_up(cfg)
        if stage.config == "apex_height.yaml":  # the demo writes trace.csv
            from frankctl import gformat

            gformat.warm()
    return StageResult(stage, counter.done, time.monotonic() - t0, time.process_time() - c0)


def _worker(index: int, stage: Stage, queue) -> StageResult:
    def on_function(name: str, done: int, elapsed: float) -> None:
        queue.put((index, name, done, elapsed))

    return run_stage(stage, on_function)


def select(names: list[str] | None) -> tuple[Stage, ...]:
    """The stages whose key (the config's stem, ``apex_height``, ``paper/fig2_forward``, or
    ``hardware``) is in names; all
    for none. ValueError names an unknown one."""
    if not names:
        return STAGES
    stems = {stage_key(st): st for st in STAGES}
    for n in names:
        if n not in stems:
            raise ValueError(f"--only {n!r}: not a stage (one of {', '.join(stems)})")
    return tuple(st for st in STAGES if stage_key(st) in names)


def stage_key(stage: Stage) -> str:
    return "hardware" if stage.hardware else stage.config.removesuffix(".yaml")


def compile_all(jobs: int = 1, *, on_stage: Callable[[int, StageResult], None] | None = None,
                on_function: Callable[[int, str, int, float], None] | None = None,
                stages: tuple[Stage, ...] = STAGES) -> list[StageResult]:
    """Run every stage, in ``jobs`` processes (1: in this one, in order). ``on_stage(i, result)``
    as each finishes; ``on_function(i, name, n_done, elapsed_s)`` as a function starts compiling."""
    if jobs <= 1:
        out = []
        for i, st in enumerate(stages):
            res = run_stage(st, _tagged(on_function, i) if on_function else None)
            out.append(res)
            if on_stage:
                on_stage(i, res)
        return out
    return _compile_parallel(jobs, stages, on_stage, on_function)


def _tagged(on_function: Callable[[int, str, int, float], None], i: int) -> Callable[[str, int, float], None]:
    def tagged(name: str, done: int, elapsed: float) -> None:
        on_function(i, name, done, elapsed)

    return tagged


def _compile_parallel(jobs, stages, on_stage, on_function) -> list[StageResult]:
    import multiprocessing as mp
    import queue as _queue
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # spawn: a fresh interpreter per worker, never a fork of a process holding LLVM state
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        q = manager.Queue()
        results: dict[int, StageResult] = {}
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            pending = {pool.submit(_worker, i, st, q): i for i, st in enumerate(stages)}
            while pending:
                done, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(q, on_function, _queue)
                for fut in done:
                    i = pending.pop(fut)
                    results[i] = fut.result()
                    if on_stage:
                        on_stage(i, results[i])
            _drain(q, on_function, _queue)
    return [results[i] for i in range(len(stages))]


def _drain(q, on_function, _queue) -> None:
    while True:
        try:
            item = q.get_nowait()
        except _queue.Empty:
            return
        if on_function:
            on_function(*item)


@contextmanager
def compile_status(write: Callable[[str], None], every_s: float = 5.0) -> Iterator[CompileCounter]:
    """Progress for a run that must compile first: a line naming what compiles, how many
    functions are done and the time so far, at most every ``every_s`` seconds (numba holds the
    interpreter while it compiles, so a line is written only as a function starts)."""
    last = [-every_s]

    def on_function(name: str, done: int, elapsed: float) -> None:
        if elapsed - last[0] >= every_s:
            last[0] = elapsed
            write(f"  compiling {name} ({done} done, {elapsed:.0f} s)")

    with CompileCounter(on_function) as counter:
        yield counter
    if counter.done:
        write(f"  compiled {functions(counter.done)} in {time.monotonic() - counter.t0:.0f} s "
              "(cached for later runs; `frankctl compile` builds the whole cache)")


def functions(n: int) -> str:
    return f"{n} function{'' if n == 1 else 's'}"
