"""Rules docs/protocol.md states for a device implementer (issue 22 item 6), pinned against the
emulator's code: §7a's lockstep clock and ring, §5's current sampling, held state and contact
flag (threshold, delay, debounce); the numbers §5 states, read from the document; θ and the foot
of a pitched boom on MuJoCo's own kinematics.

No threads and no wall time: the lockstep emulator is driven by calling its per-read handler
with encoded frames, and the plant is stepped directly, so nothing here depends on timing."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from frankctl.hardware.emulated_plant import SimPlant
from frankctl.hardware.emulator import Emulator
from frankctl.hardware.protocol import (Ack, Arm, ClearFault, Command, FrameDecoder, Hello, Ident, Telemetry,
                                        counts_to_si, encode_frame)
from frankctl.model.hybrid import STANCE
from frankctl.sim import plant as pl

from .conftest import hw_config

ROOT = Path(__file__).resolve().parents[2]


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


def test_lockstep_ring_holds_every_ticks_telemetry_and_no_ack(lockstep):
    """§7a "The §5a ring": a no-advance tick (the one answering ARM) has a ring slot of its own,
    and the ACK sent with it has none. A COMMAND answering the TELEMETRY one tick before ARM's
    is therefore one tick late (L = 1) and applies E[1] at once; had the ACK entered the ring it
    would be two late (E[2]), had the ARM tick not, on time (E[0])."""
    host, em = lockstep, lockstep.em
    host.send(Hello(nonce=7))
    ((seq_before, _),) = host.telemetry(host.send(ClearFault()))
    frames = host.send(Arm())
    assert any(isinstance(f.msg, Ack) and f.msg.armed for f in frames)
    ((_, t_arm),) = host.telemetry(frames)
    ((_, t),) = host.telemetry(host.send(Command(1000, -200, answers_seq=seq_before,
                                                 horizon=((2000, -400), (3000, -600), (4000, -800)))))
    # the period after the ARM tick's sample ran on E[1]; the tick after it plays E[2]
    assert t.t_us == t_arm.t_us + em.tick_us
    assert (t.i_leg_mA, t.i_hip_mA) == (2000, -400)
    assert tuple(em.dev.setpoint_mA) == (3000, -600)


@pytest.mark.parametrize("delay, debounce", [(0, 0), (3, 0), (1, 2)])
def test_contact_flag_lags_the_true_phase_by_delay_plus_debounce_ticks(compiled, delay, debounce):
    """§5 "The contact flag": the emulator's flag follows the simulator's phase, late by exactly
    sensors.contact_delay_ticks + sensors.contact_debounce_ticks samples at the touch-down (at
    zero current the released robot lands, and its foot unloads instead of taking off).
    Stepped as the device ticks: one plant period, then one sample."""
    sp = SimPlant(hw_config(f"sensors.contact_delay_ticks={delay}", f"sensors.contact_debounce_ticks={debounce}",
                            "commands.hops=1"))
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
    assert flag_tick - stance_tick == delay + debounce


# ---------------------------------------------------------------------------------------------
# The numbers §5 states, read from the document itself

DOC = (ROOT / "docs" / "protocol.md").read_text()


def doc_number(pattern: str) -> float:
    m = re.search(pattern.replace(" ", r"\s+"), DOC)  # the document's lines wrap anywhere
    assert m, f"docs/protocol.md no longer says {pattern!r}"
    return float(m.group(1))


def test_doc_numbers_are_the_codes_defaults():
    """y_pivot (§5 "Coordinates"), the held L_a (§5 "Before release") and the host's acceptance
    of the contact flag (§5 "The contact flag") as the document states them."""
    from frankctl.config.schema import ControllerCfg, EstimatorCfg
    from frankctl.params import RobotParams

    assert doc_number(r"\(default ([0-9.]+) m, `configs/frank\.yaml`") == RobotParams.model_fields["y_pivot"].default
    frank = yaml.safe_load((ROOT / "configs" / "frank.yaml").read_text())
    assert frank["y_pivot"] == RobotParams.model_fields["y_pivot"].default
    assert doc_number(r"`controller\.La_flight`\*\* \(default ([0-9.]+) m\)") == ControllerCfg.model_fields["La_flight"].default
    est = EstimatorCfg.model_fields
    assert doc_number(r"`estimator\.touchdown_rate` = ([0-9.]+)") == est["touchdown_rate"].default
    assert doc_number(r"`estimator\.touchdown_max_ticks` = ([0-9]+)") == est["touchdown_max_ticks"].default
    assert doc_number(r"`estimator\.takeoff_tol_m` = ([0-9.]+) mm") / 1e3 == pytest.approx(est["takeoff_tol_m"].default)


def _mujoco_drop(threshold_n: float, monkeypatch) -> tuple[list[float], list[bool]]:
    """The MuJoCo emulator's robot released at zero current, 300 ticks: the foot's normal force
    after each tick and whether that tick's sample shows CONTACT, the switch at ``threshold_n``."""
    from frankctl.hardware.emulated_plant import MujocoSimPlant
    from frankctl.sim import mujoco_plant

    monkeypatch.setattr(mujoco_plant, "CONTACT_THRESHOLD_N", threshold_n)
    sp = MujocoSimPlant(hw_config("commands.hops=1", "plant.engine=mujoco"))
    sp.release()
    grf, flag = [], []
    for _ in range(300):
        sp.step()
        grf.append(sp.robot.hop.grf_n)
        flag.append(bool(sp.read_raw().contact))
    return grf, flag


