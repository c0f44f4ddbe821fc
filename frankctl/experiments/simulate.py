"""`frankctl simulate` as one Python call: config in, run directory and results out."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import os

import numpy as np

from frankctl import gformat
from frankctl.config.load import dump_config, load_experiment
from frankctl.config.schema import ExperimentConfig
from frankctl.build import make_sim_robot
from frankctl.experiments.loop import LoopResult, MemorySink, NullSink, run_hops, step_columns
from frankctl.experiments.summary import summarize
from frankctl.runs.rundir import RunWriter, clean_json
from frankctl.runs.signals import stop_signals
from frankctl.sim.plant import TRACE_COLUMNS
from frankctl.traceio import TRACE_FORMATS, trace_file


@dataclass
class RunResult:
    """One simulated run. ``trace`` is the controller-rate log (trace.csv's columns, one row a
    tick) as a numpy structured array, kept in memory when asked (``keep_trace``; the default
    when nothing is written), else None; :meth:`trace_frame` gives it as a pandas DataFrame."""

    config: ExperimentConfig
    steps: list[dict]
    summary: dict
    run_dir: Path | None
    trace: np.ndarray | None = None

    def trace_frame(self):
        """The trace as a pandas DataFrame (pandas is not a frankctl dependency: install it)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("trace_frame() needs pandas (pip install pandas); RunResult.trace is the "
                              "same data as a numpy structured array") from None
        if self.trace is None:
            raise ValueError("no trace kept: run with keep_trace=True (the default with write=False)")
        return pd.DataFrame(self.trace)

    def steps_array(self) -> np.ndarray:
        """steps.csv's rows as a numpy structured array (float columns, NaN where empty)."""
        return steps_array(self.steps)


def as_structured(rows: np.ndarray, columns: tuple[str, ...]) -> np.ndarray:
    """A float matrix with one column per name as a structured array (``a["L"]``)."""
    out = np.empty(len(rows), dtype=[(c, np.float64) for c in columns])
    for i, c in enumerate(columns):
        out[c] = rows[:, i]
    return out


def steps_array(steps: list[dict]) -> np.ndarray:
    """steps.csv's rows (dicts) as a structured array: float columns, NaN where a row lacks the key
    or its value is not a number."""
    names = list(dict.fromkeys(k for row in steps for k in row))

    def num(v) -> float:
        try:
            return float(v)
        except (TypeError, ValueError):
            return float("nan")

    return as_structured(np.array([[num(r.get(n)) for n in names] for r in steps], dtype=float).reshape(
        len(steps), len(names)), tuple(names))


class TeeSink:
    """Every row to each sink (a run directory and memory)."""

    def __init__(self, *sinks):
        self.sinks = sinks

    def trace(self, rows: np.ndarray) -> None:
        for s in self.sinks:
            s.trace(rows)

    def step(self, row: dict) -> None:
        for s in self.sinks:
            s.step(row)


class RunDirSink:
    """Streams steps.csv and the trace (trace.csv, or trace.arrows for ``trace_format="arrow"``)
    into a run directory as the run goes."""

    def __init__(self, run: RunWriter, cfg: ExperimentConfig, trace: bool = True, trace_format: str = "csv"):
        self.steps = run.stream("steps.csv", step_columns(cfg))
        self.traces = None
        if trace:
            if trace_format == "arrow":
                self.traces = run.stream_arrow(trace_file("arrow"), TRACE_COLUMNS)
            else:
                gformat.warm()  # compile or load before the run, not inside its first phase
                self.traces = run.stream_floats(trace_file("csv"), TRACE_COLUMNS)

    def trace(self, rows: np.ndarray) -> None:
        if self.traces is not None:
            self.traces.write_array(rows)

    def step(self, row: dict) -> None:
        self.steps.write_row(row)


_WARM = False

COMPILE_NOTE = "compiling the simulator (once per install, a few minutes)"


