"""The experiment config's schema: every section as a pydantic model, with its limits and the
cross-field rules (each raised as a KeyedError that names its dotted key). Reading a file,
``--set`` overrides and the messages users see are frankctl.config.load's.
"""
from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from frankctl.params import RobotParams, no_bool_for_number, range_problem
from frankctl.terrain import TerrainCfg
from frankctl.userfiles import shorten


class StrictModel(BaseModel):
    """Base of every config section: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    _no_bool = field_validator("*", mode="before")(classmethod(no_bool_for_number))


# Limits on what one run may ask for (docs/limits.md); the messages name the rule.
MAX_HOPS = 100_000          # commands.hops, and the default "every command once"
MAX_COMMANDS = 10_000       # entries of commands.h_apex / step_length / ground.heights
MAX_RATE_HZ = 20_000.0      # controller.rate_hz
MAX_SPEED_M_S = 5.0         # |commands.xdot| [m/s]
MAX_LENGTH_M = 10.0         # |apex, step length, initial apex, ground heights| [m]

_pos = dict(gt=0, allow_inf_nan=False)
_nonneg = dict(ge=0, allow_inf_nan=False)
_fin = dict(allow_inf_nan=False)


class PFLPoles(StrictModel):
    """Closed-loop poles of the leg-length error: a pair (omega_n, zeta) and two reals -p3, -p4."""

    omega_n: float = Field(40.0, description="dominant pole pair natural frequency [rad/s]", **_pos)
    zeta: float = Field(1.0, description="dominant pole pair damping ratio [-]", **_pos)
    p3: float = Field(100.0, description="fast real pole [1/s]", **_pos)
    p4: float = Field(100.0, description="fast real pole [1/s]", **_pos)


class BaselineCfg(StrictModel):
    """Fig. 2 baseline: a fixed SEA thrust profile whose amplitude A is set step to step.

    ``law: pi_ff`` (default): A = A0 + K_h*(h_cmd - h0) + PI on the apex error; its defaults are
    the best of a grid search on configs/apex_height_baseline.yaml (docs/model.md), so that the
    comparison with PFL is against a tuned baseline, not a strawman.
    ``law: pid``: the paper's "simplistic PID" on the step-to-step apex error (feedback only,
    K_h and h0 unused): A = A0 + Kp*e + Ki*sum(e) + Kd*(e - e_prev), e = h_cmd - h_apex of the
    last hop and e_prev that of the hop before.
    """

    law: Literal["pi_ff", "pid"] = Field("pi_ff", description="amplitude law: PI + feed-forward, or PID")

    A0: float = Field(2.0, description="thrust current at the reference apex h0 [A]", **_fin)
    h0: float = Field(0.63, description="reference apex height for A0 [m]", **_fin)
    K_h: float = Field(150.0, description="feed-forward from the commanded apex [A/m]", **_fin)
    Kp: float = Field(30.0, description="proportional gain on the last apex error [A/m]", **_fin)
    Ki: float = Field(5.0, description="integral gain on the summed apex errors [A/m per hop]", **_fin)
    Kd: float = Field(0.0, description="pid: derivative gain on the hop-to-hop error change [A/m]", **_fin)

    @model_validator(mode="after")
    def _kd_needs_pid(self) -> "BaselineCfg":
        if self.Kd != 0.0 and self.law != "pid":
            raise KeyedError("controller.baseline.Kd", self.Kd, "a D term needs controller.baseline.law: pid")
        return self


class ControllerCfg(StrictModel):
    kind: Literal["pfl", "baseline"] = Field("pfl", description="4th-order PFL, or the paper's Fig. 2 baseline")
    baseline: BaselineCfg = BaselineCfg()
    variant: Literal["full", "reduced", "reduced_printed"] = Field(
        "full", description="PFL terms: 'full' (the 2D model of Sec. III); 'reduced' (theta terms dropped, "
        "Sec. IV, with the boom's M_h, W_h: frankctl's); 'reduced_printed' (Sec. IV as printed: m_s and m_s*g)")
    rate_hz: float = Field(1000.0, description="controller rate [Hz]", le=MAX_RATE_HZ, **_pos)
    poles: PFLPoles = PFLPoles()
    feedforward: bool = Field(True, description="add L_ref'''' to v_L")
    t_blend_s: float = Field(0.1, description="reference start blend duration [s] (0 = none)", **_nonneg)
    feedback_ramp_s: float = Field(
        0.06, description="stance error feedback ramps in over this time after touch-down [s], while the "
        "foot settles on a compliant ground (0 = full feedback at once, the paper)", ge=0, le=0.2)
    hip_kp: float = Field(20.5, description="flight hip servo gain [A/rad]", **_nonneg)
    hip_kd: float = Field(0.9, description="flight hip servo damping [A s/rad]", **_nonneg)
    sea_kp: float = Field(148.0, description="flight SEA reset gain [A/m]", **_nonneg)
    sea_kd: float = Field(9.6, description="flight SEA reset damping [A s/m]", **_nonneg)
    La_flight: float = Field(0.02, description="SEA flight set-point [m]; above -c_main so stance can also retract", **_fin)


class TouchdownCfg(StrictModel):
    """How the touch-down angle theta_TD is chosen in flight.

    ``model`` (frankctl, apex-height runs): the angle whose planned stance ends at the commanded
    apex speed, one step ahead, predicted with the planner's own flight and stance model; eq. 6
    seeds its search. ``raibert``: the paper's eq. 6, theta_TD = theta0 + K*(xdot_r - xdot_hip).
    Default: ``model`` for apex-height runs, ``raibert`` for step-length runs (whose planner
    picks the apex speed itself, paper Sec. V).
    """

    kind: Literal["model", "raibert"] | None = Field(None, description="touch-down law; default by experiment kind")
    theta0_deg: float = Field(-4.2, description="raibert: eq. 6's neutral touch-down angle theta0 [deg]", **_fin)
    K: float = Field(0.3, description="[rad per m/s]", **_fin)
    xdot_r: float = Field(0.42, description="forward speed reference [m/s]", **_fin)
    theta_min_deg: float = Field(-25.0, description="touch-down angles are clipped to at least this [deg]", **_fin)
    theta_max_deg: float = Field(25.0, description="touch-down angles are clipped to at most this [deg]", **_fin)


class PlannerCfg(StrictModel):
    energy: Literal["model_exact", "symmetry", "paper_eq7", "paper_eq7_plus"] = Field(
        "model_exact", description="take-off targeting: 'model_exact' (frankctl's); 'symmetry' (frankctl's "
        "derivation: eq. 7's assumptions in the exact take-off kinematics with the boom, not the printed "
        "formula); 'paper_eq7' (the paper's L'_TO formula with eq. 7, as printed); 'paper_eq7_plus' (the "
        "printed formula with its thetad term's sign flipped, the text's 'slightly higher' L'_TO: frankctl's "
        "reading)")
    replan_at_touchdown: bool = Field(True, description="re-plan from the measured touch-down state")
    replan_settled_s: float = Field(
        0.0, description="apex-height runs: re-solve the thrust this long after touch-down with the foot "
        "height measured then [s] (frankctl's, for a compliant ground: the foot sinks and rebounds through "
        "the touch-down, so the height read at the contact is not where the foot leaves; 0 = off, the paper)",
        ge=0, le=0.1)
    replan_delay_ticks: int = Field(
        0, description="planning latency: controller ticks after touch-down before the re-plan applies "
        "(the flight's plan runs until then; 0 = at once)", ge=0, le=1000)
    La_speed: float | None = Field(None, description="actuator speed of the profile [m/s]; default robot.La_speed_max", gt=0)
    La_accel: float = Field(20.0, description="actuator acceleration rounding the profile's corners [m/s^2]", gt=0)
    horizon: Literal[1, 2, 3] = Field(1, description="foothold runs: 1 takes the level-set point whose apex speed "
                                      "is nearest touchdown.xdot_r (the paper's rule); 2, 3 the one from which the "
                                      "next 1, 2 steps stay reachable (frankctl's look-ahead, planning/lookahead.py)")
    terrain: Literal["sighted", "blind"] = Field(
        "sighted", description="foothold runs: sighted plans each flight down to the target's ground height; "
        "blind assumes the ground it stands on (the paper's planner)")


class AdaptationCfg(StrictModel):
    """Learning the model error hop by hop (docs/robustness.md).

    The planners aim at corrected targets: the apex height (or step length) and the apex speed
    handed to the planner differ from the command by what the past hops showed the model gets
    wrong. ``integral``: each hop adds gain * (command - achieved) to the correction.
    ``rls``: recursive least squares, with forgetting, of the achieved value as an affine
    function of the planner's target; the target is then the one that map sends to the command.
    ``none``: the planner aims at the command itself (the paper).
    """

    kind: Literal["none", "integral", "rls"] = Field("none", description="how the correction is learnt")
    gain: float = Field(0.6, description="integral: share of the last error added each hop [-]", gt=0, le=1.5)
    forgetting: float = Field(0.9, description="rls: forgetting factor per hop [-]", gt=0, le=1)
    max_correction_pct: float = Field(30.0, description="corrections are clipped to this share of the command's "
                                      "clearance (apex) or value (speed, step length) [%]", gt=0, le=100)
    speed: bool = Field(True, description="also correct the apex-speed target (apex-height runs)")
    touchdown_speed: bool = Field(
        False, description="frankctl's, apex-height and step-length runs with rls (no effect elsewhere): fit the "
        "apex height (the step length) as affine in the target and in the leg's speed at the touch-down the plan "
        "is made at, so a hop's target answers its own landing (on a compliant ground the apex and step misses "
        "follow that speed, docs/mujoco.md); false = the target alone")


class CommandsCfg(StrictModel):
    """Per-hop commands: apex heights (apex_height runs) or step lengths (step_length runs).

    Command k applies to hops k*hold_hops ... (k+1)*hold_hops - 1; the list repeats.
    """

    h_apex: list[float] | None = Field(None, description="apex height commands [m] (hip, world y)", min_length=1,
                                       max_length=MAX_COMMANDS)
    step_length: list[float] | None = Field(None, description="step length commands [m] (foot to foot)",
                                            min_length=1, max_length=MAX_COMMANDS)
    xdot: list[float] | None = Field(None, description="apex forward-speed commands [m/s] per hop, held and "
                                     "cycled like the others; default touchdown.xdot_r", min_length=1,
                                     max_length=MAX_COMMANDS)
    footholds: list[float] | None = Field(None, description="foothold runs: target foot x [m] of footholds 1, 2, ...; "
                                          "default the centre of every stone (experiments/foothold.py)",
                                          min_length=1, max_length=MAX_COMMANDS)
    foothold_step: float | None = Field(None, description="foothold runs without footholds: the nominal step [m] "
                                        "of the rule that picks stones (the sequence nearest it within "
                                        "foothold_step_range, terrain.pick_stones); none: every stone", gt=0,
                                        le=MAX_LENGTH_M, allow_inf_nan=False)
    foothold_step_range: tuple[float, float] = Field(
        (0.15, 0.30), description="foothold runs with foothold_step: the steps the rule keeps to where the stones "
        "allow [m] (min, max)")
    hold_hops: int = Field(1, description="hops each command is held for [hops]", gt=0, le=MAX_HOPS)
    hops: int | None = Field(None, description="number of hops; default: every command once [hops]", gt=0, le=MAX_HOPS)

    @field_validator("h_apex", "step_length", "xdot", "footholds")
    @classmethod
    def _finite(cls, v: list[float] | None, info) -> list[float] | None:
        limit, unit = (MAX_SPEED_M_S, "m/s") if info.field_name == "xdot" else (MAX_LENGTH_M, "m")
        for i, h in enumerate(v or []):
            if not math.isfinite(h):
                raise ValueError(f"item {i} = {h} must be finite")
            if abs(h) > limit:
                raise ValueError(f"item {i} = {h:g} must be within +-{limit:g} {unit}")
        return v

    @model_validator(mode="after")
    def _step_range(self) -> "CommandsCfg":
        lo, hi = self.foothold_step_range
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi <= MAX_LENGTH_M):
            raise KeyedError("commands.foothold_step_range", [lo, hi], f"must be 0 < min < max <= {MAX_LENGTH_M:g} m")
        return self

    @model_validator(mode="after")
    def _hop_limit(self) -> "CommandsCfg":
        n = self.hops or len(self.h_apex or self.step_length or []) * self.hold_hops
        if n > MAX_HOPS:
            raise KeyedError("commands.hold_hops", self.hold_hops,
                              f"every command once makes {n} hops; at most {MAX_HOPS} hops per run")
        return self


class InitialCfg(StrictModel):
    y_apex: float = Field(0.62, description="initial apex height [m]", le=MAX_LENGTH_M, **_fin)
    xdot: float = Field(0.42, description="initial forward speed [m/s]", ge=-10, le=10, **_fin)


# sensors.contact_debounce_ticks by default (docs/model.md, Sensing: chosen by measurement)
CONTACT_DEBOUNCE_TICKS = 0


class SensorChannel(StrictModel):
    noise_std: float = Field(0.0, description="white noise std [m or rad]", **_nonneg)
    resolution: float = Field(0.0, description="quantisation step [m or rad] (0 = none)", **_nonneg)
    delay_ticks: int = Field(0, description="delay in controller ticks", ge=0, le=31)


class SensorsCfg(StrictModel):
    theta: SensorChannel = SensorChannel()
    L: SensorChannel = SensorChannel()
    La: SensorChannel = SensorChannel()
    x: SensorChannel = SensorChannel()
    y: SensorChannel = SensorChannel()
    contact_delay_ticks: int = Field(0, description="contact switch read this many controller ticks late",
                                     ge=0, le=31)
    contact_debounce_ticks: int = Field(
        CONTACT_DEBOUNCE_TICKS, ge=0, le=31,
        description="the reported contact flag changes once the switch has read the other state on "
                    "this many + 1 consecutive ticks (0 = no debounce; docs/model.md)")

    @model_validator(mode="after")
    def _contact_fits_the_ring(self) -> "SensorsCfg":
        # the simulated switch keeps the last 32 samples (sim.plant.RING)
        if self.contact_delay_ticks + self.contact_debounce_ticks > 31:
            raise KeyedError("sensors.contact_debounce_ticks", self.contact_debounce_ticks,
                              f"contact_delay_ticks + contact_debounce_ticks must be at most 31 "
                              f"(contact_delay_ticks = {self.contact_delay_ticks})")
        return self


# Bound per channel: far above any encoder noise [m, rad] or model error [m/s^2, rad/s^2], and
# low enough that the Kalman-gain closed form stays in floating point.
MAX_EST_VALUE = 1e4


class AccelStd(StrictModel):
    """Std of the model's acceleration error per channel [rad/s^2 for theta, m/s^2 for the rest];
    defaults: a 10 % error in k or gamma at full spring force."""

    theta: float = Field(2.0, description="kalman: std of the model\'s theta acceleration error [rad/s^2]", le=MAX_EST_VALUE, **_nonneg)
    L: float = Field(3.0, description="kalman: std of the model\'s L acceleration error [m/s^2]", le=MAX_EST_VALUE, **_nonneg)
    La: float = Field(10.0, description="kalman: std of the model\'s La acceleration error [m/s^2]", le=MAX_EST_VALUE, **_nonneg)
    x: float = Field(1.0, description="kalman: std of the model\'s x acceleration error [m/s^2]", le=MAX_EST_VALUE, **_nonneg)
    y: float = Field(1.0, description="kalman: std of the model\'s y acceleration error [m/s^2]", le=MAX_EST_VALUE, **_nonneg)


# The estimator's noise model by default: FRANK's encoder figures (the sensors of
# configs/apex_height_realistic.yaml: white noise, quantisation step^2/12 added), fixed, so that
# a run's Kalman gains never follow the noise its simulated plant draws (docs/model.md).
DATASHEET_MEAS_STD = {"theta": 2.0e-4, "L": 5.0e-5, "La": 5.0e-5, "x": 3.0e-4, "y": 3.0e-4}


class MeasStd(StrictModel):
    """The estimator's measurement noise std per channel [rad for theta, m for the rest].

    Default: FRANK's encoder figures (DATASHEET_MEAS_STD), whatever the simulated sensors draw.
    ``null`` takes the channel's simulated sensor noise and quantisation (sensors.*): an
    estimator told the plant's true noise, for studies of a perfectly characterised sensor."""

    theta: float | None = Field(DATASHEET_MEAS_STD["theta"], description="kalman: theta measurement noise std the estimator assumes [rad]", le=MAX_EST_VALUE, **_nonneg)
    L: float | None = Field(DATASHEET_MEAS_STD["L"], description="kalman: L measurement noise std the estimator assumes [m]", le=MAX_EST_VALUE, **_nonneg)
    La: float | None = Field(DATASHEET_MEAS_STD["La"], description="kalman: La measurement noise std the estimator assumes [m]", le=MAX_EST_VALUE, **_nonneg)
    x: float | None = Field(DATASHEET_MEAS_STD["x"], description="kalman: x measurement noise std the estimator assumes [m]", le=MAX_EST_VALUE, **_nonneg)
    y: float | None = Field(DATASHEET_MEAS_STD["y"], description="kalman: y measurement noise std the estimator assumes [m]", le=MAX_EST_VALUE, **_nonneg)


