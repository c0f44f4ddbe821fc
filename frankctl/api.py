"""frankctl from Python (notebooks, scripts): the public functions, in one place.

    from frankctl import api
    res = api.simulate("configs/apex_height.yaml", ["commands.hops=10"], write=False)
    res.summary["apex_error_pct_mean"], res.trace["L"], res.steps_array()["h_apex"]
    run = api.report_run(res)                 # the report's view of it, nothing on disk
    api.figures.apex_tracking(run)            # the report's figures, as matplotlib Figures

Everything here is also reachable where it is defined; this module only names what is meant
to stay stable (examples/quickstart.ipynb uses it, tests/cli/test_notebook.py runs that).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from frankctl.config.load import dump_config, load_experiment  # noqa: F401 - public
from frankctl.config.schema import ExperimentConfig
from frankctl.experiments.simulate import RunResult, run_simulation, simulate  # noqa: F401 - public
from frankctl.params import RobotParams, load_params  # noqa: F401 - public
from frankctl.report import figures  # noqa: F401 - public: the report's figure functions
from frankctl.report import make_report  # noqa: F401 - public
from frankctl.report.rundir import LoadedRun, Table, load_run  # noqa: F401 - public

# The report's run was called RunDir before it was told apart from the writer (frankctl.runs.rundir.
# RunWriter); the old name stays here, where notebooks and scripts import it.
RunDir = LoadedRun

__all__ = ["ExperimentConfig", "LoadedRun", "RobotParams", "RunDir", "RunResult", "dump_config", "figures", "load_experiment",
           "load_params", "load_run", "make_report", "report_run", "run_simulation", "simulate"]


def _table(columns: dict[str, np.ndarray]) -> Table:
    n = len(next(iter(columns.values()))) if columns else 0
    return Table(columns={k: np.asarray(v, dtype=float) for k, v in columns.items()}, n_rows=n)


def report_run(res: RunResult, name: str = "run") -> LoadedRun:
    """A simulated result as the report reads a run directory, without writing one: what the
    figure functions (``figures.apex_tracking(run)``, ``figures.stance_tracking(run, hops)``...)
    take. Needs the trace in memory for the stance figures (``write=False`` keeps it)."""
    steps = res.steps_array()
    trace = None if res.trace is None else _table({c: res.trace[c] for c in res.trace.dtype.names or ()})
    config: dict[str, Any] = res.config.model_dump(mode="json")
    summary = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in res.summary.items()}
    return LoadedRun(path=Path(res.run_dir or f"<memory:{name}>"), name=name, config=config,
                  metadata={"kind": res.config.kind, "seed": res.config.seed},
                  status={"status": res.summary.get("status"), "reason": res.summary.get("reason", ""),
                          "hops": len(res.steps)},
                  summary=summary, overrides=None,
                  steps=_table({c: steps[c] for c in steps.dtype.names or ()}), trace=trace)