def compile_cache_cold() -> bool:
    """True when numba has no cached machine code for the simulated loop yet (a fresh install,
    or a change to compiled source: frankctl keys NUMBA_CACHE_DIR on that source), so the first
    run will spend tens of seconds compiling it (README: about 75 s on this 2-core machine)."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    if not cache:
        return True
    # plant.run_ticks is the loop's innermost kernel; its index appears when it is cached
    return not any(Path(cache).glob("sim_*/plant.run_ticks-*.nbi"))


def warm_up(cfg: ExperimentConfig, on_compile: Callable[[], None] | None = None) -> None:
    """Compile (or load from numba's cache) the whole loop once per process, outside any timing.
    ``on_compile`` is called first when the cache is cold (to tell the user why nothing moves)."""
    global _WARM
    if _WARM:
        return
    if on_compile is not None and compile_cache_cold():
        on_compile()
    short = cfg.model_copy(update={"commands": cfg.commands.model_copy(update={"hops": 1})})
    if run_hops(short, make_sim_robot(short), NullSink()).status == "interrupted":
        # run_hops ends a run on Ctrl-C; this one is no run, the Ctrl-C was the command's (it
        # was lost, and the real run went on for all its hops)
        raise KeyboardInterrupt
    _WARM = True


def run_simulation(cfg: ExperimentConfig, *, out: Path | None = None, root: Path = Path("results"),
                   write: bool = True, trace: bool = True, trace_format: str = "csv", overrides: list[str] | None = None,
                   stem: str = "run", argv: list[str] | None = None,
                   on_hop: Callable[[int, dict], None] | None = None,
                   on_compile: Callable[[], None] | None = None,
                   keep_trace: bool | None = None) -> RunResult:
    """Run one simulated experiment; with ``write`` a run directory is created and filled.

    ``keep_trace`` (default: when not writing) returns the controller-rate trace in
    ``RunResult.trace``; it costs about 240 bytes a tick (1 MB per 4 s of simulated time).
    ``trace_format``: ``csv`` (trace.csv) or ``arrow`` (trace.arrows, docs/run-format.md)."""
    if trace_format not in TRACE_FORMATS:
        raise ValueError(f"trace_format must be one of {', '.join(TRACE_FORMATS)}, got {trace_format!r}")
    warm_up(cfg, on_compile)
    robot = make_sim_robot(cfg)
    run = None
    sink = NullSink()
    if write:
        run = RunWriter.create(out, root, stem, cfg.seed)
        run.write_start(dump_config(cfg), overrides or [], cfg.seed, cfg.kind, cfg.robot.params_hash(),
                        cfg.plant_params().params_hash(), argv)
        try:
            sink = RunDirSink(run, cfg, trace, trace_format)
        except BaseException:
            run.write_status("error", "the run's files could not be created", 0)
            run.close()
            raise
    memory = MemorySink() if (keep_trace if keep_trace is not None else not write) else None
    if memory is not None:
        sink = TeeSink(sink, memory)
    res: LoopResult | None = None
    failure = "exception during the run"
    try:
        with stop_signals() as stop:  # SIGTERM like Ctrl-C: run_hops ends the run as interrupted
            res = run_hops(cfg, robot, sink, on_hop)
        if res.status == "interrupted":  # the loop cannot tell Ctrl-C from SIGTERM; stop can
            res.reason = res.reason.replace("by the user", f"by {stop.what}", 1)
    except OSError as exc:  # a full disk or a vanished directory mid-run: the status says which
        failure = f"writing the run directory failed: {exc}"
        raise
    finally:
        if run is not None:
            if res is None:
                run.write_status("error", failure, 0)
            try:
                run.close()  # the trace's writer thread finishes here, and may report a failed write
            except Exception as exc:
                run.write_status("error", f"writing the run directory failed: {exc}", len(res.steps) if res else 0)
                raise
    summary = summarize(cfg, res)
    if run is not None:
        run.write_json("summary.json", clean_json(summary))
        run.write_status(res.status, res.reason, len(res.steps))
    kept = None
    if memory is not None:
        kept = as_structured(memory.trace_array if memory.rows else np.zeros((0, len(TRACE_COLUMNS))), TRACE_COLUMNS)
    return RunResult(cfg, res.steps, summary, run.path if run else None, kept)


def simulate(config_path: str | Path, overrides: list[str] | None = None, seed: int | None = None,
             **kwargs) -> RunResult:
    """Load a config file (with `--set`-style overrides) and run it: the notebook entry point.

    ``simulate("configs/apex_height.yaml", ["commands.hops=10"], write=False)`` writes nothing
    and returns steps, summary and the trace (``RunResult.trace``); keyword arguments are
    :func:`run_simulation`'s (``out=``, ``keep_trace=``, ``on_hop=``, ...)."""
    cfg, _ = load_experiment(config_path, overrides, seed)
    return run_simulation(cfg, overrides=overrides, stem=Path(config_path).stem, **kwargs)