class EstimatorCfg(StrictModel):
    """Correction after the model prediction (frankctl/estimation.py).

    ``kalman`` (default): per channel the steady-state Kalman gain of a position measurement
    with the estimator's own noise model ``meas_std`` (FRANK's encoder figures unless set; never
    the simulated sensors' draw) against the model's acceleration error ``accel_std``. ``alpha_beta``: the same
    update with the gains ``alpha``, ``beta`` set by hand on every channel.
    """

    kind: Literal["kalman", "alpha_beta"] = Field("kalman", description="how the correction gains are chosen")
    alpha: float = Field(1.0, description="alpha_beta: position correction gain in (0, 1] [-]", gt=0, le=1)
    beta: float = Field(1.0, description="alpha_beta: velocity correction gain in (0, 2) [-]", gt=0, lt=2)
    accel_std: AccelStd = Field(AccelStd(), description="kalman: std of the model's acceleration error")
    meas_std: MeasStd = Field(MeasStd(), description="kalman: measurement noise std; default FRANK's encoder "
                              "figures, null per channel = the simulated sensor's")
    touchdown_rate: float = Field(
        0.5, description="a touch-down is accepted once the leg compresses at this share of the hip's closing "
        "speed (the foot has stopped; on compliant ground that takes milliseconds; 0 = at the first contact) [-]",
        ge=0, le=1)
    touchdown_max_ticks: int = Field(5, description="... or after this many ticks of contact", ge=1, le=50)
    takeoff_tol_m: float = Field(
        0.002, description="a contact loss with the leg more than this below its stop is a foot bounce, "
        "not a take-off [m]", ge=0, le=0.1)

    @model_validator(mode="after")
    def _gains_need_alpha_beta(self) -> "EstimatorCfg":
        hand = {"alpha", "beta"} & self.model_fields_set
        if self.kind == "kalman" and hand:
            name = sorted(hand)[0]
            raise KeyedError(f"estimator.{name}", getattr(self, name),
                              "hand-set gains need estimator.kind: alpha_beta (kalman computes its own)")
        return self


