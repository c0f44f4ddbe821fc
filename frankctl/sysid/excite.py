"""Excitation experiments for system identification (pure: config in, log rows out).

Two kinds of episode, each aimed at the equations that identify a group of parameters:

- ``bench``: the body clamped in a fixture, the leg hanging on its stop, a current chirp on the
  SEA around a position servo. Only the SEA equation acts (flight form, spring on the stop), so
  it pins gamma, k (against the known k_p), b1 and f1 without the body's dynamics in the way.
- ``drop``: the robot released from rest above the ground, falling onto the leg and bouncing on
  it, with chirps on the SEA and the hip in flight and stance. Stance identifies k again (now
  against the body's weight and mass), b2, f2; the hip chirps identify b3.

Simulation uses the project's plant: ``integrate_tick`` (hybrid dynamics with event location)
for drops and ``rk4_step`` in the flight phase for the bench, whose La equation does not depend
on the body's motion, so pinning the body is exact; the hip is left at rest there. Sensors go
through the plant's ``sample_sensors`` (noise, quantisation, delay). The rows are the run
format's ``trace.csv`` columns plus ``held`` (1 on bench rows); ``step`` is the episode index.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import Field, field_validator, model_validator

from frankctl.config.schema import HipMin_m, PlantCfg, SensorsCfg, StrictModel as _Strict, Substeps, ThetaMax_deg
from frankctl.layout import M_CONTACT, M_L, M_LA, M_LEN, M_TH, M_X, M_Y
from frankctl.estimation import rk4_step
from frankctl.build import sensor_array
from frankctl.model.hybrid import FLIGHT, STANCE, stance_grf
from frankctl.params import RobotParams, no_bool_for_number
from frankctl.sim import plant as pl

EXCITE_COLUMNS = pl.TRACE_COLUMNS + ("held",)
_COL = {c: i for i, c in enumerate(EXCITE_COLUMNS)}
_pos = dict(gt=0, allow_inf_nan=False)
_nonneg = dict(ge=0, allow_inf_nan=False)
_fin = dict(allow_inf_nan=False)
_TRUTH = ("theta", "L", "La", "x", "y", "xd", "yd", "thetad", "Ld", "Lad")  # plant.true_outputs order




class Chirp(_Strict):
    """A linear sine sweep A*sin(2*pi*(f0*t + (f1-f0)*t^2/(2T)) + phi), phi random per episode."""

    amplitude_A: float = Field(0.0, description="current amplitude [A]", **_nonneg)
    f0_hz: float = Field(0.5, description="start frequency [Hz]", **_pos)
    f1_hz: float = Field(10.0, description="end frequency [Hz]", **_pos)


class Servo(_Strict):
    kp: float = Field(description="position gain [A/m or A/rad]", **_nonneg)
    kd: float = Field(description="rate gain [A s/m or A s/rad]", **_nonneg)


class BenchEpisode(_Strict):
    """Leg in the air, body clamped: SEA chirp around a position servo (hip at rest)."""

    # the shared no-boolean check, without the discriminator (pydantic refuses a before-validator there)
    _no_bool = field_validator("repeat", "duration_s", "La_set", "sea_steps_A", mode="before")(
        classmethod(no_bool_for_number))

    kind: Literal["bench"]
    repeat: int = Field(1, ge=1, le=100)
    duration_s: float = Field(3.0, **_pos)
    La_set: float = Field(0.05, description="SEA set-point [m]; keep above -c_main so the leg stays on its stop", **_fin)
    sea: Servo = Servo(kp=60.0, kd=1.5)
    sea_chirp: Chirp = Chirp(amplitude_A=2.0, f0_hz=0.3, f1_hz=12.0)
    sea_steps_A: float = Field(0.0, description="random current steps added every 0.25 s, +-this [A] (Coulomb friction at low speed)", **_nonneg)


class DropEpisode(_Strict):
    """Released from rest at hip height h (leg vertical), falls onto the leg and bounces."""

    _no_bool = field_validator("repeat", "duration_s", "La_set", mode="before")(classmethod(no_bool_for_number))

    kind: Literal["drop"]
    repeat: int = Field(1, ge=1, le=100)
    duration_s: float = Field(1.5, **_pos)
    height: tuple[float, float] = Field((0.60, 0.68), description="release hip height range [m], drawn per repeat")
    La_set: float = Field(0.05, **_fin)
    sea: Servo = Servo(kp=60.0, kd=1.5)
    hip: Servo = Servo(kp=60.0, kd=4.0)
    sea_chirp_flight: Chirp = Chirp(amplitude_A=0.9, f0_hz=2.0, f1_hz=15.0)
    sea_chirp_stance: Chirp = Chirp(amplitude_A=1.5, f0_hz=0.5, f1_hz=12.0)
    hip_chirp_flight: Chirp = Chirp(amplitude_A=0.5, f0_hz=2.0, f1_hz=10.0)
    hip_chirp_stance: Chirp = Chirp(amplitude_A=1.0, f0_hz=0.5, f1_hz=8.0)
    hip_quiet_s: float = Field(0.08, description="no hip chirp this long before the predicted first touch-down [s]", **_nonneg)

    @model_validator(mode="after")
    def _range(self) -> "DropEpisode":
        if self.height[0] > self.height[1]:
            raise ValueError(f"height range {self.height} must be (low, high)")
        return self


class ExciteSim(_Strict):
    substeps: Substeps = Field(4, description="plant RK4 steps per tick")
    y_min: HipMin_m = Field(0.3, description="an episode ends early (the robot is caught) below this hip height [m]")
    theta_max_deg: ThetaMax_deg = Field(25.0, description="... or beyond this leg angle [deg]")
    gap_s: float = Field(1.0, description="time between episodes in the log [s] (the operator resets the robot)", **_pos)


class ExciteConfig(_Strict):
    kind: Literal["sysid_excite"] = "sysid_excite"
    seed: int = Field(0, ge=0)
    robot: RobotParams
    plant: PlantCfg = PlantCfg()
    rate_hz: float = Field(1000.0, **_pos)
    velocity_cutoff_hz: float = Field(60.0, description="the servos' rate estimate: low-passed differences [Hz]", **_pos)
    sensors: SensorsCfg = SensorsCfg()
    sim: ExciteSim = ExciteSim()
    episodes: list[Annotated[Union[BenchEpisode, DropEpisode], Field(discriminator="kind")]] = Field(min_length=1)

    @model_validator(mode="after")
    def _heights(self) -> "ExciteConfig":
        for i, ep in enumerate(self.episodes):
            if isinstance(ep, DropEpisode) and ep.height[0] <= self.robot.L0:
                raise ValueError(f"episodes.{i}.height {ep.height} must start above L0 = {self.robot.L0} m")
            # A chirp is open loop: what it asks for is what goes to the motor. Above u_max it is
            # clipped into a square wave (not the chirp the fit assumes), and on a bench rig it
            # drives the current limit for the whole episode (docs/limits.md).
            u = self.robot.u_max
            for name in ("sea_chirp", "sea_chirp_flight", "sea_chirp_stance", "hip_chirp_flight", "hip_chirp_stance"):
                c = getattr(ep, name, None)
                if c is not None and c.amplitude_A + getattr(ep, "sea_steps_A", 0.0) * (name == "sea_chirp") > u:
                    raise ValueError(f"episodes.{i}.{name}.amplitude_A = {c.amplitude_A:g}: a chirp (with "
                                     f"sea_steps_A) must stay within robot.u_max = {u:g} A")
        return self

    def plant_params(self) -> RobotParams:
        return self.robot.scaled(self.plant.scale)


@dataclass
class ExciteResult:
    columns: tuple[str, ...]
    rows: np.ndarray           # (n, len(columns)), trace.csv layout plus ``held``
    episodes: list[dict]       # per episode: kind, t0, t1, rows, ended (completed|caught: reason)


def chirp(c: Chirp, tau: float, T: float, phase: float) -> float:
    if c.amplitude_A == 0.0:
        return 0.0
    return c.amplitude_A * math.sin(2 * math.pi * (c.f0_hz * tau + (c.f1_hz - c.f0_hz) * tau * tau / (2 * T)) + phase)


class _Rates:
    """Rates from measured positions: first-order low-passed differences (what firmware does)."""

    def __init__(self, dt: float, fc: float, q0: np.ndarray):
        self.a = 1.0 - math.exp(-2 * math.pi * fc * dt)
        self.dt = dt
        self.q = q0.copy()
        self.v = np.zeros_like(q0)

    def update(self, q: np.ndarray) -> np.ndarray:
        self.v += self.a * ((q - self.q) / self.dt - self.v)
        self.q = q.copy()
        return self.v


def _clip(u: float, u_max: float) -> float:
    return min(max(u, -u_max), u_max)


class Profile:
    """One episode's excitation currents from the measurements: the servos, chirps and steps.

    The same object drives the simulation (:func:`run_excitation`) and the robot over the
    serial link (``frankctl.experiments.excite_link``). ``phases`` are the episode's four chirp
    phases; ``rng`` draws the bench's random current steps when they fall due; ``t_td`` is the
    predicted first touch-down of a drop (inf on the bench). ``command`` is called once per
    tick, in order, with ``tau`` the time since the episode started.
    """

    def __init__(self, cfg: "ExciteConfig", spec: "BenchEpisode | DropEpisode", phases: np.ndarray,
                 rng: np.random.Generator, t_td: float):
        model = cfg.robot
        self.spec, self.phases, self.rng, self.t_td = spec, phases, rng, t_td
        self.held = isinstance(spec, BenchEpisode)
        self.dt, self.fc, self.u_max = 1.0 / cfg.rate_hz, cfg.velocity_cutoff_hz, model.u_max
        k, kp_, gam = model.k, model.k_p, model.gamma
        self.ff_flight = (k * (spec.La_set + model.c_main) + kp_ * (spec.La_set + model.c_tension)) / gam
        self.ff_stance = (model.W_h + kp_ * (spec.La_set + model.c_tension)) / gam
        self.step_u, self.next_step = 0.0, 0.0
        self.rates: _Rates | None = None
        self.thd_m = self.Lad_m = 0.0

    def command(self, tau: float, meas: np.ndarray) -> tuple[float, float]:
        """(u_leg, u_hip) [A], clipped to the model's u_max, for the measurement row ``meas``."""
        spec, phases = self.spec, self.phases
        q = np.array([meas[M_TH], meas[M_LA]])
        if self.rates is None:
            self.rates = _Rates(self.dt, self.fc, q)
        thd_m, Lad_m = self.rates.update(q)
        self.thd_m, self.Lad_m = float(thd_m), float(Lad_m)
        contact = meas[M_CONTACT] > 0.5
        T = spec.duration_s
        if self.held:
            if spec.sea_steps_A > 0 and tau >= self.next_step:
                self.step_u = float(self.rng.uniform(-spec.sea_steps_A, spec.sea_steps_A))
                self.next_step = tau + 0.25
            u_leg = (self.ff_flight + spec.sea.kp * (spec.La_set - meas[M_LA]) - spec.sea.kd * Lad_m
                     + chirp(spec.sea_chirp, tau, T, phases[0]) + self.step_u)
            u_hip = 0.0
        elif contact:
            u_leg = (self.ff_stance + spec.sea.kp * (spec.La_set - meas[M_LA]) - spec.sea.kd * Lad_m
                     + chirp(spec.sea_chirp_stance, tau, T, phases[1]))
            u_hip = (-spec.hip.kp * meas[M_TH] - spec.hip.kd * thd_m
                     + chirp(spec.hip_chirp_stance, tau, T, phases[2]))
        else:
            u_leg = (self.ff_flight + spec.sea.kp * (spec.La_set - meas[M_LA]) - spec.sea.kd * Lad_m
                     + chirp(spec.sea_chirp_flight, tau, T, phases[3]))
            u_hip = -spec.hip.kp * meas[M_TH] - spec.hip.kd * thd_m
            if tau < self.t_td - spec.hip_quiet_s:
                # the leg must be back near vertical before the foot lands
                u_hip += chirp(spec.hip_chirp_flight, tau, T, phases[2])
        return _clip(float(u_leg), self.u_max), _clip(float(u_hip), self.u_max)


