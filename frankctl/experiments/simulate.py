"""`frankctl simulate` as one Python call: config in, run directory and results out."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from frankctl.config import ExperimentConfig, dump_config, load_experiment
from frankctl.experiments.arrays import ground_heights, sensor_array, sim_array
from frankctl.experiments.loop import LoopResult, NullSink, run_hops, step_columns
from frankctl.experiments.summary import summarize
from frankctl.runs import RunDir, clean_json, stop_signals
from frankctl.sim.plant import TRACE_COLUMNS
from frankctl.sim.robot import SimRobot
from frankctl.traceio import TRACE_FORMATS, trace_file


@dataclass
class RunResult:
    config: ExperimentConfig
    steps: list[dict]
    summary: dict
    run_dir: Path | None


class RunDirSink:
    """Streams steps.csv and the trace (trace.csv, or trace.arrows for ``trace_format="arrow"``)
    into a run directory as the run goes."""

    def __init__(self, run: RunDir, cfg: ExperimentConfig, trace: bool = True, trace_format: str = "csv"):
        self.steps = run.stream("steps.csv", step_columns(cfg))
        self.traces = None
        if trace:
            self.traces = (run.stream_arrow(trace_file("arrow"), TRACE_COLUMNS) if trace_format == "arrow"
                           else run.stream("trace.csv", TRACE_COLUMNS))

    def trace(self, rows: np.ndarray) -> None:
        if self.traces is not None:
            self.traces.write_array(rows)

    def step(self, row: dict) -> None:
        self.steps.write_row(row)


def make_sim_robot(cfg: ExperimentConfig) -> SimRobot:
    # Independent streams for ground and sensor noise: changing the noise never moves the ground.
    ground_rng, noise_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(2))
    return SimRobot(cfg.plant_params().to_array(), sensor_array(cfg), sim_array(cfg),
                    ground_heights(cfg, ground_rng), noise_rng)


_WARM = False


def warm_up(cfg: ExperimentConfig) -> None:
    """Compile (or load from numba's cache) the whole loop once per process, outside any timing."""
    global _WARM
    if _WARM:
        return
    short = cfg.model_copy(update={"commands": cfg.commands.model_copy(update={"hops": 1})})
    run_hops(short, make_sim_robot(short), NullSink())
    _WARM = True


def run_simulation(cfg: ExperimentConfig, *, out: Path | None = None, root: Path = Path("results"),
                   write: bool = True, trace: bool = True, trace_format: str = "csv", overrides: list[str] | None = None,
                   stem: str = "run", argv: list[str] | None = None,
                   on_hop: Callable[[int, dict], None] | None = None) -> RunResult:
    """Run one simulated experiment; with ``write`` a run directory is created and filled."""
    if trace_format not in TRACE_FORMATS:
        raise ValueError(f"trace_format must be one of {', '.join(TRACE_FORMATS)}, got {trace_format!r}")
    warm_up(cfg)
    robot = make_sim_robot(cfg)
    run = None
    sink = NullSink()
    if write:
        run = RunDir.create(out, root, stem, cfg.seed)
        run.write_start(dump_config(cfg), overrides or [], cfg.seed, cfg.kind, cfg.robot.params_hash(),
                        cfg.plant_params().params_hash(), argv)
        sink = RunDirSink(run, cfg, trace, trace_format)
    res: LoopResult | None = None
    try:
        with stop_signals():  # SIGTERM like Ctrl-C: run_hops ends the run as interrupted
            res = run_hops(cfg, robot, sink, on_hop)
    finally:
        if run is not None:
            if res is None:
                run.write_status("error", "exception during the run", 0)
            run.close()
    summary = summarize(cfg, res)
    if run is not None:
        run.write_json("summary.json", clean_json(summary))
        run.write_status(res.status, res.reason, len(res.steps))
    return RunResult(cfg, res.steps, summary, run.path if run else None)


def simulate(config_path: str | Path, overrides: list[str] | None = None, seed: int | None = None,
             **kwargs) -> RunResult:
    """Load a config file (with `--set`-style overrides) and run it: the notebook entry point."""
    cfg, _ = load_experiment(config_path, overrides, seed)
    return run_simulation(cfg, overrides=overrides, stem=Path(config_path).stem, **kwargs)