class GroundCfg(StrictModel):
    kind: Literal["flat", "steps", "random"] = Field("flat", description="ground height per hop: flat, the list ground.heights, or random (ground.std, ground.max_abs); the controller is not told")
    heights: list[Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)]] = Field(
        default_factory=list, description="steps: per-foothold heights [m], cycled", max_length=MAX_COMMANDS)
    std: float = Field(0.0, description="random: height std [m]", le=1, **_nonneg)
    max_abs: float = Field(0.02, description="random: heights clipped to +-max_abs [m]", le=1, **_nonneg)
    # The foot-ground contact of a compliant ground (the MuJoCo plant's, docs/mujoco.md; frankctl's
    # own with ground.contact: compliant, docs/model.md): a spring-damper along the normal with
    # Coulomb friction robot.ground_mu. frankctl's rigid ground pins the foot (an impact map).
    contact: Literal["rigid", "compliant"] = Field(
        "rigid", description="frankctl plant's ground: rigid (foot pinned in stance, impact maps; the "
        "paper's) or compliant (foot free on a spring-damper with Coulomb friction and slip, "
        "ground.stiffness_N_per_m, ground.damping_Ns_per_m, robot.ground_mu; docs/model.md)")
    stiffness_N_per_m: float = Field(5.0e4, description="compliant ground (mujoco plant, or ground.contact: "
                                     "compliant): contact stiffness [N/m]", ge=1e3, le=1e8, allow_inf_nan=False)
    damping_Ns_per_m: float = Field(200.0, description="compliant ground (mujoco plant, or ground.contact: "
                                    "compliant): contact damping [N s/m]", ge=0, le=1e6, allow_inf_nan=False)

    @model_validator(mode="after")
    def _steps_need_heights(self) -> "GroundCfg":
        if self.kind == "steps" and not self.heights:
            raise ValueError("kind 'steps' needs a non-empty 'heights' list")
        return self


