"""Issue 11 item 4: SIGTERM ends `simulate` and `sweep` like Ctrl-C (status says interrupted, the
data and the summary are kept), and Ctrl-C on a sweep prints no worker tracebacks.

Event-driven, not timed: each test waits (with a generous deadline) until the run has written
some rows, then signals it; the runs are far too long to finish in between."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FRANKCTL = [sys.executable, "-c", "from frankctl.cli.main import app; app()"]


def _start(args: list[str]) -> subprocess.Popen:
    # Own process group (so the test can signal it like a terminal does), SIGINT at its default.
    return subprocess.Popen(FRANKCTL + args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_rows(path: Path, n: int, proc: subprocess.Popen, deadline_s: float = 900.0) -> None:
    # a hang guard, not a timing assertion: on a loaded 2-core machine the first batch (worker
    # start-up, the numba cache loaded twice) took longer than the 180 s this once allowed
    t_end = time.monotonic() + deadline_s
    while time.monotonic() < t_end:
        if path.exists() and len(path.read_text().splitlines()) > n:
            return
        if proc.poll() is not None:
            pytest.fail(f"ended before it was signalled: {proc.stderr.read()}")
        time.sleep(0.1)
    proc.kill()
    pytest.fail(f"{path} never got {n} rows")


def test_sigterm_ends_simulate_as_interrupted_with_summary(tmp_path):
    out = tmp_path / "run"
    proc = _start(["simulate", "configs/apex_height.yaml", "-q", "--no-trace", "--set", "commands.hops=100000",
                   "--out", str(out)])
    _wait_rows(out / "steps.csv", 3, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=600)
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "interrupted", (status, err)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hops"] >= 3 and status["hops"] == summary["hops"]
    assert "Traceback" not in err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sweep_interrupted_keeps_points_and_prints_no_tracebacks(tmp_path, sig):
    spec = tmp_path / "long.yaml"
    # 400 points of 40 hops: the first row lands after one batch (16 points, 640 hops a worker),
    # about a twenty-fifth of the sweep, so the signal still finds it running; points of 400 hops
    # made that first batch (and this test) ten times longer
    spec.write_text(f"name: long\nbase: {ROOT / 'configs' / 'apex_height.yaml'}\nset: ['commands.hops=40']\n"
                    "seeds: {count: 400}\n")
    out = tmp_path / "sweep"
    proc = _start(["sweep", str(spec), "-w", "2", "-q", "--out", str(out)])
    _wait_rows(out / "points.csv", 1, proc)
    os.killpg(proc.pid, sig)  # the terminal's Ctrl-C reaches the whole group, workers included
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "run again with --resume" in err
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["sessions"][-1]["end"] == "interrupted" and meta["sessions"][-1]["complete"] is False
    assert len((out / "points.csv").read_text().splitlines()) >= 2


def _mapped(pid: int, lib: str) -> bool:
    try:
        return lib in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc to see the imports progress")
@pytest.mark.parametrize("marker", ["_multiarray_umath", "llvmlite"])
def test_ctrl_c_while_starting_says_so_and_exits_130(tmp_path, marker):
    # The console script's entry (frankctl.cli.entry), which the terminal runs, signalled once
    # the process has loaded numpy (the CLI's first imports) or llvmlite (a command's own
    # imports): event-driven, past the interpreter's own start-up, whatever the machine's load.
    # Wherever the Ctrl-C then lands the contract is the same: 130, no traceback, a line.
    out = tmp_path / "run"
    cmd = [sys.executable, "-c", "from frankctl.cli.entry import run; run()", "simulate",
           "configs/apex_height.yaml", "-q", "--no-trace", "--set", "commands.hops=100000", "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t_end = time.monotonic() + 120
    while not _mapped(proc.pid, marker) and proc.poll() is None and time.monotonic() < t_end:
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and "interrupted" in lines[-1], err
    if not out.exists():
        assert "nothing was" in lines[-1] or "no run directory" in lines[-1], err
    assert len(lines) == 1, err  # one line, never the command's and the entry's both


def test_ctrl_c_in_the_run_through_the_console_entry_is_the_run_s_word_only(tmp_path):
    # Through the console script's entry a Ctrl-C in the middle of a run ended it as interrupted
    # and then had the entry add "interrupted during start-up ...; nothing was run or written",
    # which was false: the entry speaks only for an interrupt no command handled.
    out = tmp_path / "run"
    cmd = [sys.executable, "-c", "from frankctl.cli.entry import run; run()", "simulate",
           "configs/apex_height.yaml", "-q", "--no-trace", "--set", "commands.hops=100000", "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            env=dict(os.environ, COLUMNS="200"))  # the table's status cell on one line
    _wait_rows(out / "steps.csv", 3, proc)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, err = proc.communicate(timeout=600)
    assert proc.returncode == 130, err
    assert "nothing was run" not in err and "Traceback" not in err, err
    assert json.loads((out / "status.json").read_text())["status"] == "interrupted"
    assert "interrupted by Ctrl-C (SIGINT) during hop" in stdout, stdout


def test_the_entry_s_sigint_handler_is_held_back_like_the_default_one():
    # interrupts_deferred holds back Python's default SIGINT handler; under the console script
    # SIGINT's handler is the entry's, and was not held back: a Ctrl-C could cut a hop's
    # bookkeeping in half
    from frankctl.cli import entry
    from frankctl.runs.signals import interrupts_deferred

    prev = signal.signal(signal.SIGINT, entry._on_sigint)
    try:
        with pytest.raises(KeyboardInterrupt):
            with interrupts_deferred():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.01)  # the handler runs between bytecodes; it must only take note here
                reached_the_end = True
        assert reached_the_end
    finally:
        signal.signal(signal.SIGINT, prev)
        entry._seen.clear()



def test_a_ctrl_c_in_the_warm_up_hop_stops_the_command(monkeypatch):
    # warm_up compiles by running one hop through run_hops, which ends a run on Ctrl-C: the
    # interrupt was taken for that hop's, and the real run then went on for all its hops (the
    # audit's SIGINT that was "still running 120 s after")
    from frankctl.config.load import load_experiment
    from frankctl.experiments import simulate as S
    from frankctl.experiments.loop import LoopResult

    cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml", ["commands.hops=1"])
    monkeypatch.setattr(S, "_WARM", False)
    monkeypatch.setattr(S, "make_sim_robot", lambda c: None)
    monkeypatch.setattr(S, "run_hops", lambda *a, **k: LoopResult(steps=[], status="interrupted",
                                                                  reason="interrupted by the user during hop 0"))
    with pytest.raises(KeyboardInterrupt):
        S.warm_up(cfg)
    assert S._WARM is False


def _exit_as_typer_does(handled_by_the_command: bool) -> SystemExit:
    import click

    try:
        try:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as ki:
                if handled_by_the_command:  # `frankctl compile`'s handler: says its line, exits 130
                    raise click.exceptions.Exit(130)  # noqa: B904 - the case under test
                raise click.exceptions.Exit(130) from ki  # typer's core, for one nobody handled
        except click.exceptions.Exit:
            raise SystemExit(130)  # noqa: B904 - typer's sys.exit inside its except
    except SystemExit as e:
        return e


def test_the_entry_speaks_only_for_an_interrupt_typer_had_to_end():
    from frankctl.cli.entry import _unhandled_interrupt

    assert isinstance(_unhandled_interrupt(_exit_as_typer_does(False)), KeyboardInterrupt)
    assert _unhandled_interrupt(_exit_as_typer_does(True)) is None
