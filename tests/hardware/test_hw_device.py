"""The device state machine on simulated time: arming, watchdog, reset, fault injection."""
from __future__ import annotations

from frankctl.hardware.cdevice import make_device
from frankctl.hardware.device import DeviceConfig, DeviceProtocol, FaultConfig
from frankctl.hardware.protocol import (
    Ack,
    AckStatus,
    Arm,
    ClearFault,
    Command,
    Disarm,
    Fault,
    FrameDecoder,
    Hello,
    Ident,
    encode_frame,
)


class Host:
    """Just enough of a host to talk to a DeviceProtocol in memory."""

    def __init__(self, dev: DeviceProtocol):
        self.dev, self.seq, self.dec = dev, 100, FrameDecoder()
        self.frames = []

    def send(self, msg, now_us):
        out = self.dev.on_bytes(encode_frame(msg, self.seq), now_us)
        self.seq += 1
        return self.take(out)

    def take(self, data):
        got = self.dec.feed(data)
        self.frames += got
        return [f.msg for f in got]

    def tick(self, now_us):
        return self.take(self.dev.tick(now_us))

    def ack(self, msg, now_us) -> Ack:
        (a,) = [m for m in self.send(msg, now_us) if isinstance(m, Ack)]
        return a

    def open_and_arm(self, now_us=0):
        self.send(Hello(nonce=1), now_us)
        assert self.ack(ClearFault(), now_us).status == AckStatus.OK
        assert self.ack(Arm(), now_us).status == AckStatus.OK


def make(fake_plant, kind, **cfg):
    faults = cfg.pop("faults", None)
    return make_device(kind, fake_plant, DeviceConfig(**cfg), faults), fake_plant


def test_nothing_moves_before_arm(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind)
    h = Host(dev)
    (ident,) = h.send(Hello(nonce=42), 0)
    assert isinstance(ident, Ident) and ident.nonce == 42 and ident.watchdog_ms == 5
    for t in range(0, 20_000, 1000):
        h.send(Command(5000, 5000, 0, 0), t)
        h.tick(t)
    assert plant.max_abs_u == 0.0 and dev.stats.commands_applied == 0


def test_arm_needs_session_and_no_latched_fault(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind)
    h = Host(dev)
    assert h.ack(Arm(), 0).status == AckStatus.REFUSED_NO_SESSION
    h.send(Hello(), 0)
    a = h.ack(Arm(), 0)
    assert a.status == AckStatus.REFUSED_FAULT and a.faults == Fault.RESET  # a boot reports itself
    assert h.ack(ClearFault(), 0).status == AckStatus.OK
    assert h.ack(Arm(), 0).armed


def test_commands_applied_and_clamped_by_device(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind, u_max_A=10.0)
    h = Host(dev)
    h.open_and_arm()
    h.send(Command(2500, -1200, 0, 0), 100)
    assert plant.u == (2.5, -1.2)
    h.send(Command(30000, -30000, 0, 0), 200)
    assert plant.u == (10.0, -10.0)
    (tel,) = h.tick(1000)
    assert tel.armed and tel.i_leg_mA == 10000 and tel.cmd_seq == h.seq - 1
    assert h.ack(Disarm(), 1100).armed is False and plant.u == (0.0, 0.0)


def test_watchdog_zeroes_latches_and_needs_rearm(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind, watchdog_ms=5)
    h = Host(dev)
    h.open_and_arm(0)
    h.send(Command(3000, 0, 0, 0), 1000)
    h.tick(6000)                     # exactly 5 ms since the command: still fine
    assert dev.armed and plant.u == (3.0, 0.0)
    (tel,) = h.tick(6001)
    assert not dev.armed and plant.u == (0.0, 0.0)
    assert tel.faults == Fault.WATCHDOG and not tel.armed
    h.send(Command(3000, 0, 0, 0), 6500)  # too late: must not move anything
    assert plant.u == (0.0, 0.0)
    assert h.ack(Arm(), 7000).status == AckStatus.REFUSED_FAULT
    assert h.ack(ClearFault(), 7000).status == AckStatus.OK
    assert h.ack(Arm(), 7000).status == AckStatus.OK
    h.send(Command(1000, 0, 0, 0), 8000)
    assert plant.u == (1.0, 0.0) and dev.stats.watchdog_trips == 1


