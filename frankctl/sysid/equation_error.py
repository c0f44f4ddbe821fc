"""Equation-error first estimate: linear least squares on the equations of motion (pure).

Given the states, the model's accelerations are affine in k, gamma, b1, f1, b2, f2, b3, k_p,
K_t, ... (the spec's stance and flight equations). Rather than retyping those equations, the
regressor is read off the project's own generated model: with the fitted parameters set to
zero the acceleration is the known part a0, and one unit of parameter j adds a_j. The states
are Savitzky–Golay estimates from the measured positions (segments.derivatives), the
accelerations Savitzky–Golay second derivatives, and the current at each sample instant the
mean of the held values either side. Whether a parameter really enters linearly is checked on
the data; those that do not (masses, preloads fitted together with their spring, mu, ...) stay
at the prior here and are left to the output-error step.

Errors in the regressors (filtered noisy states) bias this estimate slightly; it is the
starting point of output-error fitting, not the answer.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from frankctl.params import RobotParams
from frankctl.sysid import paramspace as ps
from frankctl.sysid.model import CHANNELS, KIND_FLIGHT, KIND_HELD, KIND_NAMES, KIND_STANCE, accelerations
from frankctl.sysid.segments import Dataset
from frankctl.sysid.uncertainty import Uncertainty, from_jacobian

# Which acceleration equations each kind of sample provides.
EQUATIONS = {KIND_STANCE: (0, 1, 2), KIND_FLIGHT: (0, 2), KIND_HELD: (2,)}


@dataclass
class EEResult:
    names: list[str]                      # estimated here (linear in the accelerations)
    skipped: list[str]                    # fitted parameters left at the prior by this step
    values: dict[str, float]              # estimates of ``names``
    unc: Uncertainty | None
    cond: float                           # of the column-normalised weighted regressor
    rows: dict[str, int] = field(default_factory=dict)     # equation rows per "kind channel"
    sigma: dict[str, float] = field(default_factory=dict)  # residual std per equation [SI/s^2]


def _acc(ds: Dataset, idx: np.ndarray, p: np.ndarray) -> np.ndarray:
    out = np.zeros((len(idx), 3))
    accelerations(ds.kind[idx], ds.q_s[idx], ds.qd[idx], ds.u_leg_mid[idx], ds.u_hip_mid[idx], p, out)
    return out


def _scale(prior: RobotParams, name: str) -> float:
    v = abs(ps.value_of(prior, name))
    return v if v > 0 else 1.0


def _linear_set(ds: Dataset, idx: np.ndarray, prior: RobotParams, names: list[str]) -> list[str]:
    """Greedy: keep each parameter if the accelerations stay affine in the kept set."""
    probe = idx[np.linspace(0, len(idx) - 1, min(len(idx), 200)).astype(int)]
    rng = np.random.default_rng(0)
    kept: list[str] = []
    for name in names:
        trial = kept + [name]
        s = np.array([_scale(prior, n) for n in trial])
        try:
            ok = _affine(ds, probe, prior, trial, s, rng)
        except (ZeroDivisionError, FloatingPointError):
            ok = False  # a parameter that divides (a mass) cannot be zeroed: not linear
        if ok:
            kept = trial
    return kept


def _affine(ds: Dataset, probe: np.ndarray, prior: RobotParams, trial: list[str], s: np.ndarray,
            rng: np.random.Generator) -> bool:
    """Do the model accelerations stay affine in the parameters ``trial`` (checked at two random points)?"""
    with np.errstate(all="ignore"):
        a0 = _acc(ds, probe, ps.vector(prior, {n: 0.0 for n in trial}))
        cols = [(_acc(ds, probe, ps.vector(prior, {**{m: 0.0 for m in trial}, n: s[j]})) - a0) / s[j]
                for j, n in enumerate(trial)]
        for _ in range(2):
            v = s * rng.uniform(0.5, 1.5, len(trial))
            pred = a0 + sum(c * vj for c, vj in zip(cols, v))
            act = _acc(ds, probe, ps.vector(prior, dict(zip(trial, v))))
            tol = 1e-9 * (1 + np.abs(act).max())
            if not (np.all(np.isfinite(act)) and np.allclose(pred, act, rtol=1e-7, atol=tol)):
                return False
    return True


def equation_error(ds: Dataset, use: np.ndarray, prior: RobotParams, fit: list[str]) -> EEResult:
    """Weighted linear least squares over the rows ``use`` (bool mask) of the dataset."""
    idx = np.flatnonzero(use & ds.sg_ok)
    if len(idx) == 0:
        return EEResult([], list(fit), {}, None, np.nan)
    names = _linear_set(ds, idx, prior, list(fit))
    skipped = [n for n in fit if n not in names]
    if not names:
        return EEResult([], skipped, {}, None, np.nan)
    s = np.array([_scale(prior, n) for n in names])
    zero = {n: 0.0 for n in names}
    a0 = _acc(ds, idx, ps.vector(prior, zero))
    cols = [(_acc(ds, idx, ps.vector(prior, {**zero, n: s[j]})) - a0) / s[j] for j, n in enumerate(names)]
    # One row per (sample, equation); z = value / scale is what is solved for.
    A_parts, y_parts, g_parts, seq_parts = [], [], [], []
    groups: list[tuple[int, int]] = []
    for kind, eqs in EQUATIONS.items():
        sel = ds.kind[idx] == kind
        if not sel.any():
            continue
        for c in eqs:
            groups.append((kind, c))
            A_parts.append(np.column_stack([col[sel, c] * s[j] for j, col in enumerate(cols)]))
            y_parts.append(ds.qdd[idx[sel], c] - a0[sel, c])
            g_parts.append(np.full(sel.sum(), len(groups) - 1))
            seq_parts.append(ds.segment[idx[sel]] * 3 + c)
    A, y, g, seq = np.vstack(A_parts), np.concatenate(y_parts), np.concatenate(g_parts), np.concatenate(seq_parts)
    w = np.ones(len(groups))
    z = np.zeros(len(names))
    for _ in range(3):
        # Re-weight each equation by its residual spread: the accelerations of different
        # channels differ in noise by orders of magnitude.
        Aw, yw = A * w[g][:, None], y * w[g]
        cn = np.linalg.norm(Aw, axis=0)
        cn[cn == 0] = 1.0
        z = np.linalg.lstsq(Aw / cn, yw, rcond=None)[0] / cn
        res = y - A @ z
        sig = np.array([np.sqrt(np.mean(res[g == i] ** 2)) for i in range(len(groups))])
        w = 1.0 / np.where(sig > 0, sig, 1.0)
    Aw, rw = A * w[g][:, None], (y - A @ z) * w[g]
    cn = np.linalg.norm(Aw, axis=0)
    live = cn > 0
    cond = float(np.linalg.cond(Aw[:, live] / cn[live])) if live.any() else np.nan
    # Sort by sequence so the autocorrelation check pairs neighbours in time.
    order = np.lexsort((np.arange(len(seq)), seq))
    unc = from_jacobian(Aw[order], -rw[order], len(names), s, z * s, names, groups=seq[order])
    label = {i: f"{KIND_NAMES[k]} {CHANNELS[c]}" for i, (k, c) in enumerate(groups)}
    return EEResult(names=names, skipped=skipped, values={n: float(v) for n, v in zip(names, z * s)}, unc=unc,
                    cond=cond, rows={label[i]: int((g == i).sum()) for i in range(len(groups))},
                    sigma={label[i]: float(sig[i]) for i in range(len(groups))})
