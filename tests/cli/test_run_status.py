"""Issue 26 item 2: a run's status says what happened.

A hardware run that did every hop on a link late too often ends `completed_degraded`, exit 3,
with the share named; advice is printed as lines under the table; Ctrl-C exits 130 and SIGTERM
143; a signal during start-up still writes status.json when a run directory exists, and says so.

No timing: the degraded rule is fed fabricated counters, and each signal is sent by the process
to itself at a known point (a patched start-up step, a patched hop callback)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from frankctl.cli.common import status_text
from frankctl.experiments.hardware import (MAX_MISSED_SHARE, MAX_UNCOVERED_SHARE, HardwareRunResult,
                                           degraded_reason)

ROOT = Path(__file__).resolve().parents[2]
APEX = str(ROOT / "configs" / "apex_height.yaml")


def test_degraded_rule_names_the_share_and_its_limit():
    # the run: 82 % of deadlines missed, all of them covered by the horizon
    why = degraded_reason({"device_ticks": 10_000, "missed_deadlines": 8_200, "horizon_held_ticks": 0,
                           "horizon_ticks_played": 8_200})
    assert why is not None and "82.0% of deadlines missed (8200 of 10000 ticks, 8200 of them covered" in why
    assert "limit 5%" in why
    assert "not covered" not in why
    # just inside both limits: not degraded
    assert degraded_reason({"device_ticks": 10_000, "missed_deadlines": int(MAX_MISSED_SHARE * 10_000),
                            "horizon_held_ticks": int(MAX_UNCOVERED_SHARE * 10_000)}) is None
    # few misses, but the horizon did not cover them: the device held a stale current
    why = degraded_reason({"device_ticks": 10_000, "missed_deadlines": 200, "horizon_held_ticks": 200})
    assert why is not None and "2.0% of ticks missed and not covered" in why and "limit 1%" in why
    assert degraded_reason({"device_ticks": 0, "missed_deadlines": 0}) is None  # nothing ran


def test_status_and_reason_read_as_one_phrase():
    assert status_text("interrupted", "interrupted by SIGTERM during hop 3") == "interrupted by SIGTERM during hop 3"
    assert status_text("aborted", "device fault WATCHDOG") == "aborted: device fault WATCHDOG"
    assert status_text("completed", "") == "completed"


def _fake_result(tmp_path, status, reason, advice):
    from frankctl.config.load import load_experiment

    cfg, _ = load_experiment(APEX, ["commands.hops=2"])
    summary = {"status": status, "reason": reason, "advice": advice, "hops": 2, "hops_requested": 2,
               "apex_error_pct_mean": 0.29, "apex_error_pct_std": 0.1, "missed_deadlines": 8200,
               "missed_deadline_share": 0.82, "armed": True, "disarm_acked": True}
    return HardwareRunResult(cfg, [], summary, tmp_path, status, reason)


def _invoke_with(monkeypatch, tmp_path, result):
    import frankctl.experiments.hardware as hw
    from frankctl.cli.main import app

    monkeypatch.setattr(hw, "run_hardware", lambda *a, **k: result)
    return CliRunner().invoke(app, ["run-hardware", APEX, "--port", "socket://127.0.0.1:1", "--yes"])


def test_degraded_run_exits_3_with_the_share_and_advice_as_lines(monkeypatch, tmp_path):
    from frankctl.experiments.hardware import DEGRADED_ADVICE, advice_suffix

    why = degraded_reason({"device_ticks": 10_000, "missed_deadlines": 8_200, "horizon_held_ticks": 0})
    r = _invoke_with(monkeypatch, tmp_path, _fake_result(tmp_path, "completed_degraded",
                                                         why + advice_suffix(DEGRADED_ADVICE), DEGRADED_ADVICE))
    assert r.exit_code == 3, r.output
    assert "│ status" in r.output and "completed_degraded" in r.output
    assert "degraded: every hop ran, but the link was late: 82.0% of deadlines missed" in r.output
    lines = r.output.splitlines()
    for a in DEGRADED_ADVICE:
        assert f"  - {a}" in lines, r.output  # a line of its own, not part of a table cell
    assert "Try:" not in r.output


def test_aborted_run_advice_is_under_the_table_not_in_it(monkeypatch, tmp_path):
    from frankctl.experiments.hardware import advice_suffix

    advice = ["--horizon 25 (now 10: the device covers a gap of 10 ticks + 5 ms; it stores up to 60)",
              "fewer other programs on this machine"]
    reason = "device fault WATCHDOG. The host answered too late for the device (no command was sent)"
    r = _invoke_with(monkeypatch, tmp_path, _fake_result(tmp_path, "aborted", reason + advice_suffix(advice), advice))
    assert r.exit_code == 1, r.output
    table = r.output[:r.output.index("what to try:")]
    assert "Try:" not in r.output and "--horizon 25" not in table
    assert f"  - {advice[0]}" in r.output.splitlines()


def _run_patched(patch: str, args: list[str]) -> subprocess.CompletedProcess:
    """The CLI in a subprocess with ``patch`` (Python) applied first: where it signals itself."""
    code = "import os, signal, time\n" + patch + "\nfrom frankctl.cli.main import app\napp()\n"
    env = {**os.environ, "COLUMNS": "200"}  # table cells unwrapped, so a phrase is found whole
    return subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, env=env, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _kill_self(sig: signal.Signals) -> str:
    # signal handlers run between bytecodes: the sleep is never reached in full
    return f"os.kill(os.getpid(), {int(sig)}); time.sleep(30)"


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_simulate_signal_during_a_hop_exits_128_plus_signum(tmp_path, sig, code):
    out = tmp_path / "run"
    patch = ("import frankctl.cli.simulate_cmd as s, rich.progress as rp\n"
             "orig = rp.Progress.update\n"
             "def update(self, *a, **k):\n"
             "    orig(self, *a, **k)\n"
             "    if self.tasks[0].completed >= 2:\n"
             f"        {_kill_self(sig)}\n"
             "rp.Progress.update = update")
    p = _run_patched(patch, ["simulate", APEX, "--no-trace", "--set", "commands.hops=50", "--out", str(out)])
    assert p.returncode == code, p.stderr
    status = json.loads((out / "status.json").read_text())
    what = "SIGTERM" if sig == signal.SIGTERM else "Ctrl-C (SIGINT)"
    assert status["status"] == "interrupted" and status["reason"] == f"interrupted by {what} during hop 2", status
    assert "interrupted interrupted" not in p.stdout + p.stderr
    assert f"interrupted by {what} during hop 2" in p.stdout
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_simulate_signal_during_start_up_says_nothing_was_written(tmp_path, sig, code):
    out = tmp_path / "run"
    patch = ("import frankctl.experiments.simulate as s\n"
             f"s.warm_up = lambda *a, **k: ({_kill_self(sig).replace('; ', ', ')})")
    p = _run_patched(patch, ["simulate", APEX, "--no-trace", "--out", str(out)])
    assert p.returncode == code, p.stderr
    assert "interrupted: by" in p.stderr and "during start-up" in p.stderr and "no run directory" in p.stderr
    assert not out.exists()
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_run_hardware_signal_while_compiling_writes_its_status(tmp_path, sig, code):
    out = tmp_path / "run"
    patch = ("import frankctl.experiments.hardware as h\n"
             "class NoLink:\n"
             "    def __init__(self, *a, **k): pass\n"
             "    def close(self): return None\n"
             "h.HostLink = NoLink\n"
             f"h.warm_host = lambda cfg: ({_kill_self(sig).replace('; ', ', ')})")
    p = _run_patched(patch, ["run-hardware", APEX, "--port", "socket://127.0.0.1:1", "--yes", "--out", str(out)])
    assert p.returncode == code, p.stderr
    status = json.loads((out / "status.json").read_text())
    what = "SIGTERM" if sig == signal.SIGTERM else "Ctrl-C (SIGINT)"
    assert status["status"] == "interrupted" and status["hops"] == 0
    assert status["reason"].startswith(f"interrupted by {what} while compiling") and "nothing was armed" in status["reason"]
    assert (out / "config.yaml").exists() and (out / "metadata.json").exists()
    assert f"status in {out / 'status.json'}" in p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_run_hardware_signal_during_a_hop_disarms_and_exits_128_plus_signum(tmp_path, sig, code):
    em = subprocess.Popen([sys.executable, "-m", "frankctl.cli.hardware_cmd", "emulate", APEX, "--clock", "lockstep",
                           "--tcp", "0", "-q"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = em.stdout.readline().strip()
        assert url.startswith("socket://"), em.stderr.read() if em.poll() is not None else url
        out = tmp_path / "run"
        patch = ("import frankctl.experiments.hardware as h\n"
                 "orig = h.run_hops\n"
                 "def run_hops(cfg, robot, rec, on_hop):\n"
                 "    def hop(i, row):\n"
                 "        on_hop(i, row)\n"
                 "        if i == 1:\n"
                 f"            {_kill_self(sig)}\n"
                 "    return orig(cfg, robot, rec, hop)\n"
                 "h.run_hops = run_hops")
        p = _run_patched(patch, ["run-hardware", APEX, "--port", url, "--yes", "--no-trace", "--set",
                                 "commands.hops=50", "--out", str(out)])
    finally:
        em.terminate()
        em.wait(timeout=60)
    assert p.returncode == code, p.stderr
    what = "SIGTERM" if sig == signal.SIGTERM else "Ctrl-C (SIGINT)"
    status = json.loads((out / "status.json").read_text())
    assert status == {"status": "interrupted", "reason": f"interrupted by {what} during hop 2", "hops": 2}, status
    assert json.loads((out / "summary.json").read_text())["disarm_acked"] is True
    assert f"interrupted by {what} during hop 2" in p.stdout and "interrupted interrupted" not in p.stdout
    assert "Traceback" not in p.stderr


def test_run_hardware_signal_while_connecting_says_nothing_was_armed(tmp_path):
    import socket

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)  # a port that accepts and never answers: the run is in connect() when it signals
    try:
        out = tmp_path / "run"
        patch = ("import frankctl.hardware.link as l\n"
                 f"l.HostLink.connect = lambda self, timeout_s=2.0: ({_kill_self(signal.SIGTERM).replace('; ', ', ')})")
        p = _run_patched(patch, ["run-hardware", APEX, "--port", f"socket://127.0.0.1:{srv.getsockname()[1]}",
                                 "--yes", "--out", str(out)])
    finally:
        srv.close()
    assert p.returncode == 143, p.stderr
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "interrupted" and status["hops"] == 0
    assert status["reason"] == "interrupted by SIGTERM before arming (connecting to the device); nothing was armed"
    assert "Traceback" not in p.stderr
