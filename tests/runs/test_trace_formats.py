"""trace.csv's fast writer and the Arrow IPC trace (--trace-format arrow): same values, both
read by the report and by sysid, and a killed run keeps its batches."""
from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from frankctl.cli.main import app
from frankctl.runs.writers import CsvStream
from frankctl.traceio import ArrowStream, read_arrow_trace
from tests.conftest import CONFIGS

runner = CliRunner()


def test_csv_block_write_is_byte_equal_to_savetxt(tmp_path):
    rng = np.random.default_rng(3)
    rows = rng.standard_normal((257, 30)) * 10.0 ** rng.integers(-12, 12, (257, 30))
    rows[:, 1] = 7.0
    rows[3, 4], rows[4, 5], rows[5, 6], rows[6, 7] = np.nan, np.inf, -np.inf, -0.0
    for fmt in ("%.9g", "%.10g"):
        path = tmp_path / f"a{fmt[2:-1]}.csv"  # a new file each: run files are never overwritten
        s = CsvStream(path, ["c"] * 30)
        s.write_array(rows, fmt=fmt)
        s.write_array(rows[:1], fmt=fmt)
        s.close()
        want = io.StringIO()
        np.savetxt(want, rows, fmt=fmt, delimiter=",")
        np.savetxt(want, rows[:1], fmt=fmt, delimiter=",")
        assert path.read_text() == ",".join(["c"] * 30) + "\n" + want.getvalue()


def test_arrow_batches_are_on_disk_before_close_and_a_cut_batch_is_dropped(tmp_path):
    path = tmp_path / "t.arrows"
    s = ArrowStream(path, ["a", "b"], max_wait_s=0.0)  # a batch per call
    first = np.arange(10.0).reshape(5, 2)
    s.write_array(first)
    size1 = path.stat().st_size
    s.write_array(np.arange(6.0).reshape(3, 2) + 100)
    cols, n, cut = read_arrow_trace(path)  # the writer is still open: what a kill would leave
    assert n == 8 and not cut and cols["b"][-1] == 105.0
    data = path.read_bytes()
    for end in range(size1 + 1, len(data), 7):  # a kill anywhere inside the second batch
        path.write_bytes(data[:end])
        cols, n, cut = read_arrow_trace(path)
        assert n == 5 and cut and np.array_equal(cols["a"], first[:, 0])
    s.close()


def test_arrow_rows_reach_the_disk_within_max_wait(tmp_path, monkeypatch):
    import frankctl.traceio as tio

    now = [100.0]
    monkeypatch.setattr(tio.time, "monotonic", lambda: now[0])
    path = tmp_path / "t.arrows"
    s = ArrowStream(path, ["a"], max_rows=10, max_wait_s=0.5)
    s.write_array(np.ones((3, 1)))
    assert read_arrow_trace(path) == ({}, 0, True)  # gathered, not yet written
    now[0] += 0.6
    s.write_array(np.ones((2, 1)))
    assert read_arrow_trace(path)[1] == 5  # the wait bound wrote both calls' rows
    s.write_array(np.ones((10, 1)))
    assert read_arrow_trace(path)[1] == 15  # a full batch goes at once
    s.write_array(np.ones((1, 1)))
    s.close()
    assert read_arrow_trace(path)[1:] == (16, False)


def _run(tmp_path, fmt):
    out = tmp_path / fmt
    r = runner.invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--set", "commands.hops=4",
                            "--out", str(out), "-q", "--trace-format", fmt])
    assert r.exit_code == 0, r.output
    return out


def test_arrow_trace_holds_the_csv_trace_and_both_readers_take_it(tmp_path):
    from frankctl.report.rundir import load_run
    from frankctl.sysid.logs import read_log

    csv_run, arrow_run = _run(tmp_path, "csv"), _run(tmp_path, "arrow")
    assert not (arrow_run / "trace.csv").exists() and (arrow_run / "trace.arrows").exists()
    a, b = load_run(csv_run), load_run(arrow_run)
    assert not b.problems, b.problems
    assert a.trace.n_rows == b.trace.n_rows > 1000
    assert list(a.trace.columns) == list(b.trace.columns)
    for c in a.trace.columns:  # CSV keeps 9 significant digits; Arrow the float64 itself
        np.testing.assert_allclose(a.trace.columns[c], b.trace.columns[c], rtol=6e-9, atol=1e-300)
    la, lb = read_log(csv_run), read_log(arrow_run)
    assert lb.path.name == "trace.arrows" and lb.run_dir == arrow_run
    np.testing.assert_allclose(la.arrays.u_leg, lb.arrays.u_leg, rtol=6e-9)
    np.testing.assert_array_equal(la.arrays.contact, lb.arrays.contact)
    assert la.plant_params_hash == lb.plant_params_hash


def test_unknown_trace_format_exits_2_in_one_line(tmp_path):
    r = runner.invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--trace-format", "parquet",
                            "--out", str(tmp_path / "x")])
    assert r.exit_code == 2
    assert "--trace-format 'parquet'" in r.output and "csv, arrow" in r.output
    assert "Traceback" not in r.output and not (tmp_path / "x").exists()


@pytest.mark.slow
def test_a_killed_arrow_run_keeps_its_trace(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "frankctl.cli.main", "simulate", str(CONFIGS / "apex_height.yaml"),
           "--set", "commands.hops=100000", "--out", str(out), "-q", "--trace-format", "arrow"]
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            f = out / "trace.arrows"
            if f.exists() and read_arrow_trace(f)[1] >= 3 * 2048:
                break
            time.sleep(0.2)
        else:
            pytest.fail("the run wrote no trace batches in 120 s")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    cols, n, _ = read_arrow_trace(out / "trace.arrows")
    assert n >= 3 * 2048
    assert np.all(np.diff(cols["t"]) > 0)


def test_arrow_batches_split_at_max_rows_and_keep_every_value(tmp_path):
    """The stream gathers rows column by column into a batch it reuses: a call larger than a
    batch is split, and a reused batch buffer never changes a batch already written."""
    rng = np.random.default_rng(2)
    parts = [rng.standard_normal((n, 3)) for n in (5, 11, 2, 30, 1)]
    s = ArrowStream(tmp_path / "t.arrows", ["a", "b", "c"], max_rows=8, max_wait_s=1e9)
    buf = np.empty((30, 3))
    for p in parts:
        buf[:len(p)] = p
        s.write_array(buf[:len(p)])  # the caller's buffer is reused, as the robot's is
        buf[:] = np.nan
    assert read_arrow_trace(tmp_path / "t.arrows")[1] == 48  # six full batches on disk
    s.close()
    cols, n, cut = read_arrow_trace(tmp_path / "t.arrows")
    want = np.concatenate(parts)
    assert n == 49 and not cut
    for j, c in enumerate("abc"):
        np.testing.assert_array_equal(cols[c], want[:, j])