def test_late_command_trips_watchdog_without_a_tick(fake_plant, device_kind):
    # Lockstep callers may not tick between commands; the deadline still holds.
    dev, plant = make(fake_plant, device_kind, watchdog_ms=5)
    h = Host(dev)
    h.open_and_arm(0)
    h.send(Command(1000, 0, 0, 0), 1000)
    h.send(Command(3000, 0, 0, 0), 10_000)
    assert plant.u == (0.0, 0.0) and dev.faults & Fault.WATCHDOG


def test_reset_clears_arm_and_restarts(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind)
    h = Host(dev)
    h.open_and_arm(0)
    h.send(Command(3000, 0, 0, 0), 100)
    h.tick(1000)
    dev.reset(1500)
    assert plant.u == (0.0, 0.0)
    (tel,) = h.tick(2000)
    assert not tel.armed and tel.faults == Fault.RESET and tel.t_us == 500
    assert h.frames[-1].seq == 0
    assert h.ack(Arm(), 2100).status == AckStatus.REFUSED_NO_SESSION


def test_hello_disarms(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind)
    h = Host(dev)
    h.open_and_arm(0)
    h.send(Command(3000, 0, 0, 0), 100)
    h.send(Hello(), 200)
    assert not dev.armed and plant.u == (0.0, 0.0)


def test_stale_and_duplicate_commands_ignored(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind)
    h = Host(dev)
    h.open_and_arm(0)
    s = h.seq + 1  # one frame lost before this one
    dev.on_bytes(encode_frame(Command(2000, 0, 0, 0), s), 100)
    dev.on_bytes(encode_frame(Command(4000, 0, 0, 0), s - 1), 200)  # the lost one, arriving late
    dev.on_bytes(encode_frame(Command(4000, 0, 0, 0), s), 300)      # duplicate
    assert plant.u == (2.0, 0.0) and dev.stats.rx_reordered == 2 and dev.stats.rx_lost == 1
    dev.on_bytes(encode_frame(Command(1000, 0, 0, 0), s + 2), 400)
    assert plant.u == (1.0, 0.0) and dev.stats.rx_lost == 2


def test_plant_fault_latches_and_persists_while_active(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind)
    h = Host(dev)
    h.open_and_arm(0)
    h.send(Command(3000, 0, 0, 0), 100)
    plant.active_faults = int(Fault.ESTOP)
    (tel,) = h.tick(1000)
    assert tel.faults & Fault.ESTOP and plant.u == (0.0, 0.0) and not dev.armed
    assert h.ack(ClearFault(), 1100).status == AckStatus.REFUSED_FAULT
    plant.active_faults = 0
    h.tick(2000)
    assert h.ack(ClearFault(), 2100).status == AckStatus.OK


def test_overcurrent_measured_trips(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind, overcurrent_A=5.0)
    h = Host(dev)
    h.open_and_arm(0)
    h.send(Command(6000, 0, 0, 0), 100)  # within u_max, but the measured current exceeds the trip
    (tel,) = h.tick(1000)
    assert tel.faults & Fault.OVERCURRENT and plant.u == (0.0, 0.0)


def test_injected_drop_and_corrupt_are_seen_by_receiver(fake_plant, device_kind):
    dev, _ = make(fake_plant, device_kind)
    h = Host(dev)
    for t in range(5):
        h.tick(t * 1000)
    dev.inject_drop_tx(2)
    dev.inject_corrupt_tx(1)
    for t in range(5, 10):
        h.tick(t * 1000)
    seqs = [f.seq for f in h.frames]
    assert seqs == [0, 1, 2, 3, 4, 8, 9]
    assert h.dec.stats.crc_errors + h.dec.stats.malformed >= 1


def test_rates_are_seeded_and_repeatable(fake_plant, device_kind):
    def seqs(seed):
        dev = make_device(device_kind, type(fake_plant)(), faults=FaultConfig(seed=seed, drop_tx=0.2, corrupt_tx=0.1,
                                                                     garbage_tx=0.2))
        h = Host(dev)
        for t in range(300):
            h.tick(t * 1000)
        return [f.seq for f in h.frames]

    a = seqs(3)
    assert a == seqs(3) and a != seqs(4)
    assert 150 < len(a) < 280  # roughly 30 % lost to drops and corruption


