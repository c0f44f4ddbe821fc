"""Standard errors, intervals, correlations and identifiability from a fit's Jacobian (pure).

The residuals handed in are already weighted (each divided by its channel's noise level), so
the Gauss–Newton information is JᵀJ and the covariance of the estimates is s²·(JᵀJ)⁻¹ with
s² = Σr²/(n − p), the reduced chi-square: if the weights were right, s² ≈ 1; if not, s² corrects
their overall scale. Columns beyond the first ``n_phys`` are nuisance parameters (the chunks'
initial states); taking the physical block of the full inverse projects them out, so the
physical parameters' errors include what the unknown initial states cost. A residual sequence
that is not white (model error, quantisation of slow motion) carries less information than its
length suggests; the covariance is inflated by the AR(1) factor (1+ρ)/(1−ρ) of the residuals'
lag-1 autocorrelation ρ when it is positive.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy import stats

CORR_WARN = 0.95
REL_SE_WARN = 0.5
COND_WARN = 1e3


@dataclass
class Uncertainty:
    names: list[str]
    estimate: np.ndarray
    se: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    corr: np.ndarray
    cond: float               # of the column-normalised Jacobian, nuisance projected out
    n: int                    # residuals
    dof: int
    s2: float                 # reduced chi-square of the weighted residuals
    rho1: float               # lag-1 autocorrelation of the residuals
    inflation: float          # variance factor applied for it (>= 1)
    level: float = 0.95
    warnings: list[str] = field(default_factory=list)

    def rows(self) -> list[dict]:
        return [{"name": n, "estimate": float(e), "se": float(s), "ci_low": float(lo), "ci_high": float(hi)}
                for n, e, s, lo, hi in zip(self.names, self.estimate, self.se, self.ci_low, self.ci_high)]


def lag1_autocorrelation(r: np.ndarray, groups: np.ndarray | None) -> float:
    """Pooled lag-1 autocorrelation, pairs only within a group (a time-contiguous sequence)."""
    if len(r) < 3:
        return 0.0
    same = np.ones(len(r) - 1, dtype=bool) if groups is None else groups[1:] == groups[:-1]
    den = float(np.dot(r, r))
    return float(np.dot(r[1:][same], r[:-1][same]) / den) if den > 0 else 0.0


def from_jacobian(J, r: np.ndarray, n_phys: int, scales: np.ndarray, estimate: np.ndarray,
                  names: list[str], groups: np.ndarray | None = None, level: float = 0.95,
                  autocorrelation: bool = True) -> Uncertainty:
    """Uncertainty of ``estimate`` (physical units) from the weighted-residual Jacobian J.

    J's columns are derivatives with respect to the scaled variables z (value = z * scale)
    for the first n_phys columns; further columns are nuisance parameters.
    """
    n, p_total = J.shape
    F = (J.T @ J).toarray() if sparse.issparse(J) else np.asarray(J.T @ J)
    F = 0.5 * (F + F.T)
    dof = max(1, n - p_total)
    s2 = float(np.dot(r, r)) / dof
    warnings: list[str] = []
    col_norm = np.sqrt(np.clip(np.diag(F), 0.0, None))
    dead = col_norm[:n_phys] <= 1e-12 * max(1.0, float(col_norm.max(initial=0.0)))
    for i in np.flatnonzero(dead):
        warnings.append(f"{names[i]}: the data does not excite it (no sensitivity at all); it cannot be identified")
    # Normalise columns so the inverse is well scaled, then undo it.
    d = np.where(col_norm > 0, 1.0 / np.where(col_norm > 0, col_norm, 1.0), 0.0)
    Fn = F * d[:, None] * d[None, :]
    w, V = np.linalg.eigh(Fn)
    tiny = w.max(initial=0.0) * 1e-13
    winv = np.where(w > tiny, 1.0 / np.where(w > tiny, w, 1.0), 0.0)
    Cn = (V * winv) @ V.T
    Cz = Cn * d[:, None] * d[None, :]
    # A direction the data do not constrain at all has infinite variance; the pseudo-inverse
    # would silently report the minimum-norm (finite) one, so flag every parameter in it.
    null = np.zeros(p_total, dtype=bool)
    live = np.ones(p_total, dtype=bool)
    live[:n_phys] = ~dead
    for i in np.flatnonzero(w <= tiny):
        v = np.where(live, V[:, i], 0.0)  # unexcited columns are reported on their own
        if np.abs(v[:n_phys]).max(initial=0.0) > 1e-6:
            members = [j for j in range(n_phys) if abs(v[j]) > 1e-8 * np.abs(v).max()]
            null[members] = True
            if len(members) > 1:
                warnings.append("only a combination of " + ", ".join(names[j] for j in members)
                                + " is determined by the data; they cannot be identified separately")
    rho = lag1_autocorrelation(r, groups) if autocorrelation else 0.0
    infl = (1.0 + rho) / (1.0 - rho) if (autocorrelation and 0.0 < rho < 0.99) else 1.0
    Cpp = Cz[:n_phys, :n_phys] * s2 * infl
    S = np.asarray(scales, dtype=float)
    cov = Cpp * S[:, None] * S[None, :]
    var = np.diag(cov).copy()
    var[dead | null[:n_phys]] = np.inf
    se = np.sqrt(np.clip(var, 0.0, None))
    tq = float(stats.t.ppf(0.5 + level / 2, dof))
    est = np.asarray(estimate, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.sqrt(np.diag(Cpp))
        corr = Cpp / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    # Reduced information of the physical block (nuisance projected out), column-normalised.
    cond = np.inf if null[:n_phys].any() else _reduced_cond(Cz[:n_phys, :n_phys], dead)
    for i in range(n_phys):
        if dead[i]:
            continue
        rel = se[i] / abs(est[i]) if est[i] != 0 else np.inf
        if rel > REL_SE_WARN and not null[i]:
            warnings.append(f"{names[i]}: poorly identified (standard error {100 * rel:.0f} % of the estimate); "
                            "the data hardly excites it")
    for i in range(n_phys):
        for j in range(i + 1, n_phys):
            if np.isfinite(corr[i, j]) and abs(corr[i, j]) > CORR_WARN:
                warnings.append(f"{names[i]} and {names[j]} are strongly correlated ({corr[i, j]:+.3f}): "
                                "the data can hardly tell them apart")
    if np.isfinite(cond) and cond > COND_WARN:
        warnings.append(f"condition number {cond:.3g} of the fitted parameters' sensitivities: "
                        "some combination of them is poorly determined")
    if infl > 1.5:
        warnings.append(f"residuals are strongly autocorrelated (lag-1 {rho:.2f}): the model misses "
                        f"something in the data; errors inflated by {np.sqrt(infl):.2f}")
    return Uncertainty(names=list(names), estimate=est, se=se, ci_low=est - tq * se, ci_high=est + tq * se,
                       corr=corr, cond=cond, n=int(n), dof=int(dof), s2=s2, rho1=rho, inflation=infl,
                       level=level, warnings=warnings)


def _reduced_cond(Cpp: np.ndarray, dead: np.ndarray) -> float:
    """cond of the column-normalised reduced Jacobian J_red (J_phys with the nuisance directions
    projected out): J_redᵀJ_red is the inverse of the physical block of (JᵀJ)⁻¹."""
    keep = ~dead
    if not keep.any():
        return np.inf
    C = Cpp[np.ix_(keep, keep)]
    try:
        Fr = np.linalg.inv(0.5 * (C + C.T))
    except np.linalg.LinAlgError:
        return np.inf
    dn = np.sqrt(np.clip(np.diag(Fr), 1e-300, None))
    w = np.linalg.eigvalsh(Fr / np.outer(dn, dn))
    if w.min() <= 0:
        return np.inf
    return float(np.sqrt(w.max() / w.min()))
