"""A run killed hard is recognisable (issue 28 item 6): `frankctl status RUN_DIR` says it ended
without a word, from the writer (host, pid) metadata.json names, not from any timing."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from typer.testing import CliRunner

from frankctl.cli.main import app

ROOT = Path(__file__).resolve().parents[2]


def test_a_run_killed_with_sigkill_ended_without_a_word(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "frankctl.cli.main", "simulate",
                             str(ROOT / "configs" / "apex_height.yaml"), "--set", "commands.hops=100000",
                             "--no-trace", "-q", "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # wait for the run to exist (bounded; the wait is for start-up, nothing is asserted on time)
        for _ in range(1200):
            st = out / "status.json"
            if st.exists() and json.loads(st.read_text() or "{}").get("status") == "running" \
                    and (out / "steps.csv").exists() and (out / "steps.csv").stat().st_size > 300:
                break
            if proc.poll() is not None:
                break
            time.sleep(0.1)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert json.loads((out / "status.json").read_text())["status"] == "running"  # what it could not rewrite
    res = CliRunner().invoke(app, ["status", str(out)])
    assert res.exit_code == 1, res.output
    assert "ended without a word" in res.output and f"pid {proc.pid}" in res.output
    # the report's table can only say "running": a warning says what status does
    res = CliRunner().invoke(app, ["report", str(out), "--no-animation", "--out", str(tmp_path / "rep")])
    assert res.exit_code == 0, res.output
    assert any(ln.startswith(f"warning: {out}: ended without a word") and f"pid {proc.pid}" in ln
               for ln in res.stderr.splitlines()), res.stderr


def test_status_of_a_finished_run_and_of_a_non_run(tmp_path):
    d = tmp_path / "r"
    d.mkdir()
    (d / "status.json").write_text(json.dumps({"status": "completed", "reason": "", "hops": 3}))
    res = CliRunner().invoke(app, ["status", str(d)])
    assert res.exit_code == 0 and res.output.strip() == "completed (3 hops)"
    res = CliRunner().invoke(app, ["status", str(tmp_path)])
    assert res.exit_code == 2 and "not a run directory" in res.output
