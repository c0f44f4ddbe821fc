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

from frankctl.config.schema import ExperimentConfig
from frankctl import layout as lay
from frankctl.estimation import estimator_init
from frankctl.build import controller_array, initial_flight_state, measured_flight_state
from frankctl.experiments.planners import make_planner, plan_status
from frankctl.model.hybrid import STANCE
from frankctl.planning.apex import PLAN_CLAMPED
from frankctl.control.reference import R_LD_TO, R_LEN, R_PEND_FLAG, new_ref, ref_set_pending
from frankctl.runs.signals import interrupts_deferred
from frankctl.sim import plant as pl

# what a MuJoCo plant measures that frankctl's pinned foot cannot (frankctl/sim/mujoco_plant.py)
MUJOCO_STEP_COLUMNS = ("foot_slide_mm", "penetration_mm")

STEP_COLUMNS = ("step", "h_cmd", "h_apex", "apex_error_pct", "apex_error_height_pct", "theta_td_cmd", "theta_td", "theta_to",
                "xdot_cmd", "xdot_apex", "xdot_error_pct", "h_plan", "xdot_plan", "xdot_pred", "clamped", "foot_x", "ground_y", "step_length", "ld_to_des", "ld_to_actual", "u_peak",
                "sat_share", "L_rms_mm", "grf_min", "slip", "t_td", "t_to", "t_apex", "plan_status",
                "plan_ms", "replan_ms")
STEP_LENGTH_COLUMNS = ("step_length_cmd", "step_length_plan", "step_length_pred", "step_length_error", "feasible",
                       "infeasible_dist", "grid_ms", "refine_ms")
# foothold runs (experiments/foothold.py): the target of this foothold [m], the foot's miss [m],
# whether the foot is on the target's stone
FOOTHOLD_COLUMNS = ("foothold_x", "foothold_error", "on_stone")


def step_columns(cfg: ExperimentConfig) -> tuple[str, ...]:
    engine = MUJOCO_STEP_COLUMNS if cfg.plant.engine == "mujoco" or cfg.ground.contact == "compliant" else ()
    extra = {"step_length": STEP_LENGTH_COLUMNS, "foothold": STEP_LENGTH_COLUMNS + FOOTHOLD_COLUMNS}.get(cfg.kind, ())
    return STEP_COLUMNS + extra + engine


class Robot(Protocol):
    t: float

    def reset(self, Xf0: np.ndarray, t0: float = 0.0) -> None: ...

    def new_hop(self, hop: int) -> None: ...

    def advance(self, ctrl: "Controller", step: int) -> tuple[int, np.ndarray]: ...


class Controller:
    """The controller's arrays (config, estimate, reference, model) and the hop's planner.

    What is planned when is the planner component's (experiments/planners.py); this class
    owns the arrays every robot reads and times each planning call.
    """

    def __init__(self, cfg: ExperimentConfig):
        self.cfg = cfg
        self.cg = controller_array(cfg)
        self.p = cfg.robot.to_array()
        self.est = np.zeros(lay.E_LEN)
        # with a planning latency the reference carries the touch-down plan until it takes over
        self.replan_delay = (cfg.planner.replan_delay_ticks
                             if cfg.planner.replan_at_touchdown and cfg.controller.kind == "pfl" else 0)
        self.ref = new_ref(pending=self.replan_delay > 0)
        self.dLa = 0.0
        self.slope = 0.0  # d(objective)/d(dLa) of the last plan: seeds the next one
        self.planner = make_planner(cfg)

    @property
    def phase(self) -> int:
        return int(self.est[lay.E_PHASE])

    def start(self, Xf0: np.ndarray, t0: float = 0.0) -> None:
        estimator_init(self.est, Xf0, t0, self.p)

    def plan_flight(self, hop: int) -> dict:
        """Plan stance ``hop`` during the flight before it (at take-off, or at the start)."""
        t0 = time.perf_counter()
        if self.replan_delay:
            self.ref[R_PEND_FLAG] = 0.0  # a late re-plan never carries into the next stance
        info = self.planner.plan_flight(self, hop)
        info.update(plan_ms=1e3 * (time.perf_counter() - t0), ld_to_des=self.ref[R_LD_TO])
        return info

    def plan_touchdown(self, hop: int, plan: dict) -> dict:
        """Re-plan stance ``hop`` from the estimated state at its detected touch-down (or, once the
        foot has settled, from the foot height measured then: planner.replan_settled_s)."""
        t0 = time.perf_counter()
        if self.est[lay.E_SETTLED] == 1.0:
            self.est[lay.E_SETTLED] = 2.0
            settled = getattr(self.planner, "plan_settled", None)
            running = self.ref[:R_LEN].copy()
            info = settled(self, hop, plan) if settled else {}
            if info:
                info.update(ld_to_des=self.ref[R_LD_TO], settle_ms=1e3 * (time.perf_counter() - t0))
                if self.replan_delay:
                    # the same planning latency as the touch-down re-plan's, counted from now
                    new_plan = self.ref[:R_LEN].copy()
                    self.ref[:R_LEN] = running
                    tau = self.est[lay.E_T] - self.est[lay.E_TTD]
                    ref_set_pending(self.ref, new_plan, tau + (self.replan_delay - 0.5) * self.cg[lay.CG_DT])
            return info
        if self.replan_delay:
            flight_plan = self.ref[:R_LEN].copy()
        info = self.planner.plan_touchdown(self, hop, plan)
        info.update(ld_to_des=self.ref[R_LD_TO])
        if self.replan_delay:
            # The re-plan is only ready replan_delay ticks after touch-down: the flight's plan
            # runs until then (tick k of stance is at tau = k*dt, so switch at tick d).
            new_plan = self.ref[:R_LEN].copy()
            self.ref[:R_LEN] = flight_plan
            ref_set_pending(self.ref, new_plan, (self.replan_delay - 0.5) * self.cg[lay.CG_DT])
        info.update(replan_ms=1e3 * (time.perf_counter() - t0))
        return info

    def on_apex(self, hop: int, row: dict, plan: dict) -> None:
        self.planner.on_apex(self, hop, row, plan)


