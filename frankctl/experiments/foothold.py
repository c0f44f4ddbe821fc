"""The foothold task (``kind: foothold``, issue 25): land each foot on the next foothold.

The footholds are ``commands.footholds`` (x [m]) or, by default, the centre of every stone of
the terrain (a flat segment shorter than 1 m), in order; with ``commands.foothold_step`` the
stone whose centre is nearest one nominal step ahead of the last pick, from x = 0
(terrain.foothold_targets). The first landing, from the release, is foothold 0: no target. Each stance's policy is the step-length planner's (paper
Sec. V, frankctl/planning/step_length.py) for the step S = x_target - x_foot, from the predicted
foothold in flight and from the estimated one at touch-down.

``planner.terrain``: ``sighted`` plans the flight down to the target's ground height (the
reachable grid's landing height, layout.CG_LAND_DY, and the flight prediction to the coming
touch-down); ``blind`` assumes the ground of the foothold it stands on (the paper's planner).
``planner.horizon``: 1 aims each hop's apex speed at touchdown.xdot_r (the paper's Sec. V rule:
on the step's level set, the apex speed nearest xdot_r); 2 aims it at the speed the step after
the next one asks for, S_next / T_hop (T_hop the last touch-down to touch-down time), so that
the next step is planned from a speed that suits it (before two touch-downs are timed, T_hop is
the mean step, or commands.foothold_step, over xdot_r): frankctl's heuristic look-ahead, one
step further, not a search over two stances' reachable sets.
"""
from __future__ import annotations

import math

import numpy as np

from frankctl import layout as lay
from frankctl.estimation import pack
from frankctl.experiments.planners import StepLengthPlanner
from frankctl.model.hybrid import FLIGHT, STANCE
from frankctl.planning.step_length import touchdown_prediction
from frankctl.terrain import foothold_targets

XDOT_MIN, XDOT_MAX = 0.25, 0.65  # horizon 2: faster hops fly lower (the step planner leaves the apex height free) [m/s]


class FootholdPlanner(StepLengthPlanner):
    def __init__(self, cfg, adaptation):
        super().__init__(cfg, adaptation)
        self.seg = cfg.terrain.segments(cfg.robot.L0, cfg.seed)
        self.targets = foothold_targets(cfg)
        self.sighted = cfg.planner.terrain == "sighted"
        self.horizon = cfg.planner.horizon
        self.t_td_prev = math.nan
        # before two touch-downs have been timed: the hop time of the mean step at xdot_r
        gaps = np.diff(self.targets[:, 0]) if len(self.targets) > 1 else np.array([0.2])
        self.T_hop = float(cfg.commands.foothold_step or np.mean(gaps)) / cfg.touchdown.xdot_r

    def target(self, k: int) -> tuple[float, float]:
        """(x, ground height) of foothold k (k >= 1); the last one repeats past the end."""
        row = self.targets[min(max(k - 1, 0), len(self.targets) - 1)]
        return float(row[0]), float(row[1])

    def _aim(self, ctrl, hop: int, foot_x: float, foot_y: float) -> float:
        """The step from foothold ``hop`` (at foot_x, foot_y) to the next target; sets the plan's
        landing height and apex-speed aim in ctrl.cg. Returns S [m]."""
        x_t, y_t = self.target(hop + 1)
        ctrl.cg[lay.CG_LAND_DY] = (y_t - foot_y) if self.sighted and math.isfinite(y_t) else 0.0
        xd_r = self.cfg.touchdown.xdot_r
        if self.horizon == 2:
            x_n, _ = self.target(hop + 2)
            xd_r = min(max((x_n - x_t) / self.T_hop, XDOT_MIN), XDOT_MAX)
        ctrl.cg[lay.CG_XDOT_R] = xd_r
        return x_t - foot_x

    def plan_flight(self, ctrl, hop: int) -> dict:
        est = ctrl.est
        ground = est[lay.E_FOOTY]
        if self.sighted and hop >= 1:
            ground = self.target(hop)[1]
        th, Xs, foot_x, _, ok = touchdown_prediction(pack(est, FLIGHT), ground, ctrl.cg, ctrl.p)
        est[lay.E_THTD_CMD] = th
        info = dict(theta_td_cmd=th, status_to=0 if ok else 3, xdot_plan=ctrl.cg[lay.CG_XDOT_R])
        if ok:
            S_cmd = self._aim(ctrl, hop, foot_x, ground)
            S_plan = self.adapt.target("S", S_cmd)
            plan = self._plan(ctrl, Xs, foot_x, ground, S_plan, None)
            self.sl_plan = plan
            info.update(sl_plan=plan, S_cmd=S_cmd, S_plan=S_plan, grid_ms=plan.grid_ms,
                        refine_ms=plan.refine_ms, xdot_plan=ctrl.cg[lay.CG_XDOT_R])
        return info

    def plan_touchdown(self, ctrl, hop: int, plan: dict) -> dict:
        est = ctrl.est
        est[lay.E_TTD] = est[lay.E_T]
        if math.isfinite(self.t_td_prev):
            self.T_hop = est[lay.E_TTD] - self.t_td_prev
        self.t_td_prev = est[lay.E_TTD]
        foot_prev, self.foot_x_est = self.foot_x_est, est[lay.E_FOOTX]
        prev, self.prev_plan = self.prev_plan, plan
        if prev is not None and prev.get("sl_plan") is not None and prev["sl_plan"].feasible:
            self.adapt.record("S", prev.get("S_cmd", math.nan), self.foot_x_est - foot_prev, prev["S_plan"])
        if not self.cfg.planner.replan_at_touchdown:
            return {}
        S_cmd = self._aim(ctrl, hop, est[lay.E_FOOTX], est[lay.E_FOOTY])
        S_plan = self.adapt.target("S", S_cmd)
        self.sl_plan = self._plan(ctrl, pack(est, STANCE), est[lay.E_FOOTX], est[lay.E_FOOTY], S_plan, self.sl_plan)
        return dict(sl_plan=self.sl_plan, S_cmd=S_cmd, S_plan=S_plan, xdot_plan=ctrl.cg[lay.CG_XDOT_R])

    def on_apex(self, ctrl, hop: int, row: dict, plan: dict) -> None:
        row.update(self.foothold_columns(hop, row["foot_x"]))

    def foothold_columns(self, hop: int, foot_x: float) -> dict:
        """steps.csv's foothold columns of the foot that landed at foothold ``hop``."""
        if hop < 1:
            return dict(foothold_x=math.nan, foothold_error=math.nan, on_stone=math.nan)
        x_t, _ = self.target(hop)
        on = _same_segment(self.seg, x_t, foot_x)
        return dict(foothold_x=x_t, foothold_error=foot_x - x_t, on_stone=int(on))


def _same_segment(seg: np.ndarray, a: float, b: float) -> bool:
    for x0, x1, _, _ in seg:
        if x0 <= a <= x1:
            return x0 <= b <= x1
    return False
