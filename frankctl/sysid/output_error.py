"""Output-error refinement: simulate the logged chunks and fit the encoder traces (pure).

Each chunk is simulated in its logged phase from its initial state under the logged currents
(frankctl.sysid.model.simulate_chunks, i.e. the project's equations and RK4) and compared with
the measured theta, L, La at every sample; the residuals are divided by each channel's noise
level so that radians and metres weigh by what they tell. The initial state of every chunk is
not known exactly (only noisy positions are logged), so its free entries are estimated along
with the parameters, starting from the Savitzky–Golay estimates: fixing them at those values
would hand their errors to the parameters. The first pass weights by the encoder noise seen in
the data; the second by the residuals of the first (the uncertainty is computed from it).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.optimize import least_squares

from frankctl.params import RobotParams
from frankctl.sysid import paramspace as ps
from frankctl.sysid.model import CHANNELS, KIND_FLIGHT, KIND_HELD, KIND_NAMES, KIND_STANCE, simulate_chunks
from frankctl.sysid.segments import Chunk, Dataset
from frankctl.sysid.uncertainty import Uncertainty, from_jacobian

# Channels compared and initial-state entries estimated, per kind. Flight states are the
# 8-vector (x, y, theta, La, xd, yd, thetad, Lad): the hip's own motion does not enter the
# leg-angle and SEA equations, so it is neither compared nor estimated.
COMPARED = {KIND_STANCE: (0, 1, 2), KIND_FLIGHT: (0, 2), KIND_HELD: (2,)}
FREE_STATES = {KIND_STANCE: (0, 1, 2, 3, 4, 5), KIND_FLIGHT: (2, 3, 6, 7), KIND_HELD: (3, 7)}
# Typical size of an initial-state correction, so the optimiser sees O(1) variables.
_STANCE_SCALE = np.array([1e-3, 1e-4, 1e-4, 1e-2, 1e-2, 1e-2])
_FLIGHT_SCALE = np.array([1.0, 1.0, 1e-3, 1e-4, 1.0, 1.0, 1e-2, 1e-2])


@dataclass
class OEOptions:
    substeps: int = 1             # RK4 steps per sample; 1 ms steps are exact to ~1e-10 here
    passes: int = 2
    max_nfev: int = 100
    autocorrelation: bool = True
    # The trust-region steps come from LSMR; at its default tolerances (1e-6) the steps along
    # the narrow b-f valleys (viscous vs Coulomb friction) are so inexact that TRF crawls.
    tr_options: dict = field(default_factory=lambda: {"atol": 1e-12, "btol": 1e-12, "conlim": 1e14})
    # Called after every residual evaluation with (stage, evaluations so far, cost 0.5*|r|^2):
    # a fit of many chunks runs for minutes, and the caller decides how often to say so.
    progress: Callable[[str, int, float], None] | None = None


@dataclass
class OEResult:
    names: list[str]
    values: dict[str, float]
    unc: Uncertainty
    sigma: dict[str, float]       # residual RMS per "kind channel" [rad or m]
    X0: np.ndarray                # estimated initial state per chunk (rows of ``chunks``)
    chunks: list[Chunk]
    success: bool
    message: str
    nfev: int
    n_residuals: int
    gn_step_se: float = 0.0       # remaining Gauss-Newton step, in standard errors (convergence check)
    notes: list[str] = field(default_factory=list)


def initial_states(ds: Dataset, chunks: list[Chunk], p: RobotParams) -> np.ndarray:
    """Savitzky–Golay state estimate at each chunk's first sample (the logged initial state)."""
    X0 = np.zeros((len(chunks), 8))
    for i, c in enumerate(chunks):
        a = c.start
        q = ds.q_s[a] if np.all(np.isfinite(ds.q_s[a])) else ds.q[a]
        qd = ds.qd[a] if np.all(np.isfinite(ds.qd[a])) else np.zeros(3)
        if c.kind == KIND_STANCE:
            X0[i, :6] = (q[0], q[1], q[2], qd[0], qd[1], qd[2])
        else:
            X0[i] = (0.0, p.L0 + 0.3, q[0], q[2], 0.0, 0.0, qd[0], qd[2])
            if c.kind == KIND_HELD:
                X0[i, 2] = X0[i, 6] = 0.0
    return X0


