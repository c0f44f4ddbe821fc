"""What each kind of experiment plans in each hop: one component per kind behind one interface.

The hop loop (experiments/loop.py) calls ``plan_flight`` at take-off (or the start) for the
coming stance, ``plan_touchdown`` at its detected touch-down, and ``on_apex`` with the finished
hop's row. Components fill the controller's arrays (``ctrl.est``, ``ctrl.ref``) and return what
steps.csv logs of the plan. The touch-down law and the adaptation are components of their own
(``TouchdownLaw``, ``control.adaptation.Adaptation``), so no planner branches on either.
"""
from __future__ import annotations

import math
from typing import Protocol

from frankctl import layout as lay
from frankctl.control.adaptation import Adaptation
from frankctl.control.pfl import pfl_terms
from frankctl.control.touchdown import theta_td_raibert
from frankctl.estimation import pack
from frankctl.model.hybrid import FLIGHT, STANCE
from frankctl.planning.apex import PLAN_CLAMPED, PLAN_NO_TOUCHDOWN, PLAN_OK, plan_apex
from frankctl.control.reference import R_LEN
from frankctl.planning.hop import plan_at_takeoff_speed, plan_at_touchdown, plan_for_theta
from frankctl.planning.step_length import plan_step_length, touchdown_prediction


class HopPlanner(Protocol):
    def plan_flight(self, ctrl, hop: int) -> dict: ...

    def plan_touchdown(self, ctrl, hop: int, plan: dict) -> dict: ...

    def on_apex(self, ctrl, hop: int, row: dict, plan: dict) -> None: ...


# ---------------------------------------------------------------------------- touch-down laws

def eq6(ctrl, xdot_target: float) -> float:
    """Paper eq. 6 for the coming touch-down from the estimated hip speed [rad]."""
    cg = ctrl.cg
    return theta_td_raibert(cg[lay.CG_THETA0], cg[lay.CG_K_RAIBERT], xdot_target, ctrl.est[lay.E_XD],
                            cg[lay.CG_TH_MIN], cg[lay.CG_TH_MAX])


class RaibertLaw:
    """Paper eq. 6 at the estimated take-off speed, against the hop's commanded speed."""

    def plan(self, ctrl, h_target: float, xdot_target: float) -> tuple:
        th = eq6(ctrl, xdot_target)
        ctrl.dLa, status, ctrl.slope, _, _ = plan_for_theta(ctrl.est, ctrl.ref, ctrl.cg, ctrl.p, th, h_target,
                                                            ctrl.dLa, ctrl.slope, False)
        return th, status, math.nan


class ModelSpeedLaw:
    """The touch-down angle whose planned stance ends at the commanded apex speed (one step ahead).

    Warm-started from the last hop: eq. 6 plus the offset the law ended at, and its speed slope."""

    def __init__(self):
        self.offset = 0.0  # [rad] last theta_TD minus eq. 6's
        self.vslope = 0.0  # [m/s per rad] d(apex speed)/d(theta_TD) at the last solution

    def plan(self, ctrl, h_target: float, xdot_target: float) -> tuple:
        th6 = eq6(ctrl, xdot_target)
        th, ctrl.dLa, status, ctrl.slope, _, xd_pred, vslope = plan_at_takeoff_speed(
            ctrl.est, ctrl.ref, ctrl.cg, ctrl.p, h_target, xdot_target, th6 + self.offset, ctrl.dLa, ctrl.slope,
            self.vslope)
        if xd_pred == xd_pred:
            self.offset, self.vslope = th - th6, vslope
        return th, status, xd_pred


TOUCHDOWN_LAWS = {"raibert": RaibertLaw, "model": ModelSpeedLaw}


# ---------------------------------------------------------------------------- experiment kinds

def plan_status(plan: dict) -> int:
    """The worse of a hop's take-off plan and touch-down re-plan statuses (steps.csv plan_status)."""
    return max(plan.get("status_to", 0), plan.get("status_td", 0))


def _clamped(plan: dict) -> bool:
    return plan_status(plan) == PLAN_CLAMPED


