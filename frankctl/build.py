"""Config -> the flat arrays of the compiled controller and simulator, and the simulated robot.

Below both the experiments and the robots (simulator, emulator, hardware host, sysid): what a
config needs to become compiled arrays or a plant lives here once, so none of them imports the
experiment layer (tests/test_layers.py).
"""
from __future__ import annotations

import math

import numpy as np

from frankctl.config.schema import ExperimentConfig
from frankctl import layout as lay
from frankctl.control.gains import pfl_gains
from frankctl.estimation import kalman_gains
from frankctl.sim import plant as pl
from frankctl.sim.robot import SimRobot
from frankctl.terrain import segments_array


def controller_array(cfg: ExperimentConfig) -> np.ndarray:
    c, td, r = cfg.controller, cfg.touchdown, cfg.robot
    k = pfl_gains(c.poles.omega_n, c.poles.zeta, c.poles.p3, c.poles.p4)
    cg = np.zeros(lay.CG_LEN)
    cg[lay.CG_KP], cg[lay.CG_KD], cg[lay.CG_KDD], cg[lay.CG_KDDD] = k.Kp, k.Kd, k.Kdd, k.Kddd
    cg[lay.CG_VARIANT] = {"full": lay.VARIANT_FULL, "reduced": lay.VARIANT_REDUCED,
                          "reduced_printed": lay.VARIANT_REDUCED_PRINTED}[c.variant]
    cg[lay.CG_UMAX] = r.u_max
    cg[lay.CG_HIP_KP], cg[lay.CG_HIP_KD] = c.hip_kp, c.hip_kd
    cg[lay.CG_SEA_KP], cg[lay.CG_SEA_KD] = c.sea_kp, c.sea_kd
    cg[lay.CG_LA_FLIGHT] = c.La_flight
    cg[lay.CG_THETA0] = math.radians(td.theta0_deg)
    cg[lay.CG_K_RAIBERT] = td.K
    cg[lay.CG_XDOT_R] = td.xdot_r
    cg[lay.CG_TH_MIN], cg[lay.CG_TH_MAX] = math.radians(td.theta_min_deg), math.radians(td.theta_max_deg)
    cg[lay.CG_DT] = 1.0 / c.rate_hz
    cg[lay.CG_EST_A:lay.CG_EST_A + 5], cg[lay.CG_EST_B:lay.CG_EST_B + 5] = estimator_gains(cfg)
    cg[lay.CG_T_BLEND] = c.t_blend_s
    cg[lay.CG_FB_RAMP] = c.feedback_ramp_s
    cg[lay.CG_SETTLE] = cfg.planner.replan_settled_s if cfg.kind == "apex_height" else 0.0
    cg[lay.CG_LA_SPEED] = cfg.planner.La_speed or r.La_speed_max
    cg[lay.CG_LA_ACCEL] = cfg.planner.La_accel
    cg[lay.CG_ENERGY_MODE] = {"model_exact": lay.ENERGY_MODEL_EXACT, "symmetry": lay.ENERGY_SYMMETRY,
                              "paper_eq7": lay.ENERGY_PAPER_EQ7,
                              "paper_eq7_plus": lay.ENERGY_PAPER_EQ7_PLUS}[cfg.planner.energy]
    cg[lay.CG_FF] = 1.0 if c.feedforward else 0.0
    cg[lay.CG_LA_MIN], cg[lay.CG_LA_MAX] = r.La_min, r.La_max
    cg[lay.CG_KIND] = lay.KIND_BASELINE if c.kind == "baseline" else lay.KIND_PFL
    e = cfg.estimator
    cg[lay.CG_TD_RATE], cg[lay.CG_TD_MAX], cg[lay.CG_TO_TOL] = e.touchdown_rate, e.touchdown_max_ticks, e.takeoff_tol_m
    return cg


ESTIMATOR_CHANNELS = ("theta", "L", "La", "x", "y")


def estimator_gains(cfg: ExperimentConfig) -> tuple[list[float], list[float]]:
    """(alphas, betas) per channel (theta, L, La, x, y) for the configured estimator."""
    e = cfg.estimator
    if e.kind == "alpha_beta":
        return [e.alpha] * 5, [e.beta] * 5
    dt = 1.0 / cfg.controller.rate_hz
    alphas, betas = [], []
    for name in ESTIMATOR_CHANNELS:
        ch = getattr(cfg.sensors, name)
        # quantisation to steps of q is uniform noise of variance q^2/12
        sigma = getattr(e.meas_std, name)
        if sigma is None:
            sigma = math.hypot(ch.noise_std, ch.resolution / math.sqrt(12.0))
        a, b = kalman_gains(sigma, getattr(e.accel_std, name), dt)
        alphas.append(a)
        betas.append(b)
    return alphas, betas