def test_delay_stall_reset_disconnect(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind, faults=FaultConfig(delay_tx_us=3000, stall_at_us=10_000, stall_for_us=4000,
                                                     reset_at_us=30_000, disconnect_at_us=40_000))
    h = Host(dev)
    assert h.tick(0) == [] and dev.next_output_us == 3000
    assert h.tick(1000) == [] and h.tick(2000) == []
    assert [m.t_us for m in h.tick(3000)] == [0]          # each frame leaves 3 ms late, in order
    assert [m.t_us for m in h.take(dev.service(4000))] == [1000]
    dev.fault_config.delay_tx_us = 0
    for t in range(5000, 10_000, 1000):
        h.tick(t)
    assert [f.msg.t_us for f in h.frames][-1] == 9000
    for t in range(10_000, 14_000, 1000):
        assert h.tick(t) == []                             # stalled: silent
    assert [m.t_us for m in h.tick(14_000)] == [14_000]
    for t in range(15_000, 30_000, 1000):
        h.tick(t)
    (tel,) = h.tick(30_000)
    assert tel.faults == Fault.RESET and tel.t_us == 0 and h.frames[-1].seq == 0 and dev.stats.resets == 1
    h.tick(40_000)
    assert dev.disconnected and dev.tick(41_000) == b"" and dev.on_bytes(b"\x00", 41_000) == b""


def test_stall_trips_watchdog(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind, watchdog_ms=5)
    h = Host(dev)
    h.open_and_arm(0)
    h.send(Command(3000, 0, 0, 0), 500)
    dev.inject_stall(1000, 20_000)
    for t in range(1000, 10_000, 1000):
        h.send(Command(3000, 0, 0, 0), t)  # buffered, not processed: the firmware is hung
        h.tick(t)
    assert plant.u == (0.0, 0.0) and dev.faults & Fault.WATCHDOG


def test_disconnected_armed_device_still_trips_its_watchdog(fake_plant, device_kind):
    # The host vanished with the device armed at 3 A: whatever the transport does, the tick
    # must zero the current and latch WATCHDOG within watchdog_ms of the last command.
    dev, plant = make(fake_plant, device_kind, watchdog_ms=5)
    h = Host(dev)
    h.open_and_arm(0)
    h.send(Command(3000, 0, 0, 0), 1000)
    h.tick(1000)
    dev.disconnect()
    for t in range(2000, 6001, 1000):
        assert dev.tick(t) == b""          # no telemetry over a pulled cable ...
        assert dev.armed and plant.u == (3.0, 0.0)  # ... and within watchdog_ms it holds
    assert dev.on_bytes(encode_frame(Command(3000, 0, 0, 0), h.seq), 6000) == b""  # nothing arrives
    assert dev.stats.commands_received == 1
    assert dev.tick(6001) == b""           # 1000 + 5000 us passed: trip
    assert not dev.armed and plant.u == (0.0, 0.0) and dev.setpoint_mA == (0, 0)
    assert dev.faults & Fault.WATCHDOG and dev.stats.watchdog_trips == 1
    for t in range(7000, 20_000, 1000):
        dev.tick(t)
    assert dev.faults & Fault.WATCHDOG and plant.u == (0.0, 0.0)  # latched, stays zero


def test_scheduled_disconnect_while_armed_trips_the_watchdog(fake_plant, device_kind):
    dev, plant = make(fake_plant, device_kind, watchdog_ms=5, faults=FaultConfig(disconnect_at_us=3000))
    h = Host(dev)
    h.open_and_arm(0)
    for t in range(0, 3000, 1000):
        h.send(Command(2000, -1000, 0, 0), t)
        h.tick(t)
    assert plant.u == (2.0, -1.0)
    # From 3000 us on nothing arrives: the host keeps "sending", the device never sees it.
    for t in range(3000, 8000, 500):
        assert dev.on_bytes(encode_frame(Command(2000, -1000, 0, 0), h.seq), t) == b""
        h.seq += 1
        if t % 1000 == 0:
            assert dev.tick(t) == b""
    assert dev.disconnected and dev.stats.commands_received == 3
    # Last command at 2000 us: tripped by 7000 us at the latest.
    assert not dev.armed and plant.u == (0.0, 0.0) and dev.faults & Fault.WATCHDOG
