"""The foothold task (``kind: foothold``, issue 25): land each foot on the next foothold.

The footholds are ``commands.footholds`` (x [m]) or, by default, the centre of every stone of
the terrain (a flat segment shorter than 1 m), in order; with ``commands.foothold_step`` the
sequence of stone centres from x = 0 whose steps stay in ``commands.foothold_step_range`` and
are nearest the nominal step (terrain.pick_stones). The first landing, from the release, is foothold 0: no target. Each stance's policy is the step-length planner's (paper
Sec. V, frankctl/planning/step_length.py) for the step S = x_target - x_foot, from the predicted
foothold in flight and from the estimated one at touch-down.

``planner.terrain``: ``sighted`` plans the flight down to the target's ground height (the
reachable grid's landing height, layout.CG_LAND_DY, and the flight prediction to the coming
touch-down); ``blind`` assumes the ground of the foothold it stands on (the paper's planner).
``planner.horizon``: 1 takes, on the step's level set, the apex speed nearest touchdown.xdot_r
(the paper's Sec. V rule); 2 and 3 choose the point of the level set from which the next one or
two steps stay reachable, with a floor on the apex clearance (frankctl's look-ahead,
planning/lookahead.py). A sighted planner looks ahead over the terrain's footholds and heights;
a blind one over the footholds' x only, each at the height it stands on.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from frankctl import layout as lay
from frankctl.estimation import pack
from frankctl.experiments.planners import StepLengthPlanner
from frankctl.planning.apex import PLAN_NO_TOUCHDOWN, PLAN_OK
from frankctl.model.hybrid import FLIGHT, STANCE
from frankctl.control.pfl import pfl_terms
from frankctl.control.reference import R_LEN
from frankctl.planning.lookahead import Foothold, plan_step_lookahead
from frankctl.planning.slip import SLIP_NODES, SLIP_ORDER, SLIP_T_SUB
from frankctl.planning.step_length import GRID_SHAPE, _plan_compiled, touchdown_prediction
from frankctl.terrain import foothold_targets


class FootholdPlanner(StepLengthPlanner):
    def __init__(self, cfg, adaptation):
        super().__init__(cfg, adaptation)
        self.seg = cfg.terrain.segments(cfg.robot.L0, cfg.seed)
        self.targets = foothold_targets(cfg)
        self.sighted = cfg.planner.terrain == "sighted"
        self.horizon = cfg.planner.horizon
        self.look = None  # the look-ahead's choice for the coming or current stance

    def target(self, k: int) -> tuple[float, float]:
        """(x, ground height) of foothold k (k >= 1); the last one repeats past the end."""
        row = self.targets[min(max(k - 1, 0), len(self.targets) - 1)]
        return float(row[0]), float(row[1])

    def _aim(self, ctrl, hop: int, foot_x: float, foot_y: float) -> float:
        """The step from foothold ``hop`` (at foot_x, foot_y) to the next target; sets the plan's
        landing height and apex-speed aim in ctrl.cg. Returns S [m]."""
        x_t, y_t = self.target(hop + 1)
        ctrl.cg[lay.CG_LAND_DY] = (y_t - foot_y) if self.sighted and math.isfinite(y_t) else 0.0
        return x_t - foot_x

    def ahead(self, hop: int, foot_x: float, foot_y: float) -> list[Foothold]:
        """The footholds after ``hop`` the look-ahead plans over: sighted, with their heights and
        the highest ground before each; blind, every one at foot_y (all it knows)."""
        out, x_prev = [], foot_x
        # past the last foothold there is nothing to look ahead to (target() repeats the last)
        for k in range(hop + 1, max(min(hop + 1 + self.horizon, len(self.targets) + 1), hop + 2)):
            x, y = self.target(k)
            if self.sighted and math.isfinite(y):
                out.append(Foothold(x, y, max(y, _highest(self.seg, x_prev, x))))
            else:
                out.append(Foothold(x, foot_y, foot_y))
            x_prev = x
        return out

    def _plan_ahead(self, ctrl, hop, Xs, foot_x, foot_y, S_plan, warm):
        """Horizon 1: the paper's plan; 2, 3: the look-ahead's, re-planned warm when it still serves."""
        if self.horizon == 1:
            self.look = None
            return self._plan(ctrl, Xs, foot_x, foot_y, S_plan, warm)
        _, _, Ldd, Lddd = pfl_terms(Xs[0], Xs[1], Xs[2], Xs[3], Xs[4], Xs[5], ctrl.cg, ctrl.p)
        ref = ctrl.ref[:R_LEN]
        if warm is not None:
            t0 = time.perf_counter()
            plan = _plan_compiled(Xs, foot_x, foot_y, S_plan, ctrl.cg, ctrl.p, ref, Ldd, Lddd, GRID_SHAPE,
                                  SLIP_ORDER, SLIP_T_SUB, SLIP_NODES, warm)
            if plan is not None:
                return plan
            spent = 1e3 * (time.perf_counter() - t0)
        else:
            spent = 0.0
        # the look-ahead counts the foothold this stance lands on first, at the height it plans for
        ahead = self.ahead(hop, foot_x, foot_y)
        plan, self.look = plan_step_lookahead(Xs, foot_x, foot_y, S_plan, ctrl.cg, ctrl.p, ref, ahead,
                                              self.horizon, Ldd_td=Ldd, Lddd_td=Lddd)
        return replace(plan, refine_ms=plan.refine_ms + spent) if spent else plan

    def plan_flight(self, ctrl, hop: int) -> dict:
        est = ctrl.est
        ground = est[lay.E_FOOTY]
        if self.sighted and hop >= 1:
            ground = self.target(hop)[1]
        th, Xs, foot_x, _, ok = touchdown_prediction(pack(est, FLIGHT), ground, ctrl.cg, ctrl.p)
        est[lay.E_THTD_CMD] = th
        info = dict(theta_td_cmd=th, status_to=PLAN_OK if ok else PLAN_NO_TOUCHDOWN, xdot_plan=ctrl.cg[lay.CG_XDOT_R])
        if ok:
            S_cmd = self._aim(ctrl, hop, foot_x, ground)
            S_plan = self.adapt.target("S", S_cmd)
            plan = self._plan_ahead(ctrl, hop, Xs, foot_x, ground, S_plan, None)
            self.sl_plan = plan
            info.update(sl_plan=plan, S_cmd=S_cmd, S_plan=S_plan, grid_ms=plan.grid_ms,
                        refine_ms=plan.refine_ms, **self._look_columns(ctrl))
        return info

    def plan_touchdown(self, ctrl, hop: int, plan: dict) -> dict:
        est = ctrl.est
        est[lay.E_TTD] = est[lay.E_T]
        self._learn_last_step(est, hop, plan)
        if not self.cfg.planner.replan_at_touchdown:
            return {}
        S_cmd = self._aim(ctrl, hop, est[lay.E_FOOTX], est[lay.E_FOOTY])
        S_plan = self.adapt.target("S", S_cmd)
        self.sl_plan = self._plan_ahead(ctrl, hop, pack(est, STANCE), est[lay.E_FOOTX], est[lay.E_FOOTY], S_plan,
                                        self.sl_plan)
        return dict(sl_plan=self.sl_plan, S_cmd=S_cmd, S_plan=S_plan, **self._look_columns(ctrl))

    def _step_cmd(self, prev: dict, hop: int) -> float:
        """The step [m] the previous stance's foothold asked for (recorded with its plan)."""
        return prev.get("S_cmd", math.nan)

    def _look_columns(self, ctrl) -> dict:
        """steps.csv's xdot_plan: horizon 1 aims at xdot_r; the look-ahead at its chosen apex speed."""
        if self.look is None or self.sl_plan is None:
            return dict(xdot_plan=ctrl.cg[lay.CG_XDOT_R])
        return dict(xdot_plan=self.sl_plan.xd_apex, lookahead_margin=self.look.margin,
                    apex_clearance=self.look.clearance)

    def on_apex(self, ctrl, hop: int, row: dict, plan: dict) -> None:
        row.update(self.foothold_columns(hop, row["foot_x"]))

    def foothold_columns(self, hop: int, foot_x: float) -> dict:
        """steps.csv's foothold columns of the foot that landed at foothold ``hop``."""
        if hop < 1:
            return dict(foothold_x=math.nan, foothold_error=math.nan, on_stone=math.nan)
        x_t, _ = self.target(hop)
        on = _same_segment(self.seg, x_t, foot_x)
        return dict(foothold_x=x_t, foothold_error=foot_x - x_t, on_stone=int(on))


def _highest(seg: np.ndarray, a: float, b: float) -> float:
    """The highest ground [m] of the segments over the open interval (a, b) [m]; -inf if none."""
    over = (seg[:, 0] < b) & (seg[:, 1] > a)
    return float(seg[over, 2:].max()) if over.any() else -math.inf


def _same_segment(seg: np.ndarray, a: float, b: float) -> bool:
    for x0, x1, _, _ in seg:
        if x0 <= a <= x1:
            return x0 <= b <= x1
    return False
