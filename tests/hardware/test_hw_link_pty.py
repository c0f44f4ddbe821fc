"""HostLink against the device state machine behind a real pseudo-terminal (no mock port)."""
from __future__ import annotations

import math
import time

import pytest
from cobs import cobs

from frankctl.hardware.device import DeviceConfig, FaultConfig
from frankctl.hardware.link import ArmRefused, HostLink, LinkDisconnected, ProtocolMismatch, UnsafeCommand
from frankctl.hardware.safety import SafetyLimits, SafetyMonitor
from frankctl.hardware.protocol import AckStatus, Fault, PROTOCOL_MAJOR
from frankctl.params import RobotParams

# The exchange tests are about the protocol, not about scheduling on a loaded 2-core box:
# a generous watchdog keeps them deterministic. The watchdog test sets its own.
RELAXED = DeviceConfig(watchdog_ms=500)


def exchange(link: HostLink, n: int, u_leg: float = 1.0, u_hip: float = -0.5):
    sent = []
    for _ in range(n):
        s = link.poll_telemetry(1.0)
        assert s is not None, "no telemetry"
        sent.append(link.send_command(u_leg, u_hip, s.seq))
    return sent


def wait_for(pred, timeout_s=2.0):
    end = time.perf_counter() + timeout_s
    while time.perf_counter() < end:
        if pred():
            return True
        time.sleep(0.002)
    return pred()


def test_handshake_arm_exchange_disarm(pty_device):
    dev = pty_device(config=RELAXED)
    with HostLink(dev.path, u_max_A=15.0) as link:
        ident = link.connect()
        assert ident.proto_major == PROTOCOL_MAJOR and ident.tick_rate_hz == 1000
        assert link.clear_fault().status == AckStatus.OK  # the device has just booted (RESET)
        assert link.arm().armed
        exchange(link, 200)
        assert wait_for(lambda: dev.plant.u == (1.0, -0.5))
        s = link.poll_telemetry(1.0)
        assert s.armed and s.faults == 0
        assert s.si.L == pytest.approx(0.543, abs=5e-6) and s.si.theta == pytest.approx(0.05, abs=1e-4)
        assert s.tel.cmd_seq != 0 and s.i_leg_A == 1.0
        assert link.disarm().armed is False
        assert wait_for(lambda: dev.plant.u == (0.0, 0.0))
        st = link.stats
        assert st.crc_errors == 0 and st.malformed == 0 and st.commands_sent == 200
        assert st.lost_frames == 0 and st.reordered == 0
    assert link.closed
    assert dev.dev.stats.rx_lost == 0 and not dev.dev.armed


def test_close_always_zeroes_and_disarms(pty_device):
    dev = pty_device(config=RELAXED)
    link = HostLink(dev.path, u_max_A=15.0)
    link.connect()
    link.clear_fault()
    link.arm()
    exchange(link, 20, u_leg=4.0)
    assert wait_for(lambda: dev.plant.u[0] == 4.0)
    assert link.close() is True
    assert dev.plant.u == (0.0, 0.0) and not dev.dev.armed
    assert link.close() is False  # idempotent, never raises


def test_protocol_major_mismatch_refuses_before_anything_moves(pty_device):
    dev = pty_device(config=DeviceConfig(protocol_major=PROTOCOL_MAJOR + 1))
    with HostLink(dev.path, u_max_A=15.0) as link:
        with pytest.raises(ProtocolMismatch, match="major versions must match"):
            link.connect()
        with pytest.raises(ArmRefused):
            link.arm()
        with pytest.raises(UnsafeCommand):
            link.send_command(math.nan, 0.0, 0)
    assert dev.plant.max_abs_u == 0.0 and not dev.dev.armed


def test_firmware_and_identity_mismatch_refuse(pty_device):
    dev = pty_device(config=DeviceConfig(firmware=(1, 2, 0), device_id=7))
    with HostLink(dev.path, u_max_A=15.0, min_firmware=(1, 3, 0)) as link:
        with pytest.raises(ProtocolMismatch, match="firmware 1.2.0 is older"):
            link.connect()
        with pytest.raises(ArmRefused):
            link.arm()
    with HostLink(dev.path, u_max_A=15.0, expect_device_id=8) as link:
        with pytest.raises(ProtocolMismatch, match="device id"):
            link.connect()
    assert dev.plant.max_abs_u == 0.0


def test_watchdog_trips_when_host_stalls(pty_device):
    dev = pty_device(config=DeviceConfig(watchdog_ms=20))
    with HostLink(dev.path, u_max_A=15.0) as link:
        link.connect()
        link.clear_fault()
        link.arm()
        exchange(link, 50, u_leg=2.0)
        time.sleep(0.3)  # the host stalls, 15 watchdog periods
        s = link.poll_telemetry(1.0)
        assert s.faults & Fault.WATCHDOG and not s.armed
        assert dev.plant.u == (0.0, 0.0)
        # Latched: commands do nothing, arming is refused until the fault is cleared.
        link.send_command(2.0, 0.0, s.seq)
        assert link.poll_telemetry(1.0).faults & Fault.WATCHDOG
        assert dev.plant.u == (0.0, 0.0)
        with pytest.raises(ArmRefused, match="WATCHDOG"):
            link.arm()
        assert link.clear_fault().status == AckStatus.OK
        assert link.arm().armed
        link.disarm()
    assert dev.dev.stats.watchdog_trips >= 1


