"""Protocol 1.1's command horizon on the device state machine (docs/protocol.md §5a), on
simulated time: playback, alignment of late commands, the watchdog from the horizon's end,
clamping, clearing, and both 1.0/1.1 pairings."""
from __future__ import annotations

import pytest

from frankctl.hardware.device import DeviceConfig, DeviceProtocol
from frankctl.hardware.protocol import (
    HORIZON_LIMIT,
    AckStatus,
    Arm,
    ClearFault,
    Command,
    Disarm,
    Fault,
    Hello,
    Ident,
    Telemetry,
)

from .test_hw_device import Host

E = ((1100, -10), (1200, -20), (1300, -30))  # E[1..3] of the commands below


def armed(fake_plant, t0=0, **cfg):
    dev = DeviceProtocol(fake_plant, DeviceConfig(**cfg), now_us=t0)
    h = Host(dev)
    h.open_and_arm(t0)
    return dev, h


def tel_seq(h, now_us) -> int:
    """Tick at now_us; the seq of the TELEMETRY it sent."""
    h.tick(now_us)
    f = h.frames[-1]
    assert isinstance(f.msg, Telemetry)
    return f.seq


def test_doc_worked_example_on_time(fake_plant):
    """§5a's worked example: an on-time command with h = 3 plays E[1..3], holds E[3], and the
    watchdog trips at the first tick after t_rx + 5 ms + 3 ticks."""
    dev, h = armed(fake_plant, t0=99_500, watchdog_ms=5)
    k = tel_seq(h, 100_000)
    h.send(Command(1000, 0, 0, k, E), 100_300)
    assert fake_plant.u == (1.0, 0.0)  # E[0] at once
    assert dev.deadline_us == 100_300 + 5000 + 3000
    seen = []
    for t in range(101_000, 109_000, 1000):
        h.tick(t)
        seen.append(dev.setpoint_mA)
    assert seen == [E[0], E[1], E[2]] + [E[2]] * 5  # ticks 101..108: E[1], E[2], E[3], then held
    assert dev.armed
    h.tick(109_000)
    assert not dev.armed and dev.faults & Fault.WATCHDOG and fake_plant.u == (0.0, 0.0)
    # periods 101..103 ran on E[1..3] because no answer came; 104..107 on E[3] held
    assert dev.stats.horizon_ticks == 3 and dev.stats.held_ticks == 4


def test_late_command_is_aligned_into_its_horizon(fake_plant):
    dev, h = armed(fake_plant, t0=99_500, watchdog_ms=5)
    k = tel_seq(h, 100_000)
    h.tick(101_000)
    h.tick(102_000)
    h.send(Command(1000, 0, 0, k, E), 102_400)  # lag 2: E[0], E[1] belong to periods gone by
    assert dev.setpoint_mA == E[1] and dev.deadline_us == 102_400 + 5000 + 1000
    h.tick(103_000)
    assert dev.setpoint_mA == E[2]
    assert dev.stats.late_commands == 1 and dev.stats.expired_commands == 0


def test_command_whose_horizon_passed_holds_its_last_entry(fake_plant):
    dev, h = armed(fake_plant, t0=99_500, watchdog_ms=5)
    k = tel_seq(h, 100_000)
    for t in range(101_000, 105_000, 1000):
        h.tick(t)
    h.send(Command(1000, 0, 0, k, E), 104_500)  # lag 4 > h = 3
    assert dev.setpoint_mA == E[2] and dev.deadline_us == 104_500 + 5000  # 1.0's deadline
    assert dev.last_cmd_seq == h.seq - 1  # accepted: it fed cmd_seq
    assert dev.stats.expired_commands == 1
    # a command answering no telemetry the device remembers: same
    h.send(Command(2000, 0, 0, (k - 500) & 0xFFFF, E), 104_600)
    assert dev.setpoint_mA == E[2] and dev.deadline_us == 104_600 + 5000


def test_every_entry_is_clamped(fake_plant):
    dev, h = armed(fake_plant, u_max_A=1.0)
    k = tel_seq(h, 1000)
    h.send(Command(500, 0, 0, k, ((30000, -30000), (-5000, 999))), 1200)
    got = []
    for t in (2000, 3000):
        h.tick(t)
        got.append(fake_plant.u)
    assert got == [(1.0, -1.0), (-1.0, 0.999)]


