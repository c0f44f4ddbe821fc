"""FRANK in MuJoCo: a second plant engine, built differently from the controller's model.

frankctl's own plant integrates the same equations the controller's model uses; a precision
figure that holds only there may hold only because the two agree by construction. This plant
is MuJoCo's (``mujoco`` from PyPI, the ``[mujoco]`` extra) on the MJCF of
:mod:`frankctl.sim.mjcf`: a real boom, soft ground with Coulomb friction, dry joint friction,
the contact found by MuJoCo's collision and constraint solver. Only the robot parameters are
shared with the controller (docs/mujoco.md).

The sensors are the device's (docs/protocol.md §5): L, La, theta from the joints; the hip from
the boom encoders, x = L_B·yaw and y = y_pivot + L_B·sin(pitch); the contact switch closed when
the ground's normal force on the foot exceeds ``CONTACT_THRESHOLD_N``. Noise, quantisation and
delay are the simulator's own sensor model (``sim.plant.sample_sensors_at``).
"""
from __future__ import annotations

import math

import numpy as np

from frankctl.model.hybrid import FLIGHT, STANCE
from frankctl.params import RobotParams
from frankctl.sim import plant as pl
from frankctl.sim.mjcf import FOOT_RADIUS_M, ContactSpec, mjcf_xml
from frankctl.sim.robot import reset_hop_record

# the lateral leg servo (theta_perp, paper Fig. 1): holds the leg vertical across the motion in
# flight (about 20 rad/s with the leg's 0.055 kg m^2), limp in stance so the foot need not slide
PERP_KP_NM_PER_RAD, PERP_KD_NMS_PER_RAD = 20.0, 2.1
_trace_row = pl.trace_row.py_func  # a row a tick, in Python: no compiled call's argument boxing
CONTACT_THRESHOLD_N = 5.0  # the foot switch closes above this normal force (docs/protocol.md §5)
# the plant's own stance: from the first contact until the foot leaves with the leg back on its
# stop; a foot that loses the ground for a moment while the leg is compressed is still in stance
STOP_TOL_M = 5e-4


def import_mujoco():
    try:
        import mujoco
    except ImportError:  # pragma: no cover - the extra is installed by make and CI
        raise ImportError("plant.engine: mujoco needs the mujoco package: pip install -e '.[mujoco]'") from None
    return mujoco