class PlantCfg(StrictModel):
    """The simulated plant: its engine, and its parameters as factors on the controller's
    (model mismatch)."""

    engine: Literal["frankctl", "mujoco"] = Field(
        "frankctl", description="plant engine: frankctl's own equations (the controller's model, "
        "foot pinned or, with ground.contact: compliant, free on a soft ground; boom reduced to M_h, W_h) or MuJoCo (boom as a rod on yaw and pitch hinges, "
        "soft contact, dry friction; pip install -e .[mujoco]; docs/mujoco.md)")
    mujoco_timestep_s: float = Field(2e-4, description="mujoco plant: integration step [s] (divides the "
                                     "control period)", ge=1e-5, le=1e-3, allow_inf_nan=False)
    current_bandwidth_hz: float | None = Field(
        None, description="mujoco plant: first-order current loop bandwidth [Hz] (null: the current "
        "follows its setpoint at once)", ge=1.0, le=1e5, allow_inf_nan=False)
    scale: dict[str, float] = Field(default_factory=dict, description="factors on robot parameters for the plant only (the controller keeps robot.*): a robot that differs from its model, e.g. {k: 1.1} [-]")

    @field_validator("scale")
    @classmethod
    def _known(cls, v: dict[str, float]) -> dict[str, float]:
        numeric = {n for n, f in RobotParams.model_fields.items() if f.annotation in (float, float | None)}
        for name, f in v.items():
            if name not in numeric:
                raise ValueError(f"'{name}' is not a numeric robot parameter")
            if not (math.isfinite(f) and f > 0):
                raise ValueError(f"factor for '{name}' must be a positive number, got {f}")
        return v


