"""Issue 11 item 2: a lockstep device whose host died or stalled zeroes its current and latches
WATCHDOG on wall-clock time (docs/protocol.md §8), though its simulated clock stands still.

Not timing-sensitive: the host is silent for far longer than the watchdog, and the test waits
for the trip (up to a generous deadline) instead of for a fixed time."""
from __future__ import annotations

import time

from frankctl.hardware.link import HostLink
from frankctl.hardware.protocol import AckStatus

from .conftest import hw_config


def _wait_disarmed(em, deadline_s: float = 30.0) -> dict:
    t_end = time.monotonic() + deadline_s
    while time.monotonic() < t_end:
        st = em.stats()
        if not st["armed"]:
            return st
        time.sleep(0.05)
    return em.stats()


def test_lockstep_device_trips_when_its_host_goes_silent(emulator):
    cfg = hw_config("commands.hops=200")
    em = emulator(cfg, clock="lockstep", tcp_port=0, wall_watchdog_ms=200)
    link = HostLink(em.url, u_max_A=15.0)
    link.connect()
    assert link.clear_fault().status == AckStatus.OK
    assert link.arm().status == AckStatus.OK
    tel = link.poll_telemetry(5.0)
    link.send_command(6.6, 0.0, tel.seq)
    link.poll_telemetry(5.0)  # the command was accepted and stepped
    st = em.stats()
    assert st["armed"] and st["setpoint_mA"][0] == 6600  # driving current
    link._ser.close()  # the host dies (kill -9): no zero command, no DISARM
    st = _wait_disarmed(em)
    assert not st["armed"], "a lockstep device kept driving current after its host went silent"
    assert "WATCHDOG" in st["faults"]
    assert st["setpoint_mA"] == [0, 0] and st["plant_current_A"] == [0.0, 0.0]
    assert st["wall_watchdog_trips"] == 1
    assert any(e["kind"] == "wall_watchdog" for e in st["events"])


def test_lockstep_run_whose_host_stalls_ends_with_the_device_safe(emulator, tmp_path):
    from frankctl.experiments.hardware import HardwareOptions, run_hardware

    cfg = hw_config("commands.hops=3")
    em = emulator(cfg, clock="lockstep", wall_watchdog_ms=200)
    # the host stalls 3 s after the first hop: 15x the wall-clock watchdog
    res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(
        assume_yes=True, out=tmp_path / "run", on_hop=lambda i, row: time.sleep(3.0) if i == 0 else None))
    st = em.stats()
    assert "WATCHDOG" in st["faults"] and not st["armed"] and st["plant_current_A"] == [0.0, 0.0]
    assert res.status == "aborted" and "WATCHDOG" in res.reason, res.reason
