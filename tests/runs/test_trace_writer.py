"""trace.csv's writer thread (frankctl.runs.writers.BackgroundCsvStream): savetxt's bytes in order, rows
on disk while the run goes, a bound on what a kill can lose, everything kept on Ctrl-C/SIGTERM,
and the thread's errors raised where the run can see them. No wall-clock assertions: the thread
is held at a gate, and the stream's clock is a fake."""
from __future__ import annotations

import errno
import io
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from frankctl.runs.writers import BackgroundCsvStream
from tests.conftest import CONFIGS

HANG = 60.0  # s: only a guard against a hung test, never a figure under test


def savetxt_bytes(rows: np.ndarray) -> str:
    buf = io.StringIO()
    np.savetxt(buf, rows, fmt="%.9g", delimiter=",")
    return buf.getvalue()


class Gate:
    """Stands in for the stream's formatter: holds the writer thread until opened."""

    def __init__(self, real, fail: BaseException | None = None):
        self.real, self.fail = real, fail
        self.open, self.entered = threading.Event(), threading.Event()

    def format(self, rows):
        self.entered.set()
        assert self.open.wait(HANG)
        if self.fail is not None:
            raise self.fail
        return self.real.format(rows)


def rows_on_disk(path: Path) -> int:
    return path.read_bytes().count(b"\n") - 1


def test_chunks_through_a_small_ring_give_savetxt_bytes_in_order(tmp_path):
    rng = np.random.default_rng(5)
    chunks = [rng.standard_normal((n, 4)) * 10.0 ** rng.integers(-9, 9, (n, 4))
              for n in (1, 3, 7, 2, 40, 5, 13, 100, 1)]  # 40 and 100 exceed the 16-row ring
    chunks[2][0] = [np.nan, -0.0, np.inf, 123456789.5]
    s = BackgroundCsvStream(tmp_path / "t.csv", ["a", "b", "c", "d"], ring_rows=16)
    buf = np.empty((100, 4))
    for c in chunks:
        buf[:len(c)] = c
        s.write_array(buf[:len(c)])  # the caller's buffer is reused, as the robot's is
        buf[:] = -1.0
    s.close()
    assert (tmp_path / "t.csv").read_text() == "a,b,c,d\n" + savetxt_bytes(np.concatenate(chunks))


def test_rows_reach_the_disk_while_the_stream_is_open(tmp_path):
    path = tmp_path / "t.csv"
    s = BackgroundCsvStream(path, ["a", "b"])
    s.write_array(np.arange(10.0).reshape(5, 2))
    deadline = time.monotonic() + HANG
    while rows_on_disk(path) < 5 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert path.read_text() == "a,b\n0,1\n2,3\n4,5\n6,7\n8,9\n"  # what a kill now would leave
    s.close()


def test_a_writer_that_falls_behind_holds_the_run_once_rows_are_max_wait_old(tmp_path):
    path = tmp_path / "t.csv"
    s = BackgroundCsvStream(path, ["a"], max_wait_s=0.25)
    now = [100.0]
    s._clock = lambda: now[0]
    gate = s._formatter = Gate(s._formatter)
    s.write_array(np.ones((3, 1)))
    assert gate.entered.wait(HANG)  # the thread has the first rows and is held
    now[0] += 0.2
    s.write_array(np.ones((2, 1)))  # rows 0.2 s old: the run goes on
    now[0] += 0.1
    done = threading.Event()
    t = threading.Thread(target=lambda: (s.write_array(np.ones((1, 1))), done.set()))
    t.start()
    assert not done.wait(0.3)  # 0.3 s old: the run waits for the writer
    assert rows_on_disk(path) == 0
    gate.open.set()
    t.join(HANG)
    assert done.is_set() and rows_on_disk(path) == 6  # it returned once everything was written
    s.close()


def test_a_full_ring_waits_for_the_writer_and_loses_nothing(tmp_path):
    path = tmp_path / "t.csv"
    s = BackgroundCsvStream(path, ["a"], ring_rows=8)
    gate = s._formatter = Gate(s._formatter)
    rows = np.arange(30.0)[:, None]
    t = threading.Thread(target=lambda: s.write_array(rows))
    t.start()
    assert gate.entered.wait(HANG)
    t.join(0.3)
    assert t.is_alive()  # 30 rows do not fit in 8 while the writer is held
    gate.open.set()
    t.join(HANG)
    s.close()
    assert path.read_text() == "a\n" + "".join(f"{i}\n" for i in range(30))


def test_an_error_in_the_writer_is_raised_in_the_run_and_close_does_not_repeat_it(tmp_path):
    s = BackgroundCsvStream(tmp_path / "t.csv", ["a"])
    full = OSError(errno.ENOSPC, "No space left on device")
    gate = s._formatter = Gate(s._formatter, fail=full)
    gate.open.set()
    s.write_array(np.ones((2, 1)))
    with pytest.raises(OSError, match="No space left"):
        s.sync()
    with pytest.raises(OSError, match="No space left"):  # later rows cannot be written either
        s.write_array(np.ones((2, 1)))
    s.close()  # in the run's finally: must not replace the error on its way up
    with pytest.raises(ValueError, match="t.csv is closed"):
        s.write_array(np.ones((1, 1)))


def test_close_raises_an_error_nobody_saw(tmp_path):
    s = BackgroundCsvStream(tmp_path / "t.csv", ["a"])
    gate = s._formatter = Gate(s._formatter, fail=OSError(errno.EIO, "Input/output error"))
    s.write_array(np.ones((2, 1)))
    gate.open.set()
    with pytest.raises(OSError, match="Input/output error"):
        s.close()