def test_host_clamps_above_u_max_and_refuses_nan(pty_device):
    # The device would accept 30 A: only the host's clamp stands between the command and the motor.
    dev = pty_device(config=DeviceConfig(watchdog_ms=500, u_max_A=30.0, overcurrent_A=32.0))
    with HostLink(dev.path, u_max_A=15.0) as link:
        link.connect()
        link.clear_fault()
        link.arm()
        s = link.poll_telemetry(1.0)
        cmd = link.send_command(100.0, -15.0004, s.seq)
        assert (cmd.u_leg_mA, cmd.u_hip_mA) == (15000, -15000)
        assert link.stats.clamped_commands == 1
        assert wait_for(lambda: dev.plant.u == (15.0, -15.0))
        sent = link.stats.frames_tx
        for bad in (math.nan, math.inf, -math.inf):
            with pytest.raises(UnsafeCommand):
                link.send_command(bad, 0.0, s.seq)
        assert link.stats.frames_tx == sent  # nothing left the host
        exchange(link, 5)
    assert dev.plant.max_abs_u == 15.0


def test_dry_run_forces_zero(pty_device):
    dev = pty_device(config=RELAXED)
    with HostLink(dev.path, u_max_A=15.0, dry_run=True) as link:
        link.connect()
        link.clear_fault()
        link.arm()
        sent = exchange(link, 20, u_leg=5.0, u_hip=5.0)
        assert all(c.u_leg_mA == 0 and c.u_hip_mA == 0 and c.flags == 1 for c in sent)
    assert dev.plant.max_abs_u == 0.0 and dev.dev.stats.commands_received >= 20


def test_corrupted_and_dropped_frames_counted_and_survived(pty_device):
    dev = pty_device(config=RELAXED, faults=FaultConfig(seed=5, drop_tx=0.05, corrupt_tx=0.05, garbage_tx=0.05))
    with HostLink(dev.path, u_max_A=15.0) as link:
        link.connect(timeout_s=5.0)
        link.clear_fault(timeout_s=5.0)
        link.arm(timeout_s=5.0)
        exchange(link, 300)
        st = link.stats
        assert st.crc_errors + st.malformed > 0 and st.lost_frames > 0
        assert link.poll_telemetry(1.0).armed
        link.disarm(timeout_s=5.0)


def test_device_disconnect_raises_and_close_is_safe(pty_device):
    dev = pty_device(config=RELAXED)
    link = HostLink(dev.path, u_max_A=15.0)
    link.connect()
    link.clear_fault()
    link.arm()
    exchange(link, 10)
    with dev.lock:
        dev.dev.disconnect()
    with pytest.raises(LinkDisconnected):
        for _ in range(100):
            link.poll_telemetry(0.05)
    assert link.close() is False  # tried, could not be acknowledged, did not raise


def test_device_reset_is_visible_to_the_host(pty_device):
    dev = pty_device(config=RELAXED)
    with HostLink(dev.path, u_max_A=15.0) as link:
        link.connect()
        link.clear_fault()
        link.arm()
        exchange(link, 20)
        with dev.lock:
            dev.dev.reset(dev.now_us())
        mon = SafetyMonitor(SafetyLimits.from_params(RobotParams()))
        trip = None
        for _ in range(100):
            s = link.poll_telemetry(1.0)
            trip = mon.check_telemetry(s, expect_armed=True)
            if trip:
                break
        assert trip.kind == "device_reset"
        assert link.stats.seq_discontinuities == 1  # not thousands of "lost" frames
        assert dev.plant.u == (0.0, 0.0)


def test_lockstep_clock_one_tick_per_command(pty_device):
    dev = pty_device(config=DeviceConfig(), clock="lockstep")
    with HostLink(dev.path, u_max_A=15.0) as link:
        link.connect()
        link.clear_fault()
        link.arm()
        times = []
        for k in range(50):
            s = link.poll_telemetry(1.0)
            times.append(s.tel.t_us)
            link.send_command(0.001 * k, 0.0, s.seq)
        # Simulated time: exactly one 1 ms tick per command, however long the host took.
        assert [b - a for a, b in zip(times, times[1:])] == [1000] * 49
        assert link.stats.telemetry_superseded == 0
        link.disarm()
    assert dev.dev.stats.watchdog_trips == 0


