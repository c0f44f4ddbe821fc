"""The Python API: simulate(write=False) returns the trace; report_run feeds the figure functions."""
import csv

import numpy as np
import pytest

from frankctl import api
from frankctl.sim.plant import TRACE_COLUMNS
from tests.conftest import CONFIGS

APEX = CONFIGS / "apex_height.yaml"


@pytest.fixture(scope="module")
def in_memory():
    return api.simulate(APEX, ["commands.hops=3"], write=False)


def test_write_false_returns_the_same_trace_a_run_directory_gets(in_memory, tmp_path):
    res = in_memory
    assert res.run_dir is None and res.trace is not None
    assert res.trace.dtype.names == TRACE_COLUMNS
    written = api.simulate(APEX, ["commands.hops=3"], out=tmp_path / "run")
    assert written.trace is None  # a written run keeps no copy unless asked (keep_trace=True)
    with open(tmp_path / "run" / "trace.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(res.trace)
    for c in ("t", "L", "La", "u_leg", "L_ref"):
        np.testing.assert_allclose([float(r[c]) for r in rows], res.trace[c], rtol=1e-8, atol=1e-12)
    steps = res.steps_array()
    assert len(steps) == 3 and np.allclose(steps["h_apex"], [s["h_apex"] for s in written.steps])


def test_trace_frame_needs_pandas_or_says_so(in_memory):
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install pandas"):
            in_memory.trace_frame()
    else:
        assert list(in_memory.trace_frame().columns) == list(TRACE_COLUMNS)


def test_report_run_draws_the_report_figures_without_a_directory(in_memory):
    run = api.report_run(in_memory, name="mem")
    fig = api.figures.apex_tracking(run)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert any("apex height [m]" in lab for lab in labels)
    ax = fig.axes[0]
    ys = np.concatenate([line.get_ydata() for line in ax.get_lines()])
    assert np.isclose(ys, in_memory.steps[1]["h_apex"]).any()  # drawn from the result's own data
    fig = api.figures.stance_tracking(run, [1])
    assert len(fig.axes) >= 2