class ApexHeightPlanner:
    """Sec. IV: the apex plan made in flight, re-planned at the measured touch-down.

    Adaptation learns from each apex as the controller's estimator saw it (its E_APEX_*
    entries; a simulation's steps.csv holds the plant's truth, which no robot has), at the
    touch-down that follows, so the re-plan of that very stance already aims at the updated
    target; the speed target, fixed with the touch-down angle, follows from the next flight.
    """

    def __init__(self, cfg, adaptation: Adaptation, law):
        self.cfg, self.adapt, self.law = cfg, adaptation, law
        self.prev: dict | None = None  # the plan of the stance before the current one
        self.apex_t = -math.inf         # time of the last apex learnt from [s]

    def plan_flight(self, ctrl, hop: int) -> dict:
        cfg = self.cfg
        h_plan = self.adapt.target("h", cfg.h_cmd(hop))
        xdot_plan = self.adapt.target("xdot", cfg.xdot_cmd(hop))
        # the flight servo's guess of the next angle (planning.apex) follows the commanded speed
        ctrl.cg[lay.CG_XDOT_R] = xdot_plan
        th, status, xd_pred = self.law.plan(ctrl, h_plan, xdot_plan)
        return dict(theta_td_cmd=th, status_to=int(status), h_plan=h_plan, xdot_plan=xdot_plan, xdot_pred=xd_pred)

    def plan_touchdown(self, ctrl, hop: int, plan: dict) -> dict:
        est = ctrl.est
        prev, self.prev = self.prev, plan
        # an unreachable command's miss says nothing about the model
        new_apex = est[lay.E_APEX_T] > self.apex_t  # one flight since the last touch-down: its apex
        if new_apex:
            self.apex_t = est[lay.E_APEX_T]
        if prev is not None and new_apex and not _clamped(prev):
            self.adapt.record("h", self.cfg.h_cmd(hop - 1), est[lay.E_APEX_Y], prev["h_plan"],
                              prev.get("ld_td", math.nan))
            self.adapt.record("xdot", self.cfg.xdot_cmd(hop - 1), est[lay.E_APEX_XD], prev["xdot_plan"])
        if not self.cfg.planner.replan_at_touchdown:
            est[lay.E_TTD] = est[lay.E_T]
            return {}
        # the leg's speed at this touch-down (adaptation.touchdown_speed fits the apex on it)
        ld_td = est[lay.E_LD]
        h_plan = self.adapt.target("h", self.cfg.h_cmd(hop), ld_td)
        # what the settled-foot re-plan needs of the touch-down plan (the reference keeps its start)
        Xs = pack(est, STANCE)
        self.td = (Xs, est[lay.E_FOOTX], h_plan)
        ctrl.dLa, status, ctrl.slope = plan_at_touchdown(est, ctrl.ref, ctrl.cg, ctrl.p, h_plan, ctrl.dLa,
                                                         ctrl.slope)
        return dict(status_td=int(status), h_plan=h_plan, ld_td=ld_td)

    def plan_settled(self, ctrl, hop: int, plan: dict) -> dict:
        """The thrust re-solved from the same touch-down state, on the foot height measured once the
        foot has settled (planner.replan_settled_s).

        On a compliant ground the foot sinks and rebounds for milliseconds after the contact, so
        the height the touch-down read (the foot's at the contact sample) is not where it leaves
        the ground: on the MuJoCo plant 2.1 +- 0.3 mm under the surface against 1.0 +- 0.1 mm at
        take-off, and the planned take-off height errs by the difference (docs/mujoco.md). The
        reference keeps its start, time base and blend (the same touch-down state), so its past is
        unchanged and only the thrust, centred on the compression bottom, moves.
        """
        td = getattr(self, "td", None)
        if td is None or not self.cfg.planner.replan_at_touchdown:
            return {}
        Xs, foot_x, h_plan = td
        est = ctrl.est
        foot_y = est[lay.E_FOOTY_SETTLED]
        _, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], ctrl.cg, ctrl.p)
        ctrl.dLa, status, ctrl.slope = plan_apex(ctrl.ref, Xs, foot_x, foot_y, h_plan, ctrl.dLa, ctrl.slope,
                                                 Ldd, Lddd, ctrl.cg, ctrl.p)
        est[lay.E_FOOTY] = foot_y
        return dict(status_td=int(status), foot_y_settled=foot_y)

    def on_apex(self, ctrl, hop: int, row: dict, plan: dict) -> None:
        pass


