"""The hop loop of an experiment: the same on every robot (simulator, serial link, emulator).

A robot offers ``reset(Xf0)``, ``new_hop(i)``, ``t`` and ``advance(controller, step)``, which
runs control ticks with the shared compiled controller until it needs the experiment: a contact
change (re-plan), an apex (log the hop), a fall, or a full trace buffer.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from frankctl.config import ExperimentConfig
from frankctl.control import layout as lay
from frankctl.control.touchdown import theta_td_raibert
from frankctl.control.pfl import pfl_terms
from frankctl.estimation import estimator_init, pack
from frankctl.experiments.arrays import controller_array, initial_flight_state
from frankctl.model.hybrid import FLIGHT, STANCE
from frankctl.planning.hop import plan_at_takeoff, plan_at_touchdown
from frankctl.planning.reference import R_LD_TO, R_LEN, R_PEND_FLAG, new_ref, ref_set_pending
from frankctl.planning.step_length import plan_step_length, touchdown_prediction
from frankctl.sim import plant as pl

STEP_COLUMNS = ("step", "h_cmd", "h_apex", "apex_error_pct", "theta_td_cmd", "theta_td", "theta_to",
                "xdot_apex", "foot_x", "ground_y", "step_length", "ld_to_des", "ld_to_actual", "u_peak",
                "sat_share", "L_rms_mm", "grf_min", "slip", "t_td", "t_to", "t_apex", "plan_status",
                "plan_ms", "replan_ms")
STEP_LENGTH_COLUMNS = ("step_length_cmd", "step_length_pred", "step_length_error", "feasible",
                       "infeasible_dist", "grid_ms", "refine_ms")


def step_columns(cfg: ExperimentConfig) -> tuple[str, ...]:
    return STEP_COLUMNS + (STEP_LENGTH_COLUMNS if cfg.kind == "step_length" else ())


class Robot(Protocol):
    t: float

    def reset(self, Xf0: np.ndarray, t0: float = 0.0) -> None: ...

    def new_hop(self, hop: int) -> None: ...

    def advance(self, ctrl: "Controller", step: int) -> tuple[int, np.ndarray]: ...


class Controller:
    """The controller's arrays (config, estimate, reference) and model parameters."""

    def __init__(self, cfg: ExperimentConfig):
        self.cfg = cfg
        self.cg = controller_array(cfg)
        self.p = cfg.robot.to_array()
        self.est = np.zeros(lay.E_LEN)
        # with a planning latency the reference carries the touch-down plan until it takes over
        self.replan_delay = cfg.planner.replan_delay_ticks if cfg.planner.replan_at_touchdown else 0
        self.ref = new_ref(pending=self.replan_delay > 0)
        self.dLa = 0.0
        self.slope = 0.0  # d(objective)/d(dLa) of the last plan: seeds the next one
        self.tuner = BaselineTuner(cfg.controller.baseline)
        self.sl_plan = None  # the step-length plan of the coming or current stance

    def on_apex(self, h_apex: float, h_cmd: float) -> None:
        self.tuner.record(h_cmd - h_apex)

    @property
    def phase(self) -> int:
        return int(self.est[lay.E_PHASE])

    def start(self, Xf0: np.ndarray, t0: float = 0.0) -> None:
        estimator_init(self.est, Xf0, t0, self.p)

    @property
    def baseline(self) -> bool:
        return self.cfg.controller.kind == "baseline"

    def _target(self, hop: int) -> float:
        """What stance ``hop`` aims at: the apex after it, or the step to the next foothold."""
        if self.cfg.kind == "step_length":
            return self.cfg.step_length_cmd(hop + 1)
        return self.cfg.h_cmd(hop)

    def plan_flight(self, hop: int) -> dict:
        """Plan stance ``hop`` during the flight before it (at take-off, or at the start)."""
        t0 = time.perf_counter()
        cg, est = self.cg, self.est
        info: dict = {}
        if self.replan_delay:
            self.ref[R_PEND_FLAG] = 0.0  # a late re-plan never carries into the next stance
        if self.baseline:
            est[lay.E_THTD_CMD] = theta_td_raibert(cg[lay.CG_THETA0], cg[lay.CG_K_RAIBERT], cg[lay.CG_XDOT_R],
                                                   est[lay.E_XD], cg[lay.CG_TH_MIN], cg[lay.CG_TH_MAX])
            status = 0
        elif self.cfg.kind == "step_length":
            th, Xs, foot_x, _, ok = touchdown_prediction(pack(est, FLIGHT), est[lay.E_FOOTY], cg, self.p)
            est[lay.E_THTD_CMD] = th
            status = 0 if ok else 3
            if ok:
                self.sl_plan = self._plan_step(Xs, foot_x, est[lay.E_FOOTY], self._target(hop), None)
                info.update(sl_plan=self.sl_plan, grid_ms=self.sl_plan.grid_ms, refine_ms=self.sl_plan.refine_ms)
        else:
            _, self.dLa, status, self.slope, _ = plan_at_takeoff(est, self.ref, cg, self.p, self._target(hop),
                                                                self.dLa, self.slope)
        info.update(plan_ms=1e3 * (time.perf_counter() - t0), status_to=int(status),
                    theta_td_cmd=est[lay.E_THTD_CMD], ld_to_des=self.ref[R_LD_TO])
        return info

    def plan_touchdown(self, hop: int) -> dict:
        """Re-plan stance ``hop`` from the estimated state at its detected touch-down."""
        t0 = time.perf_counter()
        est = self.est
        status = 0
        info: dict = {}
        delayed = self.replan_delay > 0 and not self.baseline
        if delayed:
            flight_plan = self.ref[:R_LEN].copy()
        if self.baseline:
            est[lay.E_TTD] = est[lay.E_T]
            est[lay.E_THRUST_A] = self.tuner.amplitude(self._target(hop))
        elif not self.cfg.planner.replan_at_touchdown:
            est[lay.E_TTD] = est[lay.E_T]
        elif self.cfg.kind == "step_length":
            est[lay.E_TTD] = est[lay.E_T]
            self.sl_plan = self._plan_step(pack(est, STANCE), est[lay.E_FOOTX], est[lay.E_FOOTY],
                                           self._target(hop), self.sl_plan)
            info.update(sl_plan=self.sl_plan)
        else:
            self.dLa, status, self.slope = plan_at_touchdown(est, self.ref, self.cg, self.p, self._target(hop),
                                                             self.dLa, self.slope)
        ld_to_des = self.ref[R_LD_TO]
        if delayed:
            # The re-plan is only ready replan_delay ticks after touch-down: the flight's plan
            # runs until then (tick k of stance is at tau = k*dt, so switch at tick d).
            new_plan = self.ref[:R_LEN].copy()
            self.ref[:R_LEN] = flight_plan
            ref_set_pending(self.ref, new_plan, (self.replan_delay - 0.5) * self.cg[lay.CG_DT])
        info.update(replan_ms=1e3 * (time.perf_counter() - t0), status_td=int(status),
                    ld_to_des=ld_to_des)
        return info

    def _plan_step(self, Xs, foot_x, foot_y, S_ref, warm):
        _, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], self.cg, self.p)
        return plan_step_length(Xs, foot_x, foot_y, S_ref, self.cg, self.p, self.ref[:R_LEN], Ldd_td=Ldd,
                                Lddd_td=Lddd, warm=warm)