class ChunkProblem:
    """Residuals of a set of chunks as a function of (parameters, initial-state corrections)."""

    def __init__(self, ds: Dataset, chunks: list[Chunk], prior: RobotParams, names: list[str],
                 scales: np.ndarray, X0: np.ndarray, substeps: int):
        self.ds, self.chunks, self.prior, self.names = ds, chunks, prior, list(names)
        self.scales = np.asarray(scales, dtype=float)
        self.X0_base = X0.copy()
        self.substeps = substeps
        self.kind = np.array([c.kind for c in chunks], dtype=np.int64)
        self.start = np.array([c.start for c in chunks], dtype=np.int64)
        self.length = np.array([c.n for c in chunks], dtype=np.int64)
        self.out = np.zeros((len(ds.t), 3))
        rows, chans, groups, seqs, owner = [], [], [], [], []
        self.group_labels: list[str] = []
        glabel: dict[tuple[int, int], int] = {}
        for i, c in enumerate(chunks):
            for ch in COMPARED[c.kind]:
                key = (c.kind, ch)
                if key not in glabel:
                    glabel[key] = len(self.group_labels)
                    self.group_labels.append(f"{KIND_NAMES[c.kind]} {CHANNELS[ch]}")
                r = np.arange(c.start, c.stop)
                rows.append(r); chans.append(np.full(c.n, ch)); groups.append(np.full(c.n, glabel[key]))
                seqs.append(np.full(c.n, 3 * i + ch)); owner.append(np.full(c.n, i))
        self.rows, self.chans = np.concatenate(rows), np.concatenate(chans)
        self.groups, self.seq, self.owner = np.concatenate(groups), np.concatenate(seqs), np.concatenate(owner)
        self.meas = ds.q[self.rows, self.chans]
        self.w = np.ones(len(self.group_labels))
        # Free initial-state entries: (chunk, state index, scale) per nuisance column.
        self.nuis: list[tuple[int, int, float]] = []
        for i, c in enumerate(chunks):
            sc = _STANCE_SCALE if c.kind == KIND_STANCE else _FLIGHT_SCALE
            self.nuis += [(i, j, float(sc[j])) for j in FREE_STATES[c.kind]]
        self.n_phys = len(names)
        self.n_z = self.n_phys + len(self.nuis)
        self._nc = np.array([n[0] for n in self.nuis], dtype=np.int64)
        self._nj = np.array([n[1] for n in self.nuis], dtype=np.int64)
        self._ns = np.array([n[2] for n in self.nuis])

    def weights_from_noise(self, noise: np.ndarray | None) -> None:
        """Weights 1/sigma from the encoder noise seen by the smoother (per kind, channel)."""
        kinds = {v: k for k, v in KIND_NAMES.items()}
        for g, lab in enumerate(self.group_labels):
            kind, ch = kinds[lab.split()[0]], CHANNELS.index(lab.split()[1])
            s = noise[kind, ch] if noise is not None else np.nan
            self.w[g] = 1.0 / (s if np.isfinite(s) and s > 0 else 1e-4)

    def params(self, z: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, z[:self.n_phys] * self.scales)}

    def states(self, z: np.ndarray) -> np.ndarray:
        X0 = self.X0_base.copy()
        np.add.at(X0, (self._nc, self._nj), z[self.n_phys:] * self._ns)
        return X0

    def simulate(self, z: np.ndarray) -> np.ndarray:
        p = ps.vector(self.prior, self.params(z))
        simulate_chunks(self.kind, self.start, self.length, self.states(z), self.ds.t, self.ds.u_leg,
                        self.ds.u_hip, p, self.substeps, self.out)
        return self.out

    def raw(self, z: np.ndarray) -> np.ndarray:
        pred = self.simulate(z)
        return pred[self.rows, self.chans] - self.meas

    def __call__(self, z: np.ndarray) -> np.ndarray:
        r = self.raw(z) * self.w[self.groups]
        # A diverging trial step must read as "much worse", not crash the optimiser.
        return np.where(np.isfinite(r), r, 1e6)

    def sparsity(self) -> sparse.csr_matrix:
        n = len(self.rows)
        phys = sparse.csr_matrix(np.ones((n, self.n_phys), dtype=np.int8)) if self.n_phys else None
        # Residuals are laid out chunk by chunk, so each chunk owns one contiguous block.
        rows_of = {int(self.owner[b[0]]): b for b in np.split(np.arange(n), np.flatnonzero(np.diff(self.owner)) + 1)}
        r = np.concatenate([rows_of[ci] for ci, _, _ in self.nuis]) if self.nuis else np.array([], dtype=int)
        c = np.concatenate([np.full(len(rows_of[ci]), k) for k, (ci, _, _) in enumerate(self.nuis)]) \
            if self.nuis else np.array([], dtype=int)
        nuis = sparse.csr_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n, len(self.nuis)))
        return sparse.hstack([phys, nuis]).tocsr() if phys is not None else nuis

    def sigma_by_group(self, z: np.ndarray) -> np.ndarray:
        r = self.raw(z)
        return np.array([np.sqrt(np.mean(r[self.groups == g] ** 2)) for g in range(len(self.group_labels))])