def test_disconnected_armed_device_zeroes_within_watchdog(pty_device):
    # Judged on the device's own clock (what its firmware sees), not on the host's wall clock: a
    # loaded machine delays the device thread too, which is a latency figure for
    # benchmarks/bench_link.py, not a safety failure. The watchdog is long enough that the host
    # cannot starve it during the exchange before the cable is pulled.
    wd_ms = 200
    dev = pty_device(config=DeviceConfig(watchdog_ms=wd_ms))
    checks = []  # (now_us, last_cmd_us, armed before, armed after) of every watchdog check
    if dev.kind == "python":  # the C firmware's checks are inside its tick; test_hw_device pins their edges
        orig = dev.dev._check_watchdog

        def record(now_us):
            before = dev.dev.armed
            orig(now_us)
            checks.append((now_us, dev.dev.last_cmd_us, before, dev.dev.armed))

        dev.dev._check_watchdog = record
    link = HostLink(dev.path, u_max_A=15.0)
    link.connect()
    link.clear_fault()
    link.arm()
    exchange(link, 20, u_leg=2.0)
    assert wait_for(lambda: dev.plant.u == (2.0, -0.5), timeout_s=30.0)
    with dev.lock:
        dev.dev.disconnect()
    # The cable is out: nothing the host does reaches the device, only its watchdog can stop it.
    assert wait_for(lambda: dev.plant.u == (0.0, 0.0), timeout_s=30.0)
    with dev.lock:
        assert dev.dev.faults & Fault.WATCHDOG and not dev.dev.armed
        assert dev.dev.stats.watchdog_trips == 1
        if dev.kind == "python":
            trips = [i for i, c in enumerate(checks) if c[2] and not c[3]]
            assert len(trips) == 1
            now, last_cmd, _, _ = checks[trips[0]]
            assert now - last_cmd > wd_ms * 1000  # not early
            prev_now, prev_last, prev_armed, _ = checks[trips[0] - 1]
            assert prev_armed and prev_now - prev_last <= wd_ms * 1000  # at the first check after expiry
    assert dev._thread.is_alive()  # still ticking after the link closed
    link.close()


def _on_ack(dev, fn):
    """Call fn(req_type) just before the device sends each ACK: DeviceProtocol's _ack, or the
    C firmware's outgoing frames as the rig sees them (before its wire-fault draws)."""
    d = dev.dev
    if dev.kind == "c":
        orig_send = d._send_wire

        def tapped(wire, now_us):
            body = cobs.decode(wire.strip(b"\x00"))
            if body[0] == 0x82:  # ACK: payload byte 0 is the type answered
                fn(body[3])
            orig_send(wire, now_us)

        d._send_wire = tapped
        return
    orig = d._ack

    def wrapped(req_type, req_seq, status, now_us):
        fn(req_type)
        orig(req_type, req_seq, status, now_us)

    d._ack = wrapped


def _lose_arm_acks(dev, n=1):
    """Drop the device's next n ACKs to ARM on the wire (its drop_tx injection, aimed at them)."""
    d = dev.dev
    left = [n]

    def lossy(req_type):
        if req_type == 0x02 and left[0] > 0:
            left[0] -= 1
            d.inject_drop_tx(1)

    _on_ack(dev, lossy)


def test_lost_arm_ack_is_answered_by_armed_telemetry(pty_device):
    # With FRANK's 5-10 ms watchdog a retry after retry_s would come long after the watchdog had
    # tripped, so the link must take the first armed TELEMETRY as the ACK and feed the watchdog
    # at once. Asserted on what was sent and received, not on how fast (a loaded machine can
    # delay any frame): retry_s is long, so that a retry can only come from a link that ignored
    # the armed telemetry, and it would show as a second ARM at the device.
    dev = pty_device(config=RELAXED)
    arms = []
    _on_ack(dev, lambda req_type: arms.append(req_type) if req_type == 0x02 else None)
    with HostLink(dev.path, u_max_A=15.0) as link:
        link.connect()
        link.clear_fault()
        _lose_arm_acks(dev)
        sent_before = link.stats.commands_sent
        with dev.lock:
            received_before = dev.dev.stats.commands_received
        ack = link.arm(timeout_s=30.0, retry_s=30.0)
        assert ack.status == AckStatus.OK and ack.armed
        assert link.stats.arm_acked_by_telemetry == 1 and dev.dev.stats.injected_tx_drops == 1
        assert len(arms) == 1  # one ARM reached the device: no retry
        assert link.stats.commands_sent == sent_before + 1  # the zero command that feeds the watchdog
        # ... and it reached the device while armed
        assert wait_for(lambda: dev.dev.stats.commands_received == received_before + 1, timeout_s=30.0)
        exchange(link, 100, u_leg=1.0)
        assert wait_for(lambda: dev.plant.u == (1.0, -0.5), timeout_s=30.0)
        s = link.poll_telemetry(1.0)
        assert s.armed and s.faults == 0
        with dev.lock:
            assert dev.dev.stats.watchdog_trips == 0
        link.disarm()


def test_lost_arm_is_retried(pty_device):
    dev = pty_device(config=RELAXED)
    with HostLink(dev.path, u_max_A=15.0) as link:
        link.connect()
        link.clear_fault()
        with dev.lock:
            dev.dev.inject_drop_rx(1)  # the ARM itself never reaches the firmware
        t0 = time.perf_counter()
        ack = link.arm()
        assert ack.status == AckStatus.OK and ack.armed and time.perf_counter() - t0 >= 0.1
        assert dev.dev.stats.injected_rx_drops == 1 and link.stats.arm_acked_by_telemetry == 0
        link.disarm()