class BaselineTuner:
    """Step-to-step thrust amplitude [A] of the Fig. 2 baseline (config controller.baseline.law).

    With e_j = h_cmd,j - h_apex,j the apex error of hop j (known at its apex):
    ``pi_ff``: A_i = A0 + K_h*(h_cmd,i - h0) + Kp*e_{i-1} + Ki*sum(e).
    ``pid``: the paper's "simplistic PID" on the step-to-step apex error, "feedback of apex state
    measurements only" (no command feed-forward): A_i = A0 + Kp*e_{i-1} + Ki*sum(e)
    + Kd*(e_{i-1} - e_{i-2}).
    """

    def __init__(self, b):
        self.b = b
        self.last_error = 0.0
        self.prev_error = 0.0  # the error before last (D term)
        self.error_sum = 0.0

    def record(self, error_m: float) -> None:
        if error_m == error_m:
            self.prev_error = self.last_error
            self.last_error = error_m
            self.error_sum += error_m

    def amplitude(self, h_cmd: float) -> float:
        b = self.b
        if b.law == "pid":
            return (b.A0 + b.Kp * self.last_error + b.Ki * self.error_sum
                    + b.Kd * (self.last_error - self.prev_error))
        return b.A0 + b.K_h * (h_cmd - b.h0) + b.Kp * self.last_error + b.Ki * self.error_sum


class Sink(Protocol):
    def trace(self, rows: np.ndarray) -> None: ...

    def step(self, row: dict) -> None: ...


class NullSink:
    def trace(self, rows: np.ndarray) -> None:
        pass

    def step(self, row: dict) -> None:
        pass


@dataclass
class LoopResult:
    steps: list[dict] = field(default_factory=list)
    status: str = "completed"
    reason: str = ""
    sim_time_s: float = 0.0
    wall_s: float = 0.0


def apex_error_pct(h_apex: float, h_cmd: float, L0: float, ground_y: float) -> float:
    """Paper's apex error: percent of the commanded apex clearance off the ground."""
    return 100.0 * abs(h_apex - h_cmd) / (h_cmd - L0 - ground_y)