# The plant-stepping keys a simulated run and an excitation run share (``sim:`` of either
# config); each states its own default and meaning, the rules live here once.
Substeps = Annotated[int, Field(ge=1, le=100)]
HipMin_m = Annotated[float, Field(**_fin)]
ThetaMax_deg = Annotated[float, Field(**_pos)]


class SimCfg(StrictModel):
    substeps: Substeps = Field(2, description="plant RK4 steps per control tick [-]")
    y_min: HipMin_m = Field(0.3, description="fall: hip below this [m] (on a terrain: above the last foothold)")
    theta_max_deg: ThetaMax_deg = Field(45.0, description="fall: |theta| above this [deg]")
    stance_max_s: float = Field(1.0, description="fall: a stance longer than this [s]", le=3600, **_pos)
    flight_max_s: float = Field(3.0, description="fall: a flight longer than this [s]", le=3600, **_pos)


class LinkCfg(StrictModel):
    """The serial link of `run-hardware` (a lab's port profile; simulation ignores it).
    Command-line options override each value; the run records what it used."""

    port: str | None = Field(None, description="pyserial URL: /dev/ttyACM0, a pty path, socket://127.0.0.1:PORT")
    baud: int = Field(921_600, description="UART baud rate (ignored by USB CDC, ptys and sockets) [bit/s]", gt=0, le=20_000_000)
    timeout_s: float = Field(2.0, description="how long to wait for the device's IDENT at connect [s]",
                             gt=0, le=600, allow_inf_nan=False)
    device_id: str | None = Field(None, description="expected device id, e.g. 0x4B4E5246; another device is refused")
    min_firmware: str | None = Field(None, description="oldest accepted firmware, MAJOR.MINOR.PATCH")

    def with_port(self, port: str) -> "LinkCfg":
        """This link at ``port`` (a test's emulator, a notebook's device)."""
        return self.model_copy(update={"port": port})

    @field_validator("device_id", mode="before")
    @classmethod
    def _hex_id(cls, v: Any) -> str | None:
        # YAML reads 0x4B4E5246 as an integer; keep one spelling (hex) whatever was written
        if v is None:
            return None
        try:
            n = v if isinstance(v, int) and not isinstance(v, bool) else int(str(v), 0)
        except ValueError:
            raise ValueError("must be an integer such as 0x4B4E5246") from None
        if not 0 <= n < 2 ** 32:
            raise ValueError("must fit in 32 bits (0 .. 0xFFFFFFFF)")
        return f"0x{n:08X}"

    @field_validator("min_firmware", mode="before")
    @classmethod
    def _version(cls, v: Any) -> str | None:
        v = None if v is None else str(v)  # YAML reads 1.2 as a number
        if v is not None and not re.fullmatch(r"\d{1,3}\.\d{1,3}\.\d{1,3}", str(v)):
            raise ValueError("must be MAJOR.MINOR.PATCH, e.g. 1.2.0")
        return v

    @property
    def device_id_int(self) -> int | None:
        return None if self.device_id is None else int(str(self.device_id), 0)

    @property
    def min_firmware_tuple(self) -> tuple[int, int, int] | None:
        return None if self.min_firmware is None else tuple(int(x) for x in self.min_firmware.split("."))


