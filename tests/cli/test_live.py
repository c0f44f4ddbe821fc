"""`--live` on a pseudo-terminal: the dashboard renders, and it updates while the loop runs.

Whether it slows the 1 kHz loop is a timing figure, so it is measured, not asserted:
benchmarks/bench_link.py --live both (docs/hardware.md)."""
from __future__ import annotations

import json
import re
import sys

from tests.cli.conftest import APEX, Terminal

CLI = [sys.executable, "-m", "frankctl.cli.hardware_cmd"]


def plain(text: str) -> str:
    """A terminal transcript without its escape sequences (colours, cursor moves)."""
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", text)


def frames(text: str, title: str) -> list[str]:
    """The dashboard frames in a terminal transcript: each redraw writes the title again."""
    return text.split(title)[1:]


def test_run_hardware_live_renders_and_updates(emulator, tmp_path):
    out = tmp_path / "run"
    term = Terminal(CLI + ["run-hardware", APEX, "--port", emulator.url, "--yes", "--live", "--no-trace",
                           "--set", "commands.hops=3", "--out", str(out)])
    text = plain(term.read(timeout_s=120))  # to the end of the run
    code = term.close()
    assert "Traceback" not in text, text
    shots = frames(text, "run-hardware apex_height.yaml at")
    assert len(shots) >= 2, text  # drawn more than once
    counts = {int(m) for m in re.findall(r"\(live, (\d+) hops\)", text)}
    assert len(counts) >= 2 and max(counts) >= 1, counts  # ... and the content moved with the run
    for label in ("link latency last", "missed deadlines", "current leg / hip", "apex error [%]"):
        assert label in text, label
    assert "latest apex error" in text
    status = json.loads((out / "status.json").read_text())["status"]
    assert code in (0, 1) and status in ("completed", "fell", "aborted"), (code, status)


def test_emulate_live_renders_and_updates(tmp_path):
    from frankctl.config.load import load_experiment
    from frankctl.experiments.hardware import HardwareOptions, run_hardware
    from frankctl.hardware.safety import SafetyLimits

    term = Terminal(CLI + ["emulate", APEX, "--clock", "lockstep", "--live"])
    first = term.read(until=b"\n", timeout_s=60)
    url = first.splitlines()[0].strip()
    assert url.startswith("/dev/pts/"), first
    before = term.read(until=b"commands received", timeout_s=30)
    assert "FRANK emulator (lockstep clock, apex_height.yaml)" in before
    cfg, _ = load_experiment(APEX, ["commands.hops=1"])
    run_hardware(cfg, cfg.link.with_port(url), HardwareOptions(
        assume_yes=True, out=tmp_path / "run", trace=False,
        robot_options={"resend_after_s": 10.0, "no_answer_s": 60.0},
        limits=SafetyLimits.from_params(cfg.robot, max_missed_deadlines=10**9)))
    text = plain(term.read(timeout_s=2))  # a few refreshes after the run
    code = term.close()
    assert "Traceback" not in text
    received = [int(n) for n in re.findall(r"commands received\s+(\d+)", text)]
    assert received and received[0] == 0 and max(received) > 0, received  # it updated with the run
    # the armed state itself may fall between two refreshes of a one-hop lockstep run; the
    # event log that the dashboard shows after it does not (armed, then disarmed at the end)
    events = [int(n) for n in re.findall(r"events\s+(\d+)", text)]
    assert events and max(events) >= 2 and "last: disarmed" in text, text[-2000:]
    assert code == 0, text[-2000:]
