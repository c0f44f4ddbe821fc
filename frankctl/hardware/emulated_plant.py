"""The simulated FRANK under an emulated device: the simulator (or MuJoCo) as the firmware's ``Plant``.

The robot is the project's simulator (the plant pieces of :class:`~frankctl.sim.robot.SimRobot`:
the config's plant parameters with their mismatch, its sensor noise, quantisation and delay, its
ground), stepped one control period per device tick and read as encoder counts, a contact switch
and motor currents. Its noise rows are drawn in the order SimRobot draws them, so a lockstep run
against it repeats ``frankctl simulate``.
"""
from __future__ import annotations

import numpy as np

from frankctl.build import initial_flight_state, make_sim_robot
from frankctl.config.schema import ExperimentConfig
from frankctl.layout import M_CONTACT, M_L, M_LA, M_LEN, M_TH, M_X, M_Y
from frankctl.model.hybrid import STANCE, stance_grf
from frankctl.sim import plant as pl

from .device import RawSample
from .protocol import ChannelScale, EncoderCounts, EncoderScaling, amps_to_mA, si_to_counts

# 1e8 counts per metre / radian: 10 nm and 10 nrad steps keep the wire's quantisation far below
# the simulator's own sensor model, and i32 still spans +-21 m of hip travel.
FINE_SCALING = EncoderScaling(*(ChannelScale(1e8) for _ in range(5)))


class _NoiseSchedule:
    """Sensor-noise rows in the order SimRobot uses them.

    SimRobot draws (chunk x channels) blocks of standard normals and uses one row a tick. A block
    ends at a change of the contact flag (the sample that shows it used the old block's row; the
    next tick, which commands without sampling, is the new block's row 0), after the tick that
    passes an apex following a take-off, or when it is used up; SimRobot's returns for the
    host's own reasons (a touch-down the estimate accepts ticks after the switch closed, the
    settled-foot re-plan) do not end one. The emulator knows all three from the plant and the
    samples, so it can replay the same rows: that is what makes a noisy lockstep run match
    ``simulate``. If SimRobot changes how it draws noise, this must follow (the lockstep
    replay test, tests/hardware/test_hw_run.py, fails loudly if it does not).
    """

    def __init__(self, rng: np.random.Generator, chunk: int, noisy: bool):
        self.rng, self.chunk, self.noisy = rng, chunk, noisy
        self.block: np.ndarray | None = None
        self.row = 0
        self._zero = np.zeros(pl.N_CH)

    def _new_block(self, row: int) -> None:
        self.block = self.rng.standard_normal((self.chunk, pl.N_CH)) if self.noisy else None
        self.row = row

    def sample_row(self) -> np.ndarray:
        if not self.noisy:
            return self._zero
        if self.block is None:
            self._new_block(self.row)
        assert self.block is not None
        return self.block[self.row]

    def contact_changed(self) -> None:
        self._new_block(0)

    def stepped(self, hop_ended: bool) -> None:
        self.row += 1
        if hop_ended or self.row >= self.chunk:
            self.block = None
            self.row = 0