def _simulate(tmp_path, hops):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "frankctl.cli.main", "simulate", str(CONFIGS / "apex_height.yaml"),
           "--set", f"commands.hops={hops}", "--out", str(out), "-q"]
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    return out, subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait_for_rows(proc, path: Path, n: int) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if path.exists() and rows_on_disk(path) >= n:
            return
        assert proc.poll() is None, "the run ended before it wrote the rows"
        time.sleep(0.05)
    pytest.fail(f"the run wrote fewer than {n} trace rows in 120 s")


def _complete_rows(path: Path) -> tuple[np.ndarray, bytes]:
    data = path.read_bytes()
    body, _, cut = data.rpartition(b"\n")
    lines = body.split(b"\n")[1:]
    rows = np.array([[float(v) for v in line.split(b",")] for line in lines])
    return rows, cut


@pytest.mark.slow
def test_a_killed_csv_run_keeps_its_trace_rows_in_order(tmp_path):
    out, proc = _simulate(tmp_path, 100000)
    try:
        _wait_for_rows(proc, out / "trace.csv", 3 * 2048)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    rows, cut = _complete_rows(out / "trace.csv")
    assert len(rows) >= 3 * 2048 and rows.shape[1] == 30
    assert np.all(np.diff(rows[:, 0]) > 0)  # the controller clock t, tick after tick
    assert len(cut.split(b",")) <= 30  # at most one row cut by the kill, at the end


@pytest.mark.slow
def test_sigterm_flushes_every_trace_row_the_run_made(tmp_path):
    import json

    out, proc = _simulate(tmp_path, 100000)
    try:
        _wait_for_rows(proc, out / "steps.csv", 5)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(120)
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "interrupted"
    rows, cut = _complete_rows(out / "trace.csv")
    assert cut == b""  # the file ends with a complete row
    steps = np.genfromtxt(out / "steps.csv", delimiter=",", names=True)
    assert len(steps) == status["hops"] >= 5
    # every tick up to the interruption: up to the last apex at least, and none missing
    dt = np.diff(rows[:, 0])
    assert np.all(dt > 0) and dt.max() < 1.5 * np.median(dt)
    assert rows[-1, 0] > steps["t_apex"][-1] - 2 * np.median(dt)


def test_close_waits_for_every_row_even_through_a_second_ctrl_c(tmp_path):
    path = tmp_path / "t.csv"
    s = BackgroundCsvStream(path, ["a"])
    gate = s._formatter = Gate(s._formatter)
    s.write_array(np.arange(5.0)[:, None])
    assert gate.entered.wait(HANG)
    real_join, calls = s._thread.join, []

    def join(timeout=None):  # the user presses Ctrl-C again while the rows are flushed
        calls.append(timeout)
        if len(calls) == 1:
            gate.open.set()
            raise KeyboardInterrupt
        real_join(timeout)

    s._thread.join = join
    with pytest.raises(KeyboardInterrupt):
        s.close()
    assert len(calls) == 2 and path.read_text() == "a\n0\n1\n2\n3\n4\n"


def test_an_interrupted_simulation_keeps_every_row_it_handed_over(tmp_path):
    """Ctrl-C at hop 5 (run_hops ends the run as interrupted): trace.csv holds exactly the
    rows of the run's in-memory trace, as savetxt writes them."""
    from frankctl.experiments.simulate import simulate

    def stop(hop, row):
        if hop == 5:
            raise KeyboardInterrupt

    res = simulate(CONFIGS / "apex_height.yaml", ["commands.hops=50"], out=tmp_path / "run",
                   keep_trace=True, on_hop=stop)
    assert res.summary["status"] == "interrupted" and len(res.steps) == 6
    mem = np.column_stack([res.trace[c] for c in res.trace.dtype.names])
    text = (tmp_path / "run" / "trace.csv").read_text()
    assert text.split("\n", 1)[1] == savetxt_bytes(mem) and len(mem) > 1000


def test_a_run_directory_streams_the_trace_as_documented(tmp_path):
    """docs/run-format.md "How the trace is written": ring 16384 rows, a batch 4096 rows or
    50 ms, a kill loses at most 0.25 s of rows."""
    from frankctl.runs.rundir import RunWriter

    run = RunWriter.create(tmp_path / "run", tmp_path, "t", 0)
    s = run.stream_floats("trace.csv", ["a"])
    assert isinstance(s, BackgroundCsvStream)
    assert (len(s._ring), s.batch_rows, s.batch_wait_s, s.max_wait_s) == (16384, 4096, 0.05, 0.25)
    run.close()


def test_a_write_that_fails_at_close_leaves_the_run_marked_error(tmp_path, monkeypatch):
    """The writer thread's last write can fail after the last row (a full disk at the end):
    the run then says so in status.json instead of staying "running"."""
    import json

    from frankctl.config.load import load_experiment
    from frankctl.experiments.simulate import run_simulation
    from frankctl.runs.writers import BackgroundCsvStream

    real_close = BackgroundCsvStream.close

    def failing_close(self):
        real_close(self)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(BackgroundCsvStream, "close", failing_close)
    cfg, _ = load_experiment(CONFIGS / "apex_height.yaml", ["commands.hops=1"])
    with pytest.raises(OSError):
        run_simulation(cfg, out=tmp_path / "run", root=tmp_path)
    status = json.loads((tmp_path / "run" / "status.json").read_text())
    assert status["status"] == "error" and "No space left" in status["reason"]