def episode_rngs(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """(episode draws: chirp phases, drop heights, bench steps; sensor noise), as the simulation uses them."""
    a, b = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    return a, b


def run_excitation(cfg: ExciteConfig) -> ExciteResult:
    """Simulate every episode of the experiment; returns the log rows (no I/O)."""
    model = cfg.robot                       # what the excitation servos believe
    p_plant = cfg.plant_params().to_array()  # the simulated robot
    dt = 1.0 / cfg.rate_hz
    sc = sensor_array(cfg)  # only reads cfg.sensors: the simulator's own layout
    sg = np.zeros(pl.SG_LEN)
    sg[pl.SG_DT], sg[pl.SG_SUBSTEPS] = dt, cfg.sim.substeps
    sg[pl.SG_Y_MIN], sg[pl.SG_TH_MAX] = cfg.sim.y_min, math.radians(cfg.sim.theta_max_deg)
    sg[pl.SG_STANCE_MAX] = sg[pl.SG_FLIGHT_MAX] = 1e9
    sg[pl.SG_GROUND_MU] = model.ground_mu
    rng_ep, rng_noise = episode_rngs(cfg.seed)

    blocks: list[np.ndarray] = []
    episodes: list[dict] = []
    t0 = 0.0
    index = 0
    for spec in cfg.episodes:
        for _ in range(spec.repeat):
            n = int(round(spec.duration_s * cfg.rate_hz))
            rows = np.full((n, len(EXCITE_COLUMNS)), np.nan)
            noise = rng_noise.standard_normal((n, pl.N_CH))
            phases = rng_ep.uniform(0, 2 * math.pi, 4)
            ps = np.zeros(pl.PS_LEN)
            ring = np.zeros((pl.RING, pl.N_CH))
            hs = np.full(pl.HS_LEN, np.nan)
            meas = np.zeros(M_LEN)
            ps[pl.PS_T] = t0
            ps[pl.PS_PHASE] = FLIGHT
            held = isinstance(spec, BenchEpisode)
            Xf = np.zeros(8)
            Xf[3] = spec.La_set
            if held:
                Xf[1] = model.L0 + 0.3  # in the fixture, well clear of the ground
                t_td = math.inf
            else:
                h = float(rng_ep.uniform(*spec.height))
                Xf[1] = h
                t_td = math.sqrt(2 * (h - model.L0) / model.g)
            ps[pl.PS_XF:pl.PS_XF + 8] = Xf
            ps[pl.PS_PHASE_T0] = t0
            prof = Profile(cfg, spec, phases, rng_ep, t_td)
            ended = "completed"
            written = 0
            for i in range(n):
                tau = i * dt
                pl.sample_sensors(ps, sc, ring, noise[i], p_plant, meas)
                u_leg, u_hip = prof.command(tau, meas)
                truth = pl.true_outputs(ps, p_plant)
                r = rows[i]
                r[_COL["t"]], r[_COL["step"]], r[_COL["phase"]] = ps[pl.PS_T], index, ps[pl.PS_PHASE]
                for name, v in zip(_TRUTH, truth):
                    r[_COL[name]] = v
                r[_COL["u_leg"]], r[_COL["u_hip"]] = u_leg, u_hip
                grf_t, grf_n = 0.0, 0.0
                if int(ps[pl.PS_PHASE]) == STANCE:
                    grf_t, grf_n = stance_grf(ps[pl.PS_XS:pl.PS_XS + 6], u_leg, u_hip, p_plant)
                r[_COL["grf_n"]], r[_COL["grf_t"]] = grf_n, grf_t
                r[_COL["m_theta"]], r[_COL["m_L"]], r[_COL["m_La"]] = meas[M_TH], meas[M_L], meas[M_LA]
                r[_COL["m_x"]], r[_COL["m_y"]], r[_COL["m_contact"]] = meas[M_X], meas[M_Y], meas[M_CONTACT]
                r[_COL["held"]] = 1.0 if held else 0.0
                written = i + 1
                if held:
                    X = ps[pl.PS_XF:pl.PS_XF + 8].copy()
                    for _ in range(cfg.sim.substeps):
                        X = rk4_step(FLIGHT, X, u_leg, 0.0, dt / cfg.sim.substeps, p_plant)
                    X[0], X[1], X[4], X[5] = Xf[0], Xf[1], 0.0, 0.0  # the fixture holds the body
                    ps[pl.PS_XF:pl.PS_XF + 8] = X
                    ps[pl.PS_T] += dt
                else:
                    pl.integrate_tick(ps, u_leg, u_hip, sg, p_plant, hs)
                    th_now, _, _, _, y_now, *_ = pl.true_outputs(ps, p_plant)
                    if y_now < cfg.sim.y_min or abs(th_now) > sg[pl.SG_TH_MAX]:
                        ended = "caught: " + ("hip too low" if y_now < cfg.sim.y_min else "leg angle out of range")
                        break
            blocks.append(rows[:written])
            episodes.append({"episode": index, "kind": spec.kind, "t0": t0, "t1": t0 + written * dt,
                             "rows": written, "ended": ended})
            t0 += written * dt + cfg.sim.gap_s
            index += 1
    return ExciteResult(EXCITE_COLUMNS, np.vstack(blocks), episodes)