class ExperimentConfig(StrictModel):
    """One experiment, validated: the robot, its commands, controller, planner, estimator,
    plant and link, each a section (``frankctl config keys`` lists every key). Read one with
    frankctl.config.load.load_experiment; ``plant_params()`` is the robot the plant simulates."""

    kind: Literal["apex_height", "step_length", "foothold"] = Field("apex_height", description="the experiment: regulate apex height (Fig. 5), step length (Fig. 7), or footholds on a terrain (docs/terrain.md)")
    seed: int = Field(0, description="random seed: sensor noise, random ground, the estimator's start [-]", ge=0)
    robot: RobotParams
    plant: PlantCfg = PlantCfg()
    controller: ControllerCfg = ControllerCfg()
    touchdown: TouchdownCfg = TouchdownCfg()
    planner: PlannerCfg = PlannerCfg()
    commands: CommandsCfg
    initial: InitialCfg = InitialCfg()
    adaptation: AdaptationCfg = AdaptationCfg()
    sensors: SensorsCfg = SensorsCfg()
    estimator: EstimatorCfg = EstimatorCfg()
    ground: GroundCfg = GroundCfg()
    terrain: TerrainCfg | None = Field(None, description="the ground as data (frankctl/terrain.py), inline or "
                                       "a file name relative to the config; none: ground.*")
    sim: SimCfg = SimCfg()
    link: LinkCfg = LinkCfg()

    @model_validator(mode="after")
    def _physical(self) -> "ExperimentConfig":
        L0 = self.robot.L0
        if self.kind == "apex_height" and not self.commands.h_apex:
            raise KeyedError("commands.h_apex", None, "an apex_height experiment needs apex commands")
        if self.kind == "step_length" and not self.commands.step_length:
            raise KeyedError("commands.step_length", None, "a step_length experiment needs step-length commands")
        for i, h in enumerate(self.commands.h_apex or []):
            if h <= L0:
                raise KeyedError(f"commands.h_apex.{i}", h, f"apex command must be above L0 = {L0} m")
        for i, s in enumerate(self.commands.step_length or []):
            if s <= 0:
                raise KeyedError(f"commands.step_length.{i}", s, "step length must be positive (forward hopping)")
        if self.planner.replan_delay_ticks and not self.planner.replan_at_touchdown:
            raise KeyedError("planner.replan_delay_ticks", self.planner.replan_delay_ticks,
                              "a re-planning delay needs planner.replan_at_touchdown: true")
        for name, f in self.plant.scale.items():
            scaled = f * (self.robot.d_l_value if name == "d_l" else getattr(self.robot, name))
            problem = range_problem(name, scaled)
            if problem:
                raise KeyedError(f"plant.scale.{name}", f, f"makes the plant's {name} {scaled:g}: {problem}")
        if self.initial.y_apex <= L0:
            raise KeyedError("initial.y_apex", self.initial.y_apex, f"must be above L0 = {L0} m")
        if self.touchdown.kind == "model" and self.kind != "apex_height":
            raise KeyedError("touchdown.kind", "model", "the model-based law is for apex_height runs; "
                              "the step-length planner chooses the apex speed itself (use raibert)")
        if self.touchdown.kind == "model" and self.controller.kind == "baseline":
            raise KeyedError("touchdown.kind", "model", "the model-based law needs the PFL planner (use raibert)")
        if self.adaptation.kind != "none" and self.controller.kind == "baseline":
            raise KeyedError("adaptation.kind", self.adaptation.kind,
                              "the baseline has its own integral action; adaptation is for the PFL planners")
        if self.kind == "foothold" and self.terrain is None:
            raise KeyedError("terrain", None, "a foothold experiment needs a terrain: section")
        if self.kind == "foothold" and self.controller.kind != "pfl":
            raise KeyedError("controller.kind", self.controller.kind, "the foothold task plans with PFL (use pfl)")
        if self.terrain is not None:
            if self.ground.kind != "flat":
                raise KeyedError("ground.kind", self.ground.kind, "a terrain: section is the ground; "
                                  "ground.kind must stay flat")
            if self.plant.engine != "frankctl":
                raise KeyedError("plant.engine", self.plant.engine, "terrain: is simulated by the frankctl plant only")
            self.terrain.segments(L0, self.seed)  # a generated course that breaks a limit fails here
        if self.ground.contact == "compliant":
            if self.plant.engine != "frankctl":
                raise KeyedError("ground.contact", "compliant", "is frankctl's own plant's option (plant.engine: "
                                  "frankctl); the MuJoCo plant's ground is compliant already")
            if self.terrain is not None:
                raise KeyedError("ground.contact", "compliant", "a terrain: section is simulated on the rigid "
                                  "ground only")
            if self.plant_params().boom_model != "effective":
                raise KeyedError("ground.contact", "compliant", "the compliant plant has the effective boom "
                                  "only (robot.boom_model: effective)")
        if self.kind == "step_length" and self.commands.xdot:
            raise KeyedError("commands.xdot", self.commands.xdot,
                              "speed commands are for apex_height runs (step_length uses touchdown.xdot_r)")
        from frankctl.limits import problem  # the bounds on what reaches the currents, one table

        broken = problem(self)
        if broken:
            raise KeyedError(*broken)
        return self

    @property
    def touchdown_law(self) -> str:
        """The touch-down law in force: touchdown.kind, or the default for this kind of run."""
        if self.touchdown.kind:
            return self.touchdown.kind
        return "model" if self.kind == "apex_height" and self.controller.kind == "pfl" else "raibert"

    def xdot_cmd(self, hop: int) -> float:
        """Commanded apex forward speed after stance ``hop`` [m/s]."""
        return self._command(self.commands.xdot, hop) if self.commands.xdot else self.touchdown.xdot_r

    @property
    def _command_list(self) -> list[float]:
        c = self.commands
        return (c.step_length if self.kind == "step_length" else c.h_apex) or []

    @property
    def n_hops(self) -> int:
        if self.kind == "foothold" and not self.commands.hops:
            from frankctl.terrain import foothold_targets

            # the release's landing, then one hop per foothold
            return len(foothold_targets(self)) + 1
        return self.commands.hops or len(self._command_list) * self.commands.hold_hops

    def _command(self, values: list[float] | None, hop: int) -> float:
        if not values:
            return math.nan
        return values[(hop // self.commands.hold_hops) % len(values)]

    def h_cmd(self, hop: int) -> float:
        """Commanded apex after stance ``hop`` [m]; NaN in step-length runs."""
        return self._command(self.commands.h_apex if self.kind == "apex_height" else None, hop)

    def step_length_cmd(self, hop: int) -> float:
        """Commanded step length ending at foothold ``hop`` [m]; NaN in apex-height runs."""
        return self._command(self.commands.step_length if self.kind == "step_length" else None, hop)

    def plant_params(self) -> RobotParams:
        return self.robot.scaled(self.plant.scale)


class KeyedError(ValueError):
    """A cross-field rule that knows which dotted key it is about."""

    def __init__(self, key: str, value: Any, rule: str):
        self.key, self.value, self.rule = key, value, rule
        super().__init__(f"{key} = {shorten(value)}: {rule}")