def output_error(ds: Dataset, chunks: list[Chunk], prior: RobotParams, names: list[str],
                 start: dict[str, float], options: OEOptions | None = None) -> OEResult:
    """Fit ``names`` (others at the prior) to the chunks, from the values in ``start``."""
    opt = options or OEOptions()
    v0 = np.array([start.get(n, ps.value_of(prior, n)) for n in names], dtype=float)
    scales = np.array([abs(v) if v != 0 else max(abs(ps.value_of(prior, n)), 1e-3) for n, v in zip(names, v0)])
    X0 = initial_states(ds, chunks, prior)
    prob = ChunkProblem(ds, chunks, prior, names, scales, X0, opt.substeps)
    prob.weights_from_noise(ds.noise)
    lo = np.full(prob.n_z, -np.inf)
    lo[:prob.n_phys] = [ps.lower_bound(n) / s for n, s in zip(names, scales)]
    lo[:prob.n_phys] = np.where(np.isfinite(lo[:prob.n_phys]), lo[:prob.n_phys], -np.inf)
    z = np.zeros(prob.n_z)
    z[:prob.n_phys] = v0 / scales
    z[:prob.n_phys] = np.maximum(z[:prob.n_phys], lo[:prob.n_phys] + 1e-9)
    S = prob.sparsity()
    upper = np.full(prob.n_z, np.inf)
    order = np.lexsort((np.arange(len(prob.seq)), prob.seq))
    nfev = 0
    notes: list[str] = []

    calls = [0]
    stage = ["output error"]

    def residuals(z):
        r = prob(z)
        calls[0] += 1
        if opt.progress is not None:
            opt.progress(stage[0], calls[0], 0.5 * float(r @ r))
        return r

    def solve(z):
        res = least_squares(residuals, z, jac="2-point", jac_sparsity=S, method="trf", tr_solver="lsmr",
                            bounds=(lo, upper), x_scale="jac", ftol=1e-10, xtol=1e-10, gtol=1e-10,
                            max_nfev=opt.max_nfev, tr_options=dict(opt.tr_options))
        return res, res.nfev

    def assess(res):
        r = prob(res.x)
        J = res.jac.tocsr()[order] if sparse.issparse(res.jac) else np.asarray(res.jac)[order]
        vals = prob.params(res.x)
        unc = from_jacobian(J, r[order], prob.n_phys, scales, np.array([vals[n] for n in names]), names,
                            groups=prob.seq[order], autocorrelation=opt.autocorrelation)
        # A crawling optimiser can stop on ftol short of the minimum; the Gauss-Newton step
        # still left says how far, in the units that matter (standard errors).
        F = (J.T @ J).toarray() if sparse.issparse(J) else J.T @ J
        step = np.linalg.lstsq(F, J.T @ r[order], rcond=None)[0][:prob.n_phys] * scales
        with np.errstate(divide="ignore", invalid="ignore"):
            gn = float(np.nanmax(np.abs(step) / unc.se)) if prob.n_phys else 0.0
        return r, vals, unc, gn

    for k in range(opt.passes):
        stage[0] = f"output error, pass {k + 1} of {opt.passes}"
        res, n = solve(z)
        z, nfev = res.x, nfev + n
        if k + 1 < opt.passes:
            sig = prob.sigma_by_group(z)
            prob.w = 1.0 / np.where(sig > 0, sig, 1.0)
    r, vals, unc, gn = assess(res)
    for _ in range(2):
        if not gn > 0.2:
            break
        stage[0] = "output error, a fresh trust region"
        res, n = solve(z)  # a fresh trust region
        z, nfev = res.x, nfev + n
        r, vals, unc, gn = assess(res)
    if not res.success:
        notes.append(f"output error stopped before converging: {res.message}")
    if gn > 0.2:
        notes.append(f"output error: a further Gauss-Newton step would move a parameter by {gn:.2f} standard "
                     "errors; the optimiser stopped early")
    sig = prob.sigma_by_group(z)
    return OEResult(names=list(names), values=vals, unc=unc,
                    sigma={lab: float(s) for lab, s in zip(prob.group_labels, sig)}, X0=prob.states(z),
                    chunks=list(chunks), success=bool(res.success), message=str(res.message), nfev=nfev,
                    n_residuals=len(r), gn_step_se=gn, notes=notes)