def test_doc_contact_threshold_is_the_mujoco_emulators(compiled, monkeypatch):
    """§5 "The contact flag": the MuJoCo emulator's switch is closed at exactly the samples whose
    foot normal force exceeds the document's threshold, no debounce. The landing's force rings
    through the threshold (223 N at the first contact, down to 0.5 N as the foot rebounds, then
    up again: samples in contact below 5 N), so a switch closed on any contact fails; at 10x the
    threshold too, so one that ignores the threshold's value fails."""
    pytest.importorskip("mujoco")
    from frankctl.sim import mujoco_plant

    threshold = doc_number(r"exceeds \*\*([0-9.]+) N\*\*")
    assert mujoco_plant.CONTACT_THRESHOLD_N == threshold
    for thr in (threshold, 10 * threshold):
        grf, flag = _mujoco_drop(thr, monkeypatch)
        assert any(0.0 < f <= thr for f in grf), "no sample tells the threshold from contact"
        assert any(flag) and flag == [f > thr for f in grf], thr


def _pitched_leg(hip_perp_of_pitch):
    """MuJoCo's FRANK held with the boom pitched up 3.2 deg (hip 0.12 m above the pivot), θ = -0.1,
    its lateral joint at ``hip_perp_of_pitch(ψ)``: (θ as the plant reports it, ψ, hip, the foot's
    contact point L0 along the leg), from MuJoCo's own kinematics, not frankctl's model."""
    pytest.importorskip("mujoco")
    from frankctl.sim.mjcf import FOOT_RADIUS_M, ContactSpec
    from frankctl.sim.mujoco_plant import MujocoPlant

    rp = hw_config("commands.hops=1").robot
    plant = MujocoPlant(rp, ContactSpec(), 1e-3)
    plant.set_flight_state(np.array([0.0, rp.y_pivot + 0.12, -0.1, 0.02, 0.0, 0.0, 0.0, 0.0]))
    mj, m, d = plant.mj, plant.model, plant.data
    psi = float(d.qpos[plant.qa["pitch"]])
    if hip_perp_of_pitch is not None:
        d.qpos[plant.qa["hip_perp"]] = hip_perp_of_pitch(psi)
        mj.mj_forward(m, d)
    hip = d.xpos[mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "torso")].copy()
    centre = d.geom_xpos[plant.foot]
    assert np.linalg.norm(centre - hip) == pytest.approx(rp.L0 - FOOT_RADIUS_M, abs=1e-9)
    tip = hip + rp.L0 * (centre - hip) / np.linalg.norm(centre - hip)
    return plant.state(), psi, hip, tip, rp


@pytest.mark.parametrize("plane", ["vertical", "tilted with the boom"])
def test_theta_and_the_foot_when_the_boom_pitches(plane):
    """§5 "Coordinates", θ: θ is the hip hinge's angle whatever the pitch; with the leg's plane
    vertical the foot is where the host's expression puts it, (x - L·sin θ, y - L·cos θ); with
    the plane tilted by the pitch (no lateral joint), L·cos θ·cos ψ below the hip, as the
    document says. At yaw 0 forward is +y and the boom +x (sim/mjcf.py); the lateral joint at
    +ψ in MuJoCo's axes is what makes the plane vertical."""
    state, psi, hip, tip, rp = _pitched_leg((lambda psi: psi) if plane == "vertical" else (lambda psi: 0.0))
    th, y = state[0], state[4]
    assert th == pytest.approx(-0.1, abs=1e-12)
    assert y == pytest.approx(rp.y_pivot + rp.L_B * math.sin(psi), abs=1e-12)
    assert hip[2] == pytest.approx(y, abs=1e-9)
    assert hip[1] - tip[1] == pytest.approx(rp.L0 * math.sin(th), abs=1e-9)  # the hip ahead for θ > 0
    beta = 0.0 if plane == "vertical" else psi
    assert hip[2] - tip[2] == pytest.approx(rp.L0 * math.cos(th) * math.cos(beta), abs=1e-9)
    assert tip[0] - hip[0] == pytest.approx(rp.L0 * math.cos(th) * math.sin(beta), abs=1e-9)  # to the side
    if beta:
        # the document's figure for this pose
        assert 1e3 * (rp.L0 * math.cos(th) - (hip[2] - tip[2])) == pytest.approx(
            doc_number(r"second order in β: ([0-9.]+) mm"), abs=0.005)


def test_the_mujoco_plants_lateral_servo_holds_the_leg_plane_vertical():
    """§5: the MuJoCo plant's lateral joint holds the leg's plane vertical in flight, as FRANK's
    does, so at touch-down the host's foot expression holds: staged at its set-point, and held
    there while the boom pitches in flight. (With the set-point's sign wrong, as it once was, the
    foot sat L0·cos θ·sin 2ψ = 61 mm to the side and 3.5 mm high.)"""
    _, _, hip, tip, _ = _pitched_leg(None)
    assert tip[0] - hip[0] == pytest.approx(0.0, abs=1e-6)
    # in flight the servo follows the pitch: 40 ms of free fall from the pitched pose
    from frankctl.sim.mjcf import ContactSpec
    from frankctl.sim.mujoco_plant import MujocoPlant
    rp = hw_config("commands.hops=1").robot
    plant = MujocoPlant(rp, ContactSpec(), 1e-3)
    plant.set_flight_state(np.array([0.0, rp.y_pivot + 0.12, -0.1, 0.02, 0.3, 0.4, 0.0, 0.0]))
    worst = 0.0
    for _ in range(40):
        plant.contact()
        plant.step(0.0, 0.0)
        q = plant.data.qpos
        worst = max(worst, abs(q[plant.qa["hip_perp"]] - q[plant.qa["pitch"]]))
    assert worst < 8.4e-3  # rad; 2.8e-3 measured (the servo lags the pitching boom); the wrong sign gives about 2ψ = 0.11 rad
