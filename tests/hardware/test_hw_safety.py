"""Host-side safety limits (pure) and transports other than a pty."""
from __future__ import annotations

import math
import socket
import threading

import pytest

from frankctl.hardware.device import DeviceConfig, DeviceProtocol
from frankctl.hardware.link import HostLink, LinkTimeout
from frankctl.hardware.safety import SafetyLimits, SafetyMonitor
from frankctl.hardware.protocol import Fault
from frankctl.params import RobotParams


def test_limits_from_params_and_bounds():
    p = RobotParams()
    lim = SafetyLimits.from_params(p)
    assert lim.L_max_m == pytest.approx(p.L0 + 0.01) and lim.La_min_m == pytest.approx(p.La_min - 0.005)
    mon = SafetyMonitor(lim)
    assert mon.check_state(0.50, 0.02, 0.1) is None
    assert mon.check_state(0.60, 0.02, 0.1).kind == "leg_length"
    assert mon.check_state(0.50, 0.2, 0.1).kind == "sea"
    assert mon.check_state(0.50, 0.02, -1.0).kind == "angle"
    assert mon.check_state(math.nan, 0.02, 0.1).kind == "leg_length"
    assert mon.trip.kind == "leg_length"  # the first trip is the one kept


def test_device_state_checks():
    mon = SafetyMonitor(SafetyLimits.from_params(RobotParams()))
    assert mon.check_device(0, armed=True, expect_armed=True) is None
    assert mon.check_device(0, armed=False, expect_armed=False) is None
    assert mon.check_device(0, armed=False, expect_armed=True).kind == "device_disarmed"
    assert mon.check_device(int(Fault.WATCHDOG), False, True).message == "device fault WATCHDOG"
    assert mon.check_device(int(Fault.RESET | Fault.WATCHDOG), False, True).kind == "device_reset"


def test_consecutive_missed_deadlines_abort():
    mon = SafetyMonitor(SafetyLimits.from_params(RobotParams(), max_missed_deadlines=3))
    for missed in (True, True, False, True, True):
        assert mon.record_deadline(missed) is None
    assert mon.record_deadline(True).kind == "missed_deadlines"
    assert mon.missed_total == 5


def test_loop_url_echo_is_not_a_device():
    # loop:// echoes our own HELLO: a host->device frame is ignored, and no IDENT ever comes.
    with HostLink("loop://", u_max_A=15.0) as link:
        with pytest.raises(LinkTimeout):
            link.connect(timeout_s=0.3)
        assert link.stats.unexpected >= 1 and link.ident is None


def test_socket_url(fake_plant):
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    dev = DeviceProtocol(fake_plant, DeviceConfig(watchdog_ms=500))
    stop = threading.Event()

    def serve():
        # Lockstep-style device over TCP: a tick per session and per command.
        conn, _ = srv.accept()
        conn.settimeout(0.05)
        t = 0
        with conn:
            while not stop.is_set():
                try:
                    data = conn.recv(4096)
                except socket.timeout:
                    continue
                if not data:
                    return
                h, c = dev.stats.hellos, dev.stats.commands_received
                out = dev.on_bytes(data, t)
                if dev.stats.hellos != h:
                    out += dev.tick(t)
                for _ in range(dev.stats.commands_received - c):
                    t += 1000
                    out += dev.tick(t)
                conn.sendall(out)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        with HostLink(f"socket://127.0.0.1:{port}", u_max_A=15.0) as link:
            # HostLink turns Nagle off itself: no caller has to reach into pyserial for it.
            assert link._ser._socket.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) != 0
            link.connect()
            link.clear_fault()
            link.arm()
            for _ in range(20):
                s = link.poll_telemetry(1.0)
                link.send_command(2.0, 0.0, s.seq)
            assert link.poll_telemetry(1.0).i_leg_A == 2.0
        assert fake_plant.u == (0.0, 0.0) and not dev.armed
    finally:
        stop.set()
        th.join(2.0)
        srv.close()


def test_horizon_entries_clamped_refused_and_negotiated_on_the_host():
    from frankctl.hardware.link import UnsafeCommand
    from frankctl.hardware.protocol import Command, EncoderScaling, FrameDecoder, Ident

    class Wire:
        def __init__(self):
            self.out = b""

        def write(self, b):
            self.out += b

        def close(self):
            pass

    link = HostLink("loop://", u_max_A=15.0, horizon=3)
    link._ser = w = Wire()
    assert link.horizon == 0  # not connected: no device has said what it stores
    link.ident = Ident(1, 1, (1, 0, 0), 1, 2, 1000, 5, 10_000, EncoderScaling(), 60)
    assert link.horizon == 3 and link.u_max_A == 10.0  # the smaller of host and device
    cmd = link.send_command(1.0, 0.0, 7, horizon_A=[(30.0, -30.0), (0.0015, -0.0025), (1.0, 1.0), (2.0, 2.0)])
    assert cmd.horizon == ((10_000, -10_000), (2, -2), (1000, 1000))  # clamped, ties to even, cut to 3
    assert FrameDecoder().feed(w.out)[0].msg == cmd
    with pytest.raises(UnsafeCommand):
        link.send_command(1.0, 0.0, 8, horizon_A=[(0.0, math.nan)])
    link.ident = Ident(1, 0, (1, 0, 0), 1, 2, 1000, 5, 10_000, EncoderScaling())  # a 1.0 device
    assert link.horizon == 0 and link.send_command(1.0, 0.0, 9, horizon_A=[(1.0, 1.0)]).horizon == ()
    link.dry_run, link.ident = True, Ident(1, 1, (1, 0, 0), 1, 2, 1000, 5, 10_000, EncoderScaling(), 60)
    assert link.send_command(1.0, 0.0, 10, horizon_A=[(5.0, 5.0)]).horizon == ((0, 0),)
    assert isinstance(cmd, Command)
