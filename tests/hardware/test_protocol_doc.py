"""Rules docs/protocol.md states for a device implementer (issue 22 item 6), pinned against the
emulator's code: §7a's lockstep clock, §5's current sampling, held state and contact flag.

No threads and no wall time: the lockstep emulator is driven by calling its per-read handler
with encoded frames, and the plant is stepped directly, so nothing here depends on timing."""
from __future__ import annotations

import math

import pytest

from frankctl.hardware.emulated_plant import SimPlant
from frankctl.hardware.emulator import Emulator
from frankctl.hardware.protocol import (Ack, Arm, ClearFault, Command, FrameDecoder, Hello, Ident, Telemetry,
                                        counts_to_si, encode_frame)
from frankctl.model.hybrid import STANCE
from frankctl.sim import plant as pl

from .conftest import hw_config


class LockstepHost:
    """The host's side of a lockstep emulator, one read per frame, without its serve thread."""

    def __init__(self, em: Emulator):
        self.em = em
        self.seq = 100
        self.decoder = FrameDecoder()

    def send(self, msg) -> list:
        """One frame as one read; the frames the emulator sent back."""
        self.seq += 1
        return self.decoder.feed(self.em._lockstep(encode_frame(msg, self.seq)))

    @staticmethod
    def telemetry(frames: list) -> list[tuple[int, Telemetry]]:
        return [(f.seq, f.msg) for f in frames if isinstance(f.msg, Telemetry)]


@pytest.fixture
def lockstep(compiled, device_kind):
    em = Emulator(hw_config("commands.hops=1"), clock="lockstep", tcp_port=0, device_kind=device_kind)
    yield LockstepHost(em)
    em.transport.close()


def test_lockstep_clock_rules(lockstep):
    """§7a: an answered request ticks at the same T; every accepted COMMAND, armed or not,
    advances T by exactly one tick; §5 "Before release": the held robot reports La_flight."""
    host, em = lockstep, lockstep.em
    tick_us = em.tick_us
    frames = host.send(Hello(nonce=7))
    assert any(isinstance(f.msg, Ident) for f in frames)
    ((_, t0),) = host.telemetry(frames)
    ((_, t1),) = host.telemetry(host.send(ClearFault()))
    assert t1.t_us == t0.t_us, "an answered request must not advance device time"

    # disarmed: the COMMAND is accepted (cmd_seq), ticks once, moves nothing
    ((_, t2),) = host.telemetry(host.send(Command(3000, 0, answers_seq=0, horizon=())))
    assert t2.t_us == t1.t_us + tick_us
    assert t2.cmd_seq == host.seq and not t2.armed
    assert (t2.L, t2.La, t2.theta, t2.x, t2.y) == (t1.L, t1.La, t1.theta, t1.x, t1.y), "the held robot moved"
    assert t2.i_leg_mA == 0, "a disarmed device drove current"
    cfg = em.cfg
    si = counts_to_si(em.device_config.scaling, t2.counts)
    assert si.La == pytest.approx(cfg.controller.La_flight, abs=1e-7)
    assert si.x == pytest.approx(0.0, abs=1e-7) and si.y == pytest.approx(cfg.initial.y_apex, abs=1e-7)
    assert si.theta == pytest.approx(math.radians(cfg.touchdown.theta0_deg), abs=1e-7)

    frames = host.send(Arm())
    assert any(isinstance(f.msg, Ack) and f.msg.armed for f in frames)
    ((seq3, t3),) = host.telemetry(frames)
    assert t3.t_us == t2.t_us and t3.armed

    # armed, with a horizon: the period after the sample runs on E[0]; the tick then plays E[1],
    # and the currents it reports are E[0]'s, sampled before the playback (§5)
    ((_, t4),) = host.telemetry(host.send(Command(1000, -200, answers_seq=seq3, horizon=((2000, -400), (3000, -600)))))
    assert t4.t_us == t3.t_us + tick_us and t4.cmd_seq == host.seq
    assert (t4.i_leg_mA, t4.i_hip_mA) == (1000, -200)
    assert tuple(em.dev.setpoint_mA) == (2000, -400)


def test_contact_flag_is_the_true_phase_delayed_by_contact_delay_ticks(compiled):
    """§5 "The contact flag": the emulator's flag follows the simulator's phase, late by exactly
    sensors.contact_delay_ticks samples, with no debounce. Stepped as the device ticks: one plant
    period, then one sample."""
    delays = {}
    for d in (0, 3):
        sp = SimPlant(hw_config(f"sensors.contact_delay_ticks={d}", "commands.hops=1"))
        sp.release()
        stance_tick = flag_tick = None
        for k in range(1, 2000):
            sp.step()
            if stance_tick is None and int(sp.robot.ps[pl.PS_PHASE]) == STANCE:
                stance_tick = k
            if sp.read_raw().contact:
                flag_tick = k
                break
        assert stance_tick is not None and flag_tick is not None
        delays[d] = flag_tick - stance_tick
    assert delays == {0: 0, 3: 3}