@pytest.mark.parametrize("clear", ["disarm", "hello", "fault"])
def test_horizon_dropped_on_disarm_hello_fault(fake_plant, clear):
    dev, h = armed(fake_plant)
    k = tel_seq(h, 1000)
    h.send(Command(1000, 0, 0, k, ((2000, 0),) * 10), 1200)
    if clear == "disarm":
        assert h.ack(Disarm(), 1500).status == AckStatus.OK
    elif clear == "hello":
        h.send(Hello(nonce=7), 1500)
    else:
        fake_plant.active_faults = int(Fault.ESTOP)
        h.tick(1500)
        fake_plant.active_faults = 0
        h.tick(1550)  # the cause is gone once a tick has seen it go
    assert fake_plant.u == (0.0, 0.0)
    assert h.ack(ClearFault(), 1600).status == AckStatus.OK
    assert h.ack(Arm(), 1600).status == AckStatus.OK
    for t in range(2000, 5000, 1000):  # re-armed: nothing of the old horizon comes back
        h.tick(t)
        assert fake_plant.u == (0.0, 0.0) and dev.setpoint_mA == (0, 0)


def test_commands_while_disarmed_are_not_stored(fake_plant):
    dev, h = armed(fake_plant)
    assert h.ack(Disarm(), 500).status == AckStatus.OK
    k = tel_seq(h, 1000)
    h.send(Command(1000, 0, 0, k, ((2000, 0),) * 10), 1200)
    assert h.ack(Arm(), 1300).status == AckStatus.OK
    for t in range(2000, 5000, 1000):
        h.tick(t)
        assert fake_plant.u == (0.0, 0.0)


def test_more_entries_than_horizon_max_are_ignored(fake_plant):
    dev, h = armed(fake_plant, horizon_max=2, watchdog_ms=5)
    ident = [m for m in h.send(Hello(nonce=3), 0) if isinstance(m, Ident)][0]
    assert ident.horizon_max == 2
    h.ack(Arm(), 0)
    k = tel_seq(h, 1000)
    h.send(Command(1000, 0, 0, k, E), 1200)
    assert dev.deadline_us == 1200 + 5000 + 2000
    for t in (2000, 3000, 4000):
        h.tick(t)
    assert dev.setpoint_mA == E[1]  # E[2] is the last one it stored


def test_10_host_with_11_device(fake_plant):
    """A 1.0 COMMAND (7 bytes, no horizon_n) on a 1.1 device: held until the next, deadline 5 ms."""
    dev, h = armed(fake_plant, watchdog_ms=5)
    k = tel_seq(h, 1000)
    cmd = Command(3000, 0, 0, k)
    assert len(cmd.pack()) == 7
    h.send(cmd, 1100)
    for t in range(2000, 7000, 1000):
        h.tick(t)
        assert fake_plant.u == (3.0, 0.0)
    assert dev.deadline_us == 6100
    h.tick(6101)
    assert not dev.armed and dev.faults & Fault.WATCHDOG


def test_11_host_with_10_device(fake_plant):
    """A 1.0 device announces no horizon and ignores entries a host sends anyway."""
    dev, h = armed(fake_plant, protocol_minor=0, watchdog_ms=5)
    assert len(dev.ident().pack()) == 79 and Ident.unpack(dev.ident().pack()).horizon_max == 0
    k = tel_seq(h, 1000)
    h.send(Command(3000, 0, 0, k, E), 1100)
    for t in range(2000, 7000, 1000):
        h.tick(t)
        assert fake_plant.u == (3.0, 0.0)
    h.tick(6101)
    assert not dev.armed and dev.faults & Fault.WATCHDOG


def test_unsent_ticks_still_advance_the_horizon(fake_plant):
    # The emulator catching up on overslept ticks calls tick(send=False): entries still advance.
    dev, h = armed(fake_plant)
    k = tel_seq(h, 1000)
    h.send(Command(1000, 0, 0, k, E), 1100)
    assert h.take(dev.tick(2000, send=False)) == []
    h.tick(3000)
    assert dev.setpoint_mA == E[1]


def test_horizon_max_bounds():
    with pytest.raises(ValueError):
        DeviceConfig(horizon_max=HORIZON_LIMIT + 1)
    assert DeviceConfig().horizon_max == HORIZON_LIMIT
