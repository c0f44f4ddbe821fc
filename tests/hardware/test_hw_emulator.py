"""The emulator on its own: fault syntax, transports, staging; and the CLI's arming question."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from frankctl.config.load import load_experiment
from frankctl.experiments.hardware import HardwareOptions, run_hardware
from frankctl.hardware.emulated_plant import SimPlant
from frankctl.hardware.emulator_faults import EmulatorFaults, FaultSpecError
from frankctl.hardware.link import HostLink
from frankctl.hardware.protocol import AckStatus
from frankctl.hardware.safety import SafetyLimits
from frankctl.sim import plant as pl

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "frankctl.cli.hardware_cmd"]


def cfg_of(*overrides: str):
    cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml", list(overrides))
    return cfg


def test_fault_specs():
    f = EmulatorFaults.parse(["drop:0.01", "corrupt:0.02", "garbage:0.03", "drop-rx:0.04", "corrupt-rx:0.05",
                              "delay:1.5", "stall:0.3,0.2", "stall:1,2", "disconnect:2.5", "reset:0.7"], seed=4)
    r = f.rates
    assert (r.drop_tx, r.corrupt_tx, r.garbage_tx, r.drop_rx, r.corrupt_rx) == (0.01, 0.02, 0.03, 0.04, 0.05)
    assert r.delay_tx_us == 1500 and r.seed == 4
    assert f.stall == [(0.3, 0.2), (1.0, 2.0)] and f.disconnect_at == 2.5 and f.reset_at == [0.7]
    for bad in ("drop", "drop:1.5", "drop:x", "stall:1", "reset:-1", "melt:1", "delay:nan"):
        with pytest.raises(FaultSpecError):
            EmulatorFaults.parse([bad])


def test_plant_is_held_until_released_and_samples_once_per_step(compiled):
    sp = SimPlant(cfg_of())
    a, b = sp.read_raw(), sp.read_raw()
    assert a == b and sp.robot.ps[pl.PS_RING] == 1  # one delay-ring slot used for two reads at one instant
    sp.step()
    assert sp.steps == 0 and sp.read_raw() == a  # held: the operator has it
    sp.release()
    sp.step()
    assert sp.steps == 1 and sp.t == pytest.approx(0.001) and sp.read_raw() != a
    sp.stage()
    assert not sp.released and sp.t == 0.0 and sp.read_raw() == a  # re-staged: the same start


def test_tcp_transport_on_loopback(emulator, tmp_path):
    cfg = cfg_of("commands.hops=1")
    em = emulator(cfg, clock="lockstep", tcp_port=0)
    assert em.url.startswith("socket://127.0.0.1:")
    res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(assume_yes=True, out=tmp_path / "run"))
    assert res.status == "completed" and res.summary["disarm_acked"] is True
    # one host at a time: a second connection is refused while the first holds the robot
    with HostLink(em.url, u_max_A=15.0) as a:
        a.connect()
        with HostLink(em.url, u_max_A=15.0) as b:
            with pytest.raises(Exception):
                b.connect(timeout_s=0.3)
        assert a.clear_fault().status == AckStatus.OK


def test_a_new_session_restages_the_robot(emulator, tmp_path):
    cfg = cfg_of("commands.hops=1")
    em = emulator(cfg, clock="lockstep")
    # lockstep injects no loss, so a slow answer is the loaded machine's scheduling: the default
    # resend after 50 ms would send a COMMAND twice, one tick too many (tests/hardware/test_hw_run.py, patient)
    patient = dict(robot_options={"resend_after_s": 10.0, "no_answer_s": 60.0},
                   limits=SafetyLimits.from_params(cfg.robot, max_missed_deadlines=10**9))
    first = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(assume_yes=True, out=tmp_path / "a", **patient))
    again = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(assume_yes=True, out=tmp_path / "b", **patient))
    assert first.status == again.status == "completed"
    # the same hop again; not to the last bit: on a loaded machine a tick may play the command
    # horizon's entry (the host's own prediction, equal to ~1e-14 m) instead of the fresh command
    assert [r["h_apex"] for r in again.steps] == pytest.approx([r["h_apex"] for r in first.steps], rel=1e-9, abs=1e-12)
    assert em.stats()["restages"] == 1


# The refusal is the host's (no terminal to confirm on, no --yes: no ARM is ever sent), so one
# device serves; the C firmware's own arming is test_hw_cdevice's and test_hw_run's
@pytest.mark.parametrize("device_kind", ["python"])
def test_cli_will_not_arm_without_a_terminal_or_yes(emulator, tmp_path):
    em = emulator(cfg_of(), clock="lockstep")
    out = tmp_path / "run"
    p = subprocess.run(CLI + ["run-hardware", "configs/apex_height.yaml", "--port", em.url, "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert p.returncode == 1
    assert "pass --yes" in p.stderr
    st = json.loads((out / "status.json").read_text())
    assert st["status"] == "aborted" and "nothing was armed" in st["reason"]
    assert "armed" not in [e["kind"] for e in em.stats()["events"]]