class SimPlant:
    """The simulator as the device firmware's ``Plant``: encoders, contact switch, motor currents."""

    def __init__(self, cfg: ExperimentConfig, scaling: EncoderScaling = FINE_SCALING):
        self.cfg = cfg
        self.scaling = scaling
        self.u = (0.0, 0.0)
        self.max_abs_u = 0.0
        self.restages = 0
        self.stage()
        self.restages = 0

    def stage(self) -> None:
        """Put the robot at the config's initial state, held, with fresh seeded noise and ground."""
        self.robot = robot = make_sim_robot(self.cfg)
        robot.reset(initial_flight_state(self.cfg))
        noisy = bool(np.any(robot.sc[pl.SC_NOISE:pl.SC_NOISE + 5] > 0))
        self.noise = _NoiseSchedule(robot.rng, robot.trace.shape[0], noisy)
        self.meas = np.zeros(M_LEN)
        self.hop = 0
        self.released = False
        self.fallen = pl.FALL_NONE
        self.steps = 0
        self._contact = 0.0  # what the host's estimator believes before its first sample: flight
        self._counts: EncoderCounts | None = None
        self._contact_flag = False
        self.restages += 1

    @property
    def t(self) -> float:
        """Run time: plant seconds since release."""
        return self.robot.t

    def release(self) -> None:
        self.released = True

    def read_raw(self) -> RawSample:
        # Sampling twice at one instant (a session tick, an arm tick) must read the same thing
        # and must not consume a noise row or a delay-ring slot the simulator would not.
        if self._counts is None:
            self._sample(self.noise.sample_row())
            m = self.meas
            if m[M_CONTACT] != self._contact:
                self._contact = m[M_CONTACT]
                self.noise.contact_changed()
            self._counts = si_to_counts(self.scaling, m[M_L], m[M_LA], m[M_TH], m[M_X], m[M_Y])
            self._contact_flag = m[M_CONTACT] > 0.5
        assert self._counts is not None
        return RawSample(self._counts, amps_to_mA(self.u[0]), amps_to_mA(self.u[1]), self._contact_flag, 0)

    def _sample(self, noise_row: np.ndarray) -> None:
        """One sensor sample of the plant into self.meas (the simulator's sensor model)."""
        r = self.robot
        pl.sample_sensors(r.ps, r.sc, r.ring, noise_row, r.p, self.meas)

    def apply_current(self, u_leg_A: float, u_hip_A: float) -> None:
        self.u = (u_leg_A, u_hip_A)
        self.max_abs_u = max(self.max_abs_u, abs(u_leg_A), abs(u_hip_A))

    def step(self) -> None:
        """One control period under the held currents, as SimRobot's tick loop does it."""
        if not self.released or self.fallen:
            return  # held by the operator, or lying on the floor
        fall, hop_ended = self._advance()
        self.steps += 1
        self._counts = None
        if fall != pl.FALL_NONE:
            self.fallen = fall
            return
        if hop_ended:
            self._record_hop()
            self.hop += 1
            self.robot.new_hop(self.hop)  # the next foothold's ground height, as in the simulator
        self.noise.stepped(hop_ended)

    def _advance(self) -> tuple[int, bool]:
        """The plant one period on under self.u: (fall code, whether the hop's apex was passed)."""
        r = self.robot
        ps, p = r.ps, r.p
        u_leg, u_hip = self.u
        if int(ps[pl.PS_PHASE]) == STANCE:
            _, grf_n = stance_grf(ps[pl.PS_XS:pl.PS_XS + 6], u_leg, u_hip, p)
            ps[pl.PS_NEG_GRF] = ps[pl.PS_NEG_GRF] + 1 if grf_n < 0.0 else 0.0
        apex = pl.integrate_tick(ps, u_leg, u_hip, r.sg, p, r.hs)
        return pl.fall_check(ps, r.sg, p), apex == 1 and r.hs[pl.HS_T_TO] == r.hs[pl.HS_T_TO]

    def _record_hop(self) -> None:
        """Called with the hop's record complete, before the next hop resets it."""


class MujocoSimPlant(SimPlant):
    """The MuJoCo plant (plant.engine: mujoco) as the device firmware's ``Plant``: the same
    staging, noise schedule and hop counting as :class:`SimPlant`, stepped by MuJoCo."""

    def _sample(self, noise_row: np.ndarray) -> None:
        self.robot.sample(noise_row, self.meas)

    def _advance(self) -> tuple[int, bool]:
        r = self.robot
        u_leg, u_hip = self.u
        prev = r._state
        r.plant.step(u_leg, u_hip)
        r._state = r.plant.state()
        apex = r.hop.after_step(r.plant.t, 0.0, float("nan"), u_leg, prev, r._state)
        return r.hop.fall(r.plant.t, r._state), apex == 1

    def _record_hop(self) -> None:
        # the plant's truth of each hop, for grading a run by what the robot did rather than by
        # the host's estimate (tools/mujoco_table.py)
        r = self.robot
        self.truth_hops.append({"step": self.hop, "h_apex": r.hs[pl.HS_Y_APEX], "xdot_apex": r.hs[pl.HS_XD_APEX],
                                "foot_x": r.hs[pl.HS_FOOT_X], "ground_y": r.hs[pl.HS_GROUND_Y],
                                **r.step_extras()})

    def stage(self) -> None:
        super().stage()
        self.truth_hops: list[dict] = []


def make_plant(cfg: ExperimentConfig, scaling: EncoderScaling = FINE_SCALING) -> SimPlant:
    """The emulated robot of cfg's plant engine."""
    stepped = cfg.plant.engine == "mujoco" or cfg.ground.contact == "compliant"  # both MujocoRobot's loop
    return MujocoSimPlant(cfg, scaling) if stepped else SimPlant(cfg, scaling)


def warm_plant(cfg: ExperimentConfig) -> None:
    """Compile (or load from numba's cache) every plant call, before the device starts ticking:
    a first call that compiles for seconds would stall the firmware loop and trip its watchdog."""
    sp = make_plant(cfg)
    sp.release()
    for _ in range(3):
        sp.read_raw()
        sp.step()
    xs = np.zeros(6)
    xs[1] = cfg.robot.L0
    stance_grf(xs, 0.0, 0.0, cfg.robot.to_array())