class Sink(Protocol):
    def trace(self, rows: np.ndarray) -> None: ...

    def step(self, row: dict) -> None: ...


class NullSink:
    def trace(self, rows: np.ndarray) -> None:
        pass

    def step(self, row: dict) -> None:
        pass


class MemorySink(NullSink):
    """Keeps the controller-rate trace in memory (trace.csv's columns), for notebooks and tests."""

    def __init__(self):
        self.rows: list[np.ndarray] = []

    def trace(self, rows: np.ndarray) -> None:
        self.rows.append(np.array(rows))

    @property
    def trace_array(self) -> np.ndarray:
        return np.concatenate(self.rows)


@dataclass
class LoopResult:
    steps: list[dict] = field(default_factory=list)
    status: str = "completed"
    reason: str = ""
    sim_time_s: float = 0.0
    wall_s: float = 0.0


def apex_error_pct(h_apex: float, h_cmd: float, L0: float, ground_y: float) -> float:
    """Apex error [%] of the commanded apex *clearance*, h_cmd - L0 - ground_y [m]: the foot's
    height above the ground at apex. frankctl's reading of Fig. 5's "commanded apex height
    clearance off the ground", and its headline: the smaller denominator makes it the stricter."""
    return 100.0 * abs(h_apex - h_cmd) / (h_cmd - L0 - ground_y)


def apex_error_height_pct(h_apex: float, h_cmd: float, ground_y: float) -> float:
    """Apex error [%] of the commanded apex *height* above the ground, h_cmd - ground_y [m]: the
    other reading of Fig. 5's caption (docs/paper.md), about (h_cmd - L0)/h_cmd ~ 1/4 of
    apex_error_pct on FRANK."""
    return 100.0 * abs(h_apex - h_cmd) / (h_cmd - ground_y)


def _step_row(hop: int, cfg: ExperimentConfig, hs: np.ndarray, plan: dict, prev_plan: dict,
              prev_foot_x: float) -> dict:
    h_cmd = cfg.h_cmd(hop)
    xdot_cmd = cfg.xdot_cmd(hop)
    n = hs[pl.HS_N_STANCE]
    row = {
        "step": hop,
        "h_cmd": h_cmd,
        "h_apex": hs[pl.HS_Y_APEX],
        "apex_error_pct": apex_error_pct(hs[pl.HS_Y_APEX], h_cmd, cfg.robot.L0, hs[pl.HS_GROUND_Y]),
        "apex_error_height_pct": apex_error_height_pct(hs[pl.HS_Y_APEX], h_cmd, hs[pl.HS_GROUND_Y]),
        "theta_td_cmd": plan.get("theta_td_cmd", math.nan),
        "theta_td": hs[pl.HS_THETA_TD],
        "theta_to": hs[pl.HS_THETA_TO],
        "xdot_cmd": xdot_cmd,
        "xdot_apex": hs[pl.HS_XD_APEX],
        "xdot_error_pct": 100.0 * (hs[pl.HS_XD_APEX] - xdot_cmd) / xdot_cmd if xdot_cmd else math.nan,
        "h_plan": plan.get("h_plan", math.nan),
        "xdot_plan": plan.get("xdot_plan", math.nan),
        "xdot_pred": plan.get("xdot_pred", math.nan),
        # the planner could not reach the command and planned the nearest reachable hop instead
        "clamped": int(plan_status(plan) == PLAN_CLAMPED),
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
        "plan_status": plan_status(plan),
        "plan_ms": plan.get("plan_ms", math.nan),
        "replan_ms": plan.get("replan_ms", math.nan),
    }
    if cfg.kind in ("step_length", "foothold"):
        # The step into this foothold was planned for the previous stance.
        sp = prev_plan.get("sl_plan")
        cmd = cfg.step_length_cmd(hop) if cfg.kind == "step_length" else prev_plan.get("S_cmd", math.nan)
        row.update(step_length_cmd=cmd, step_length_error=row["step_length"] - cmd,
                   step_length_plan=prev_plan.get("S_plan", math.nan),
                   clamped=int(sp is not None and not sp.feasible),
                   step_length_pred=sp.S_pred if sp else math.nan,
                   feasible=int(sp.feasible) if sp else math.nan,
                   infeasible_dist=sp.infeasible_dist if sp else math.nan,
                   grid_ms=prev_plan.get("grid_ms", math.nan), refine_ms=prev_plan.get("refine_ms", math.nan))
    return row


