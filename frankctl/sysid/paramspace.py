"""Which robot parameters can be fitted, their bounds, and where each one acts (pure)."""
from __future__ import annotations

import math

import numpy as np

from frankctl.params import RobotParams
from frankctl.sysid.model import CHANNELS, KIND_FLIGHT, KIND_HELD, KIND_NAMES, KIND_STANCE, accelerations

# Table I's identified quantities: the default --fit.
DEFAULT_FIT = ("k", "gamma", "b1", "f1", "b2", "f2", "b3")


def numeric_fields() -> list[str]:
    return [n for n, f in RobotParams.model_fields.items() if f.annotation in (float, float | None)]


def lower_bound(name: str) -> float:
    """Physical lower bound of a parameter from the schema (gt/ge 0), else -inf."""
    for m in RobotParams.model_fields[name].metadata:
        lo = getattr(m, "gt", None)
        if lo is not None:
            return float(lo)
        lo = getattr(m, "ge", None)
        if lo is not None:
            return float(lo)
    return -math.inf


def value_of(p: RobotParams, name: str) -> float:
    return p.d_l_value if name == "d_l" else float(getattr(p, name))


def with_values(prior: RobotParams, values: dict[str, float]) -> RobotParams:
    """prior with some values replaced, validated (the schema's bounds apply)."""
    data = prior.model_dump()
    data.update({k: float(v) for k, v in values.items()})
    return RobotParams.model_validate(data)


def vector(prior: RobotParams, values: dict[str, float]) -> np.ndarray:
    """The compiled parameter vector with some values replaced; derived entries follow
    (M_h, W_h from m_s, m_B, g; d_l from L0 when it defaults). No validation: this is the
    optimiser's inner loop."""
    return prior.model_copy(update={k: float(v) for k, v in values.items()}).to_array()


def _probe_states() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    # Generic states with every rate, force and current non-zero, both signs.
    q = np.array([[0.05, 0.50, 0.03], [-0.04, 0.52, 0.05], [0.02, 0.48, 0.01]])
    qd = np.array([[0.6, 0.3, 0.2], [-0.5, -0.4, -0.3], [0.2, -0.1, 0.4]])
    ul = np.array([2.0, -1.0, 4.0])
    uh = np.array([0.5, -0.7, 0.2])
    return q, qd, ul, uh, np.zeros((3, 3))


def influence(prior: RobotParams, name: str) -> set[tuple[int, int]]:
    """(kind, channel) pairs whose model acceleration changes with ``name``."""
    q, qd, ul, uh, out = _probe_states()
    v = value_of(prior, name)
    dv = 0.1 * abs(v) if v != 0 else 0.1
    found: set[tuple[int, int]] = set()
    for kind in (KIND_FLIGHT, KIND_STANCE, KIND_HELD):
        kk = np.full(3, kind, dtype=np.int64)
        a0, a1 = np.zeros((3, 3)), np.zeros((3, 3))
        accelerations(kk, q, qd, ul, uh, vector(prior, {}), a0)
        accelerations(kk, q, qd, ul, uh, vector(prior, {name: v + dv}), a1)
        for c in range(3):
            if np.any(np.abs(a1[:, c] - a0[:, c]) > 1e-12 * (1.0 + np.abs(a0[:, c]))):
                found.add((kind, c))
    return found


def describe(pairs: set[tuple[int, int]]) -> str:
    return ", ".join(f"{KIND_NAMES[k]} {CHANNELS[c]}" for k, c in sorted(pairs)) or "nothing"