class StepLengthPlanner:
    """Sec. V: eq. 6, the reachable grid and the refinement at take-off, re-planned at touch-down."""

    def __init__(self, cfg, adaptation: Adaptation):
        self.cfg, self.adapt = cfg, adaptation
        self.sl_plan = None  # the plan of the coming or current stance
        self.foot_x_est = math.nan  # the estimated foothold of the last stance [m]
        self.prev_plan: dict | None = None  # the plan of the stance before the current one

    def plan_flight(self, ctrl, hop: int) -> dict:
        est = ctrl.est
        S_plan = self.adapt.target("S", self.cfg.step_length_cmd(hop + 1))
        th, Xs, foot_x, _, ok = touchdown_prediction(pack(est, FLIGHT), est[lay.E_FOOTY], ctrl.cg, ctrl.p)
        est[lay.E_THTD_CMD] = th
        info = dict(theta_td_cmd=th, status_to=PLAN_OK if ok else PLAN_NO_TOUCHDOWN, S_plan=S_plan, xdot_plan=self.cfg.touchdown.xdot_r)
        if ok:
            self.sl_plan = self._plan(ctrl, Xs, foot_x, est[lay.E_FOOTY], S_plan, None)
            info.update(sl_plan=self.sl_plan, grid_ms=self.sl_plan.grid_ms, refine_ms=self.sl_plan.refine_ms)
        return info

    def plan_touchdown(self, ctrl, hop: int, plan: dict) -> dict:
        est = ctrl.est
        est[lay.E_TTD] = est[lay.E_T]
        self._learn_last_step(est, hop, plan)
        if not self.cfg.planner.replan_at_touchdown:
            return {}
        ld_td = est[lay.E_LD]  # the leg's speed at this touch-down (adaptation.touchdown_speed fits the step on it)
        S_plan = self.adapt.target("S", self.cfg.step_length_cmd(hop + 1), ld_td)
        self.sl_plan = self._plan(ctrl, pack(est, STANCE), est[lay.E_FOOTX], est[lay.E_FOOTY], S_plan, self.sl_plan)
        return dict(sl_plan=self.sl_plan, S_plan=S_plan, ld_td=ld_td)

    def on_apex(self, ctrl, hop: int, row: dict, plan: dict) -> None:
        pass

    def _learn_last_step(self, est, hop: int, plan: dict) -> None:
        """The step into this foothold, as the controller estimated the two footholds, is what
        the previous stance's plan achieved: learn from it before re-planning the next one."""
        foot_prev, self.foot_x_est = self.foot_x_est, est[lay.E_FOOTX]
        prev, self.prev_plan = self.prev_plan, plan
        if prev is not None and prev.get("sl_plan") is not None and prev["sl_plan"].feasible:
            self.adapt.record("S", self._step_cmd(prev, hop), self.foot_x_est - foot_prev,
                              prev["S_plan"], prev.get("ld_td", math.nan))

    def _step_cmd(self, prev: dict, hop: int) -> float:
        """The step [m] the previous stance was commanded (kind: step_length: the config's list)."""
        return self.cfg.step_length_cmd(hop)

    def _plan(self, ctrl, Xs, foot_x, foot_y, S_ref, warm):
        _, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], ctrl.cg, ctrl.p)
        return plan_step_length(Xs, foot_x, foot_y, S_ref, ctrl.cg, ctrl.p, ctrl.ref[:R_LEN], Ldd_td=Ldd,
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


class BaselinePlanner:
    """Fig. 2's baseline: eq. 6 in flight, a thrust amplitude from the apex errors at touch-down.

    Like the PFL planners it learns from each apex as the controller's estimator saw it
    (E_APEX_Y), at the touch-down that follows: steps.csv's h_apex is the plant's truth, which
    the robot's controller never has.
    """

    def __init__(self, cfg):
        self.cfg = cfg
        self.tuner = BaselineTuner(cfg.controller.baseline)
        self.apex_t = -math.inf  # time of the last estimated apex learnt from [s]

    def plan_flight(self, ctrl, hop: int) -> dict:
        xdot = self.cfg.xdot_cmd(hop)
        ctrl.est[lay.E_THTD_CMD] = th = eq6(ctrl, xdot)
        return dict(theta_td_cmd=th, status_to=0, xdot_plan=xdot, h_plan=self.cfg.h_cmd(hop))

    def plan_touchdown(self, ctrl, hop: int, plan: dict) -> dict:
        est = ctrl.est
        est[lay.E_TTD] = est[lay.E_T]
        if est[lay.E_APEX_T] > self.apex_t:  # one flight since the last touch-down: hop - 1's apex
            self.apex_t = est[lay.E_APEX_T]
            self.tuner.record(self.cfg.h_cmd(hop - 1) - est[lay.E_APEX_Y])
        est[lay.E_THRUST_A] = self.tuner.amplitude(self.cfg.h_cmd(hop))
        return {}

    def on_apex(self, ctrl, hop: int, row: dict, plan: dict) -> None:
        pass


def make_planner(cfg) -> HopPlanner:
    """The component for cfg's kind of experiment, with its touch-down law and adaptation."""
    if cfg.controller.kind == "baseline":
        return BaselinePlanner(cfg)
    a = cfg.adaptation
    frac = a.max_correction_pct / 100.0
    if cfg.kind == "foothold":
        from frankctl.experiments.foothold import FootholdPlanner

        return FootholdPlanner(cfg, Adaptation(a.kind, a.gain, a.forgetting, {"S": frac * 0.3}))
    if cfg.kind == "step_length":
        S_max = max(cfg.commands.step_length)
        return StepLengthPlanner(cfg, Adaptation(a.kind, a.gain, a.forgetting, {"S": frac * S_max},
                                                 ("S",) if a.touchdown_speed else ()))
    clearance = max(h - cfg.robot.L0 for h in cfg.commands.h_apex)
    channels = {"h": frac * clearance}
    if a.speed:
        channels["xdot"] = frac * max(abs(v) for v in (cfg.commands.xdot or [cfg.touchdown.xdot_r]))
    return ApexHeightPlanner(cfg, Adaptation(a.kind, a.gain, a.forgetting, channels,
                                             ("h",) if a.touchdown_speed else ()),
                             TOUCHDOWN_LAWS[cfg.touchdown_law]())