class MujocoPlant:
    """MuJoCo's FRANK advanced one control period at a time under held currents.

    ``state()`` gives the device's view in the model's planar coordinates (theta, L, La, x, y and
    their rates, x and y from the boom angles as the device computes them); ``contact()`` the
    foot's ground force and position.
    """

    def __init__(self, p: RobotParams, contact: ContactSpec, dt_s: float, timestep_s: float = 2e-4,
                 current_bandwidth_hz: float | None = None):
        mj = self.mj = import_mujoco()
        self.p = p
        n_sub = dt_s / timestep_s
        if abs(n_sub - round(n_sub)) > 1e-6:
            raise ValueError(f"plant.mujoco_timestep_s={timestep_s:g} must divide the control period {dt_s:g} s")
        self.n_sub = int(round(n_sub))
        self.dt = dt_s
        self.xml = mjcf_xml(p, contact, timestep_s)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        m = self.model
        jid = {n: mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, n) for n in ("yaw", "pitch", "hip_perp", "hip", "leg", "sea")}
        self.qa = {n: int(m.jnt_qposadr[i]) for n, i in jid.items()}
        self.va = {n: int(m.jnt_dofadr[i]) for n, i in jid.items()}
        self.foot = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "foot")
        self.floor = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "floor")
        self.ground_mocap = int(m.body_mocapid[mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, "ground")])
        # a first-order current loop: u' = (u_cmd - u) * 2 pi f, exact over each MuJoCo step
        self.lag = (math.exp(-2 * math.pi * current_bandwidth_hz * timestep_s)
                    if current_bandwidth_hz else 0.0)
        self._force = np.zeros(6)
        self._vel = np.zeros(6)
        self.in_contact = False

    # -- state ------------------------------------------------------------------------------

    def set_flight_state(self, Xf: np.ndarray, t0: float = 0.0) -> None:
        """Put the robot at a planar flight state Xf = (x, y, theta, La, xd, yd, thetad, Lad),
        leg on its stop, x and y read as the boom encoders would give them."""
        mj, d, p = self.mj, self.data, self.p
        ground_y = float(d.mocap_pos[self.ground_mocap, 2])
        mj.mj_resetData(self.model, d)
        d.mocap_pos[self.ground_mocap, 2] = ground_y  # a reset puts the floor back at the MJCF's height
        x, y, th, La, xd, yd, thd, Lad = (float(v) for v in Xf)
        s = (y - p.y_pivot) / p.L_B
        if not -1.0 < s < 1.0:
            raise ValueError(f"hip height {y} m is out of the boom's reach (y_pivot {p.y_pivot} m, L_B {p.L_B} m)")
        pitch = math.asin(s)
        d.qpos[self.qa["yaw"]] = x / p.L_B
        d.qpos[self.qa["pitch"]] = pitch
        d.qpos[self.qa["hip_perp"]] = pitch  # the lateral servo's set-point: leg vertical across the motion
        # (sim/mjcf.py: pitch turns about -y, hip_perp about +y, so +pitch cancels the boom's tilt)
        d.qpos[self.qa["hip"]] = th
        d.qpos[self.qa["leg"]] = 0.0
        d.qpos[self.qa["sea"]] = La
        d.qvel[self.va["yaw"]] = xd / p.L_B
        d.qvel[self.va["pitch"]] = yd / (p.L_B * math.cos(pitch))
        d.qvel[self.va["hip"]] = thd
        d.qvel[self.va["sea"]] = Lad
        d.time = t0
        d.ctrl[:] = 0.0
        mj.mj_forward(self.model, d)

    def set_ground(self, y: float) -> None:
        """The floor at height y [m] (its mocap body: a static geom's geom_pos is read only once)."""
        self.data.mocap_pos[self.ground_mocap, 2] = y

    @property
    def t(self) -> float:
        return float(self.data.time)

    def state(self) -> tuple[float, ...]:
        """(theta, L, La, x, y, xd, yd, thetad, Ld, Lad) as the device's encoders give them."""
        d, p, qa, va = self.data, self.p, self.qa, self.va
        pitch = d.qpos[qa["pitch"]]
        c = math.cos(pitch)
        return (d.qpos[qa["hip"]], p.L0 + d.qpos[qa["leg"]], d.qpos[qa["sea"]],
                p.L_B * d.qpos[qa["yaw"]], p.y_pivot + p.L_B * math.sin(pitch),
                p.L_B * d.qvel[va["yaw"]], p.L_B * c * d.qvel[va["pitch"]],
                d.qvel[va["hip"]], d.qvel[va["leg"]], d.qvel[va["sea"]])

    def contact(self) -> tuple[float, float, float, float]:
        """(normal force [N], forward tangential force [N], foot x [m] in the boom's arc
        coordinate, the foot's sliding speed on the ground [m/s]) of the foot."""
        mj, m, d = self.mj, self.model, self.data
        fn = ft = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            if self.foot not in (con.geom1, con.geom2):
                continue
            mj.mj_contactForce(m, d, i, self._force)
            frame = con.frame.reshape(3, 3)
            # contact frame rows: normal, two tangents; force on geom2 from geom1 (floor is geom1)
            f_world = frame.T @ self._force[:3]
            sign = 1.0 if con.geom2 == self.foot else -1.0
            f_world = sign * f_world
            fn += f_world[2]
            yaw = d.qpos[self.qa["yaw"]]
            ft += -math.sin(yaw) * f_world[0] + math.cos(yaw) * f_world[1]
        x_foot = self.foot_x()
        self.in_contact = fn > 0.0
        slip = 0.0
        if self.in_contact:
            # the foot's material point at the ground: centre velocity + omega x (-r z)
            mj.mj_objectVelocity(m, d, mj.mjtObj.mjOBJ_GEOM, self.foot, self._vel, 0)
            w, v = self._vel[:3], self._vel[3:]
            slip = math.hypot(v[0] - w[1] * FOOT_RADIUS_M, v[1] + w[0] * FOOT_RADIUS_M)
        return fn, ft, x_foot, slip

    def foot_x(self) -> float:
        """The foot's arc coordinate L_B·azimuth [m], unwrapped with the boom's yaw (a run may go
        round the pivot more than once)."""
        pos = self.data.geom_xpos[self.foot]
        yaw = self.data.qpos[self.qa["yaw"]]
        c, s = math.cos(yaw), math.sin(yaw)
        return self.p.L_B * (yaw + math.atan2(c * pos[1] - s * pos[0], c * pos[0] + s * pos[1]))

    def foot_bottom_z(self) -> float:
        return float(self.data.geom_xpos[self.foot][2] - FOOT_RADIUS_M)

    # -- stepping ---------------------------------------------------------------------------

    def step(self, u_leg: float, u_hip: float) -> None:
        """One control period under held current setpoints [A] (clipped to ±u_max)."""
        mj, m, d = self.mj, self.model, self.data
        u_max = self.p.u_max
        u_leg = min(max(u_leg, -u_max), u_max)
        u_hip = min(max(u_hip, -u_max), u_max)
        qa, va = self.qa, self.va
        if self.in_contact:
            d.ctrl[2] = 0.0
        else:
            d.ctrl[2] = (-PERP_KP_NM_PER_RAD * (d.qpos[qa["hip_perp"]] - d.qpos[qa["pitch"]])
                         - PERP_KD_NMS_PER_RAD * (d.qvel[va["hip_perp"]] - d.qvel[va["pitch"]]))
        if self.lag == 0.0:
            d.ctrl[0], d.ctrl[1] = u_leg, u_hip
            mj.mj_step(m, d, self.n_sub)
            return
        a = self.lag
        for _ in range(self.n_sub):
            d.ctrl[0] = a * d.ctrl[0] + (1.0 - a) * u_leg
            d.ctrl[1] = a * d.ctrl[1] + (1.0 - a) * u_hip
            mj.mj_step(m, d)