def _step_row(hop: int, cfg: ExperimentConfig, hs: np.ndarray, plan: dict, prev_plan: dict,
              prev_foot_x: float) -> dict:
    h_cmd = cfg.h_cmd(hop)
    n = hs[pl.HS_N_STANCE]
    row = {
        "step": hop,
        "h_cmd": h_cmd,
        "h_apex": hs[pl.HS_Y_APEX],
        "apex_error_pct": apex_error_pct(hs[pl.HS_Y_APEX], h_cmd, cfg.robot.L0, hs[pl.HS_GROUND_Y]),
        "theta_td_cmd": plan.get("theta_td_cmd", math.nan),
        "theta_td": hs[pl.HS_THETA_TD],
        "theta_to": hs[pl.HS_THETA_TO],
        "xdot_apex": hs[pl.HS_XD_APEX],
        "foot_x": hs[pl.HS_FOOT_X],
        "ground_y": hs[pl.HS_GROUND_Y],
        "step_length": hs[pl.HS_FOOT_X] - prev_foot_x,
        "ld_to_des": plan.get("ld_to_des", math.nan),
        "ld_to_actual": hs[pl.HS_LD_TO],
        "u_peak": hs[pl.HS_U_PEAK],
        "sat_share": hs[pl.HS_N_SAT] / n if n else math.nan,
        # the baseline has no leg-length reference to track
        "L_rms_mm": 1e3 * math.sqrt(hs[pl.HS_ERR2] / n) if n and cfg.controller.kind == "pfl" else math.nan,
        "grf_min": hs[pl.HS_GRF_MIN],
        "slip": int(hs[pl.HS_SLIP]),
        "t_td": hs[pl.HS_T_TD],
        "t_to": hs[pl.HS_T_TO],
        "t_apex": hs[pl.HS_T_APEX],
        "plan_status": max(plan.get("status_to", 0), plan.get("status_td", 0)),
        "plan_ms": plan.get("plan_ms", math.nan),
        "replan_ms": plan.get("replan_ms", math.nan),
    }
    if cfg.kind == "step_length":
        # The step into this foothold was planned for the previous stance.
        sp = prev_plan.get("sl_plan")
        cmd = cfg.step_length_cmd(hop)
        row.update(step_length_cmd=cmd, step_length_error=row["step_length"] - cmd,
                   step_length_pred=sp.S_pred if sp else math.nan,
                   feasible=int(sp.feasible) if sp else math.nan,
                   infeasible_dist=sp.infeasible_dist if sp else math.nan,
                   grid_ms=prev_plan.get("grid_ms", math.nan), refine_ms=prev_plan.get("refine_ms", math.nan))
    return row


def run_hops(cfg: ExperimentConfig, robot: Robot, sink: Sink,
             on_hop: Callable[[int, dict], None] | None = None) -> LoopResult:
    """Run cfg.n_hops hops of the apex-height experiment on ``robot``."""
    ctrl = Controller(cfg)
    Xf0 = initial_flight_state(cfg)
    robot.reset(Xf0)
    ctrl.start(Xf0, robot.t)
    res = LoopResult()
    wall0 = time.perf_counter()
    plans: dict[int, dict] = {0: ctrl.plan_flight(0)}
    prev_plan: dict = {}
    hop, prev_foot_x = 0, math.nan
    try:
        while hop < cfg.n_hops:
            code, rows = robot.advance(ctrl, hop)
            sink.trace(rows)
            if code == pl.EXIT_CONTACT:
                if ctrl.phase == STANCE:
                    plans[hop].update(ctrl.plan_touchdown(hop))
                else:
                    plans[hop + 1] = ctrl.plan_flight(hop + 1)
            elif code == pl.EXIT_APEX:
                plan = plans.pop(hop)
                row = _step_row(hop, cfg, robot.hs, plan, prev_plan, prev_foot_x)
                prev_plan, prev_foot_x = plan, row["foot_x"]
                ctrl.on_apex(row["h_apex"], row["h_cmd"])
                res.steps.append(row)
                sink.step(row)
                if on_hop:
                    on_hop(hop, row)
                hop += 1
                robot.new_hop(hop)
            elif code == pl.EXIT_FELL:
                res.status = "fell"
                res.reason = f"hop {hop}: {pl.FALL_REASONS.get(int(robot.hs[pl.HS_FALL]), 'fell')}"
                break
    except KeyboardInterrupt:
        res.status, res.reason = "interrupted", f"interrupted by the user during hop {hop}"
    res.sim_time_s = robot.t
    res.wall_s = time.perf_counter() - wall0
    return res