def clamped_message(cfg: ExperimentConfig, n: int) -> str:
    steps = cfg.kind in ("step_length", "foothold")
    what = "step-length" if steps else "apex"
    return (f"{n} {what} command{'s' if n != 1 else ''} out of reach, planned to the nearest reachable "
            f"{'step' if steps else 'apex'} instead")


def clamp_warning(cfg: ExperimentConfig, hop: int, row: dict) -> str:
    """One terminal line for a hop whose command the planner could not reach."""
    if cfg.kind in ("step_length", "foothold"):
        return (f"warning: hop {hop}: step length {row['step_length_cmd']:.3f} m is out of reach; "
                f"achieved {row['step_length']:.3f} m")
    return (f"warning: hop {hop}: apex {row['h_cmd']:.3f} m is out of reach; planned to the nearest "
            f"reachable, achieved {row['h_apex']:.3f} m")


def _hop_ranges(hops: list[int]) -> str:
    """[1, 2, 3, 7] -> '1-3, 7'."""
    out, start = [], hops[0]
    for a, b in zip(hops, hops[1:] + [None]):
        if b != a + 1:
            out.append(f"{start}-{a}" if a != start else f"{a}")
            start = b
    return ", ".join(out)


def run_hops(cfg: ExperimentConfig, robot: Robot, sink: Sink,
             on_hop: Callable[[int, dict], None] | None = None) -> LoopResult:
    """Run cfg.n_hops hops of the apex-height experiment on ``robot``."""
    ctrl = Controller(cfg)
    robot.reset(initial_flight_state(cfg))
    # The estimate starts from what the robot measures, never from the plant's state; a robot
    # that cannot sample before it is armed (the serial link) starts from the nominal release.
    first_sample = getattr(robot, "first_sample", None)
    ctrl.start(measured_flight_state(cfg, first_sample()) if first_sample else initial_flight_state(cfg),
               robot.t)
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
                    plans[hop].update(ctrl.plan_touchdown(hop, plans[hop]))
                else:
                    plans[hop + 1] = ctrl.plan_flight(hop + 1)
            elif code == pl.EXIT_APEX:
                # a hop is counted (res.steps, hence status.json) and written (steps.csv) together
                with interrupts_deferred():
                    plan = plans.pop(hop)
                    row = _step_row(hop, cfg, robot.hs, plan, prev_plan, prev_foot_x)
                    if hasattr(robot, "step_extras"):
                        row.update(robot.step_extras())
                    prev_plan, prev_foot_x = plan, row["foot_x"]
                    ctrl.on_apex(hop, row, plan)
                    res.steps.append(row)
                    sink.step(row)
                    hop += 1
                    robot.new_hop(hop)
                if on_hop:
                    on_hop(hop - 1, row)
            elif code == pl.EXIT_FELL:
                res.status = "fell"
                res.reason = f"hop {hop}: {pl.FALL_REASONS.get(int(robot.hs[pl.HS_FALL]), 'fell')}"
                if int(robot.hs[pl.HS_FALL]) in (pl.FALL_GAP, pl.FALL_EDGE):
                    res.reason += f" at x = {robot.hs[pl.HS_FOOT_X]:.3f} m"
                break
    except KeyboardInterrupt:
        res.status, res.reason = "interrupted", f"interrupted by the user during hop {hop}"
    clamped = [s["step"] for s in res.steps if s.get("clamped") == 1]
    if res.status == "completed" and clamped:
        res.status = "completed_with_clamps"
        res.reason = f"{clamped_message(cfg, len(clamped))}: hops {_hop_ranges(clamped)}"
    res.sim_time_s = robot.t
    res.wall_s = time.perf_counter() - wall0
    return res