class MujocoHop:
    """The per-hop record (``sim.plant.HS_*``) of a MuJoCo plant, kept tick by tick.

    The plant's stance runs from the first ground contact to the moment the foot has left the
    ground with the leg on its stop. Touch-down and take-off are placed at the tick they are
    seen (a control period's resolution); the apex is interpolated on the parabola through the
    tick that passes it, as the hip is ballistic there.
    """

    def __init__(self, plant: MujocoPlant, sg: np.ndarray, hs: np.ndarray):
        self.plant, self.sg, self.hs = plant, sg, hs
        self.phase = FLIGHT
        self.phase_t0 = 0.0
        self.ground_y = 0.0
        self.slide_m = 0.0
        self.penetration_max_m = 0.0
        self.grf_n = self.grf_t = 0.0
        self.ld_last = math.nan

    def after_step(self, t: float, sat: float, L_ref: float, u_leg: float, prev_state, state) -> int:
        """Update the hop's record after a control period; returns 1 when the hop's apex was passed."""
        hs, p = self.hs, self.plant
        fn, ft, foot_x, slip = p.contact()
        self.grf_n, self.grf_t = fn, ft
        th, L, La, x, y, xd, yd, thd, Ld, Lad = state
        on_ground = fn > 0.0
        apex = 0
        if self.phase == FLIGHT:
            if on_ground and yd < 0.0:
                self.phase, self.phase_t0 = STANCE, t
                hs[pl.HS_T_TD], hs[pl.HS_THETA_TD] = t, th
                hs[pl.HS_FOOT_X], hs[pl.HS_GROUND_Y] = foot_x, self.ground_y
                self.slide_m = 0.0
                self.penetration_max_m = 0.0
            else:
                yd0 = prev_state[6]
                if yd0 > 0.0 >= yd and hs[pl.HS_T_TO] == hs[pl.HS_T_TO] and hs[pl.HS_T_APEX] != hs[pl.HS_T_APEX]:
                    # ballistic hip: the apex on the parabola through the two samples
                    a = (yd0 - yd) / self.plant.dt
                    tau = yd0 / a if a > 0 else 0.0
                    hs[pl.HS_T_APEX] = t - self.plant.dt + tau
                    hs[pl.HS_Y_APEX] = prev_state[4] + yd0 * tau - 0.5 * a * tau * tau
                    hs[pl.HS_XD_APEX] = prev_state[5] + (xd - prev_state[5]) * tau / self.plant.dt
                    apex = 1
        if self.phase == STANCE:
            hs[pl.HS_U_PEAK] = max(hs[pl.HS_U_PEAK], abs(u_leg))
            hs[pl.HS_N_STANCE] += 1
            hs[pl.HS_N_SAT] += sat
            if L_ref == L_ref:
                hs[pl.HS_ERR2] += (L - L_ref) ** 2
            if on_ground:
                hs[pl.HS_GRF_MIN] = min(hs[pl.HS_GRF_MIN], fn)
                if abs(ft) > self.sg[pl.SG_GROUND_MU] * fn * 0.999:
                    hs[pl.HS_SLIP] = 1.0
                self.slide_m += slip * self.plant.dt  # path length slid, integrated per tick
                self.penetration_max_m = max(self.penetration_max_m, self.ground_y - p.foot_bottom_z())
            if L < p.p.L0 - STOP_TOL_M:
                self.ld_last = Ld
            elif not on_ground and yd > 0.0:
                self.phase, self.phase_t0 = FLIGHT, t
                hs[pl.HS_T_TO], hs[pl.HS_LD_TO], hs[pl.HS_THETA_TO] = t, self.ld_last, th
        return apex

    def fall(self, t: float, state) -> int:
        th, y = state[0], state[4]
        sg = self.sg
        if y < sg[pl.SG_Y_MIN]:
            return pl.FALL_HIP_LOW
        if abs(th) > sg[pl.SG_TH_MAX]:
            return pl.FALL_ANGLE
        in_phase = t - self.phase_t0
        if self.phase == STANCE and in_phase > sg[pl.SG_STANCE_MAX]:
            return pl.FALL_STANCE_TIMEOUT
        if self.phase == FLIGHT and in_phase > sg[pl.SG_FLIGHT_MAX]:
            return pl.FALL_FLIGHT_TIMEOUT
        return pl.FALL_NONE


