"""Issue 11 item 3: commands.csv logs the final zero command after sending it, and says whether
it left (kind close) or the write failed (kind close_unsent)."""
from __future__ import annotations

import csv

from frankctl.experiments.hardware import HardwareOptions, run_hardware
from frankctl.hardware.device import DeviceConfig
from frankctl.hardware.safety import SafetyLimits

from .conftest import hw_config


def _commands(run):
    with open(run / "commands.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _relaxed(cfg):
    return SafetyLimits.from_params(cfg.robot, max_missed_deadlines=10**6)


def test_zero_command_to_a_dead_device_is_logged_as_not_sent(emulator, tmp_path):
    cfg = hw_config("commands.hops=3")
    em = emulator(cfg, clock="realtime", faults=["disconnect:0.3"], device=DeviceConfig(watchdog_ms=50))
    res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(assume_yes=True, out=tmp_path / "run",
                                                                     limits=_relaxed(cfg)))
    assert res.summary["end"] == "disconnected", res.reason
    last = _commands(tmp_path / "run")[-1]
    assert last["kind"] == "close_unsent" and last["u_leg_mA"] == "0" and last["u_hip_mA"] == "0"


def test_zero_command_that_left_is_logged_as_close(emulator, tmp_path):
    cfg = hw_config("commands.hops=1")
    em = emulator(cfg, clock="lockstep")
    res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(assume_yes=True, out=tmp_path / "run"))
    assert res.status == "completed"
    cmds = _commands(tmp_path / "run")
    assert cmds[-1]["kind"] == "close" and cmds[-1]["seq"] != cmds[-2]["seq"]