def sensor_array(cfg: ExperimentConfig) -> np.ndarray:
    s = cfg.sensors
    sc = np.zeros(pl.SC_LEN)
    for i, ch in enumerate((s.theta, s.L, s.La, s.x, s.y)):
        sc[pl.SC_NOISE + i] = ch.noise_std
        sc[pl.SC_RES + i] = ch.resolution
        sc[pl.SC_DELAY + i] = ch.delay_ticks
    sc[pl.SC_DELAY + 5] = s.contact_delay_ticks
    sc[pl.SC_DEBOUNCE] = s.contact_debounce_ticks
    return sc


def sim_array(cfg: ExperimentConfig) -> np.ndarray:
    s = cfg.sim
    sg = np.zeros(pl.SG_LEN)
    sg[pl.SG_DT] = 1.0 / cfg.controller.rate_hz
    sg[pl.SG_SUBSTEPS] = s.substeps
    sg[pl.SG_Y_MIN] = s.y_min
    sg[pl.SG_TH_MAX] = math.radians(s.theta_max_deg)
    sg[pl.SG_STANCE_MAX], sg[pl.SG_FLIGHT_MAX] = s.stance_max_s, s.flight_max_s
    sg[pl.SG_GROUND_MU] = cfg.robot.ground_mu
    if cfg.terrain is not None:
        sg = np.concatenate((sg, segments_array(cfg.terrain.segments(cfg.robot.L0, cfg.seed))))
    return sg


def ground_heights(cfg: ExperimentConfig, rng: np.random.Generator) -> np.ndarray:
    """Ground height under each foothold [m]; the controller never sees these."""
    n, g = cfg.n_hops, cfg.ground
    if g.kind == "flat":
        return np.zeros(n)
    if g.kind == "steps":
        return np.array([g.heights[i % len(g.heights)] for i in range(n)], dtype=float)
    return np.clip(rng.normal(0.0, g.std, n), -g.max_abs, g.max_abs)


def initial_flight_state(cfg: ExperimentConfig) -> np.ndarray:
    """The plant's release: at apex, hip at (0, y_apex) moving forward, leg at theta0, SEA at its
    flight set-point. The simulated plant starts here; the estimator does not (measured_flight_state)."""
    Xf = np.zeros(8)
    Xf[1] = cfg.initial.y_apex
    Xf[2] = math.radians(cfg.touchdown.theta0_deg)
    Xf[3] = cfg.controller.La_flight
    Xf[4] = cfg.initial.xdot
    return Xf


def measured_flight_state(cfg: ExperimentConfig, meas: np.ndarray) -> np.ndarray:
    """The estimator's starting flight state from the robot's first sensor sample ``meas``.

    Positions (x, y, theta, La) are the sample's, noise and quantisation included. No encoder
    has measured a velocity yet, so the velocities are what the operator releasing the robot
    knows: held still at the apex (y', theta', La' = 0) and pushed off at the commanded release
    speed ``initial.xdot``. In simulation the plant starts at that same speed, so only the
    positions differ from the plant's; nothing here is read from the plant.
    """
    Xf = np.zeros(8)
    Xf[0], Xf[1], Xf[2], Xf[3] = meas[lay.M_X], meas[lay.M_Y], meas[lay.M_TH], meas[lay.M_LA]
    Xf[4] = cfg.initial.xdot
    return Xf


def make_sim_robot(cfg: ExperimentConfig):
    """The configured plant engine as a robot of the hop loop (SimRobot, or MujocoRobot)."""
    # Independent streams for ground and sensor noise: changing the noise never moves the ground.
    ground_rng, noise_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(2))
    if cfg.plant.engine == "mujoco":
        from frankctl.sim.mjcf import ContactSpec
        from frankctl.sim.mujoco_plant import MujocoRobot

        contact = ContactSpec(cfg.ground.stiffness_N_per_m, cfg.ground.damping_Ns_per_m, cfg.plant_params().ground_mu)
        return MujocoRobot(cfg.plant_params(), contact, sensor_array(cfg), sim_array(cfg),
                           ground_heights(cfg, ground_rng), noise_rng, cfg.plant.mujoco_timestep_s,
                           cfg.plant.current_bandwidth_hz)
    if cfg.ground.contact == "compliant":
        from frankctl.sim.compliant import compliant_robot

        return compliant_robot(cfg.plant_params(), cfg.ground.stiffness_N_per_m, cfg.ground.damping_Ns_per_m,
                               sensor_array(cfg), sim_array(cfg), ground_heights(cfg, ground_rng), noise_rng,
                               cfg.sim.substeps)
    return SimRobot(cfg.plant_params().to_array(), sensor_array(cfg), sim_array(cfg),
                    ground_heights(cfg, ground_rng), noise_rng)