class MujocoRobot:
    """The MuJoCo plant as a robot of the experiment loop (the same interface as ``SimRobot``):
    each control tick samples the sensors, runs the shared compiled controller on the sample
    and advances MuJoCo one period under the currents it commanded. ``plant``: another plant of
    MujocoPlant's interface stepped the same way (frankctl's compliant ground, sim/compliant.py),
    so both are sensed and graded alike."""

    def __init__(self, p: RobotParams, contact: ContactSpec | None, sc: np.ndarray, sg: np.ndarray,
                 ground: np.ndarray, rng: np.random.Generator, timestep_s: float = 2e-4,
                 current_bandwidth_hz: float | None = None, chunk: int = 2048, plant=None):
        from frankctl.layout import C_LEN, M_LEN

        if plant is None:
            assert contact is not None
            plant = MujocoPlant(p, contact, float(sg[pl.SG_DT]), timestep_s, current_bandwidth_hz)
        self.plant = plant
        self.sc, self.sg, self.ground, self.rng = sc, sg, ground, rng
        self.ps = np.zeros(pl.PS_LEN)  # only the sensor model's slots: ring count, phase, time
        self.ring = np.zeros((pl.RING, pl.N_CH))
        self.trace = np.zeros((chunk, pl.N_TRACE))
        self.hs = np.zeros(pl.HS_LEN)
        self.meas = np.zeros(M_LEN)
        self.cout = np.zeros(C_LEN)
        self._noisy = bool(np.any(sc[pl.SC_NOISE:pl.SC_NOISE + 5] > 0))
        self._noise = np.zeros((chunk, pl.N_CH))
        self._resume = 0
        self.hop = MujocoHop(self.plant, sg, self.hs)
        self._state = None

    def reset(self, Xf0: np.ndarray, t0: float = 0.0) -> None:
        self.plant.set_flight_state(Xf0, t0)
        self.ps[:] = 0.0
        self.ring[:] = 0.0
        self.hop = MujocoHop(self.plant, self.sg, self.hs)
        self._state = self.plant.state()
        self._resume = 0
        self.new_hop(0)

    def new_hop(self, hop: int) -> None:
        reset_hop_record(self.hs)
        g = float(self.ground[min(hop, len(self.ground) - 1)])
        self.hop.ground_y = g
        self.plant.set_ground(g)  # in flight, after the apex: the next foothold's height

    @property
    def t(self) -> float:
        return self.plant.t

    def sample(self, noise_row: np.ndarray, meas: np.ndarray) -> None:
        """One sample of the device's sensors now into meas: the simulator's sensor model
        (noise, quantisation, delay) on MuJoCo's state, the contact switch closed above
        CONTACT_THRESHOLD_N."""
        th, L, La, x, y = self._state[:5]
        self.ps[pl.PS_T] = self.plant.t
        self.ps[pl.PS_PHASE] = STANCE if self.hop.grf_n > CONTACT_THRESHOLD_N else FLIGHT
        pl.sample_sensors_at(self.ps, self.sc, self.ring, noise_row, meas, th, L, La, x, y)

    def step_extras(self) -> dict:
        return {"foot_slide_mm": 1e3 * self.hop.slide_m, "penetration_mm": 1e3 * self.hop.penetration_max_m}

    def advance(self, ctrl, step: int) -> tuple[int, np.ndarray]:
        from frankctl.control.controller import controller_command, controller_estimate
        from frankctl import layout as lay

        plant, hop, cout, meas = self.plant, self.hop, self.cout, self.meas
        noise = self._noise
        if self._noisy:
            pl.fill_standard_normal(self.rng, noise)
        est, ref, cg, p = ctrl.est, ctrl.ref, ctrl.cg, ctrl.p
        n_rows = self.trace.shape[0]
        row = 0
        while row < n_rows:
            state = self._state
            th, L, La, x, y, xd, yd, thd, Ld, Lad = state
            t = plant.t
            if self._resume == 0:
                self.sample(noise[row], meas)
                if controller_estimate(est, meas, cg, p) == 1:
                    self._resume = 1
                    return pl.EXIT_CONTACT, self.trace[:row]
            self._resume = 0
            controller_command(est, ref, cg, p, cout)
            u_leg, u_hip = cout[lay.C_ULEG], cout[lay.C_UHIP]
            _trace_row(self.trace[row], t, step, hop.phase, x, y, th, L, La, xd, yd, thd, Ld, Lad, u_leg, u_hip,
                       hop.grf_n, hop.grf_t, cout, meas)
            row += 1
            plant.step(u_leg, u_hip)
            new = plant.state()
            apex = hop.after_step(plant.t, cout[lay.C_SAT] if hop.phase == STANCE else 0.0, cout[lay.C_LREF],
                                  u_leg, state, new)
            self._state = new
            fall = hop.fall(plant.t, new)
            if fall != pl.FALL_NONE:
                self.hs[pl.HS_FALL] = fall
                return pl.EXIT_FELL, self.trace[:row]
            if apex == 1:
                return pl.EXIT_APEX, self.trace[:row]
        return pl.EXIT_BUFFER, self.trace[:row]
