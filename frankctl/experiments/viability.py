"""`frankctl viability CONFIG`: the viable set of a hop map on a grid, per ground step (issue 25).

The config names the robot (as an experiment config does) and a ``viability:`` section: the
grid of apex states (height above the ground [m], forward speed [m/s]) and of actions (touch-
down angle theta_td [deg], frankctl's sign: negative puts the foot ahead of the hip; take-off
energy change dE [J]), and the ground steps dy (the landing's ground above the take-off's,
[m] or a fraction of L0; a step of dy at every hop: stairs). The hop map is
frankctl.planning.viability's; the files are written by :func:`write`.
"""
from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from frankctl.config.schema import KeyedError as _KeyedError, StrictModel
from frankctl.params import RobotParams
from frankctl.planning import viability as vb

MAX_GRID_POINTS = 2_000_000  # state-action pairs per step: memory and minutes, not hours


class Axis(StrictModel):
    lo: float = Field(..., allow_inf_nan=False)
    hi: float = Field(..., allow_inf_nan=False)
    n: int = Field(..., ge=1, le=2000)

    @model_validator(mode="after")
    def _order(self) -> "Axis":
        if self.n > 1 and not self.hi > self.lo:
            raise ValueError(f"hi = {self.hi} must be above lo = {self.lo} when n > 1")
        return self

    def grid(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.n) if self.n > 1 else np.array([self.lo])


class SlipCfg(StrictModel):
    """The plain SLIP (model: slip); defaults: vibly's demo (computeQ_slip.py)."""

    mass: float = Field(80.0, gt=0, le=1e4, description="[kg]")
    stiffness: float = Field(8200.0, gt=0, le=1e7, description="[N/m]")
    L0: float = Field(1.0, gt=0, le=10, description="[m]")
    g: float = Field(9.81, gt=0, le=100, description="[m/s^2]")


class ViabilityCfg(StrictModel):
    model: Literal["frank_template", "slip"] = Field(
        "frank_template", description="frank_template: FRANK's M_h, W_h, k, L0 on a massless leg with an "
        "idealised thrust (frankctl's template, not the full plant); slip: the plain SLIP of ``slip:``")
    slip: SlipCfg = Field(default_factory=SlipCfg)  # type: ignore[arg-type]  # pydantic fills the defaults
    h_apex: Axis = Field(Axis(lo=0.56, hi=0.75, n=20), description="apex height above the ground [m]")
    xdot: Axis = Field(Axis(lo=0.05, hi=1.0, n=20), description="apex forward speed [m/s]")
    theta_td_deg: Axis = Field(Axis(lo=-30.0, hi=5.0, n=36), description="touch-down angle [deg]")
    dE_J: Axis = Field(Axis(lo=-6.0, hi=6.0, n=7), description="take-off minus touch-down energy [J]")
    steps: list[float] = Field([0.0, 0.05, -0.05], min_length=1, max_length=20,
                               description="ground change per hop (landing minus take-off) [steps_units]")
    steps_units: Literal["m", "L0"] = "m"
    beyond: Literal["outside", "edge"] = Field(
        "outside", description="a next state beyond the grid: not viable (outside), or judged by the grid's "
        "edge points (edge, vibly's rule)")

    @model_validator(mode="after")
    def _size(self) -> "ViabilityCfg":
        n = self.h_apex.n * self.xdot.n * self.theta_td_deg.n * self.dE_J.n
        if n > MAX_GRID_POINTS:
            raise _KeyedError("viability.h_apex.n", self.h_apex.n,
                              f"the grid has {n} state-action pairs; at most {MAX_GRID_POINTS}")
        for i, s in enumerate(self.steps):
            if not math.isfinite(s) or abs(s) > 1.0:
                raise _KeyedError(f"viability.steps.{i}", s, "must be finite, within +-1 (m or L0)")
        return self


class ViabilityConfig(StrictModel):
    robot: RobotParams
    viability: ViabilityCfg = Field(default_factory=ViabilityCfg)  # type: ignore[arg-type]

    def params(self) -> tuple[np.ndarray, float]:
        """(hop-map params, the leg length steps in L0 refer to)."""
        v = self.viability
        if v.model == "slip":
            return vb.slip_params(v.slip.mass, v.slip.stiffness, v.slip.L0, v.slip.g), v.slip.L0
        return vb.frank_params(self.robot), self.robot.L0


def compute(cfg: ViabilityConfig) -> dict:
    """Grids, and per step the hop map and its viable sets (Q_V over the 4-D grid, S_V over the
    2-D states)."""
    v = cfg.viability
    pp, L0 = cfg.params()
    h, xd, th, dE = v.h_apex.grid(), v.xdot.grid(), v.theta_td_deg.grid(), v.dE_J.grid()
    steps_m = [s * (L0 if v.steps_units == "L0" else 1.0) for s in v.steps]
    results: list[dict] = []
    out = dict(h_apex=h, xdot=xd, theta_td_deg=th, dE_J=dE, steps_m=np.array(steps_m), results=results)
    for dy in steps_m:
        t0 = time.perf_counter()
        # alpha from the vertical with the foot ahead positive: minus frankctl's theta_td
        yn, xn, fail = vb.hop_map(h, xd, -np.radians(th), dE, dy, pp)
        q_v, s_v = vb.viable_q([yn, xn], fail, [h, xd], v.beyond)
        results.append(dict(dy=dy, next_h=yn, next_xdot=xn, fail=fail, Q_V=q_v, S_V=s_v,
                                   seconds=time.perf_counter() - t0))
    return out


def summary(res: dict) -> list[dict]:
    """Per step: viable states and pairs (count and share of the grid)."""
    rows = []
    for r in res["results"]:
        rows.append(dict(step_m=r["dy"], viable_states=int(r["S_V"].sum()), states=int(r["S_V"].size),
                         viable_pairs=int(r["Q_V"].sum()), pairs=int(r["Q_V"].size),
                         non_failing_pairs=int((r["fail"] == vb.FAIL_NONE).sum())))
    return rows


def write(res: dict, cfg: ViabilityConfig, out: Path) -> list[Path]:
    """viability.npz (grids; per step k: Q_V_k, S_V_k, fail_k, next_h_k, next_xdot_k), viability.csv
    (one row per state and step: viable, viable actions) and summary.json."""
    out.mkdir(parents=True, exist_ok=True)
    arrays = {k: res[k] for k in ("h_apex", "xdot", "theta_td_deg", "dE_J", "steps_m")}
    for k, r in enumerate(res["results"]):
        arrays.update({f"Q_V_{k}": r["Q_V"], f"S_V_{k}": r["S_V"], f"fail_{k}": r["fail"],
                       f"next_h_{k}": r["next_h"], f"next_xdot_{k}": r["next_xdot"]})
    np.savez_compressed(out / "viability.npz", **arrays)
    with open(out / "viability.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["step_m", "h_apex_m", "xdot_m_s", "viable", "viable_actions", "actions"])
        n_act = len(res["theta_td_deg"]) * len(res["dE_J"])
        for r in res["results"]:
            counts = r["Q_V"].sum(axis=(2, 3))
            for i, hv in enumerate(res["h_apex"]):
                for j, xv in enumerate(res["xdot"]):
                    w.writerow([f"{r['dy']:.6g}", f"{hv:.6g}", f"{xv:.6g}", int(r["S_V"][i, j]),
                                int(counts[i, j]), n_act])
    (out / "summary.json").write_text(json.dumps(
        dict(model=cfg.viability.model, beyond=cfg.viability.beyond, steps=summary(res)), indent=2) + "\n")
    return [out / "viability.npz", out / "viability.csv", out / "summary.json"]
