"""Validation on held-out chunks: predicted against measured encoder traces (pure).

A held-out chunk took no part in the fit. Its initial state is estimated from its first
``lead_frac`` of samples with the parameters fixed (the same least squares as the fit, only the
state free), then the chunk is simulated to its end under the logged currents; the score is the
NRMSE on the samples after that lead-in, per channel:

    NRMSE = ||y_sim - y_meas|| / ||y_meas - mean_chunk(y_meas)||

(0 is perfect, 1 is no better than each chunk's mean). The same is done with the prior
parameters, so the report shows what the fit bought. Figures are returned, not saved.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from frankctl.params import RobotParams
from frankctl.sysid import paramspace as ps
from frankctl.sysid.model import CHANNELS, KIND_NAMES, simulate_chunks
from frankctl.sysid.output_error import COMPARED, ChunkProblem, initial_states
from frankctl.sysid.segments import Chunk, Dataset


@dataclass
class ChannelScore:
    label: str            # "stance L"
    n: int
    nrmse: float          # fitted parameters
    nrmse_prior: float    # prior parameters
    rmse: float
    rmse_prior: float


@dataclass
class ChunkTrace:
    chunk: Chunk
    t: np.ndarray
    meas: np.ndarray      # (n, 3)
    sim: np.ndarray
    sim_prior: np.ndarray
    lead: int             # samples used to estimate the initial state


@dataclass
class Validation:
    scores: list[ChannelScore]
    traces: list[ChunkTrace]
    notes: list[str] = field(default_factory=list)

    def score(self, label: str) -> ChannelScore | None:
        return next((s for s in self.scores if s.label == label), None)

    def mean_nrmse(self) -> tuple[float, float]:
        """(fitted, prior) held-out NRMSE, averaged over the channels scored (NaN if none): one
        figure per parameter set, so no channel's sample count outvotes the others."""
        finite = [s for s in self.scores if np.isfinite(s.nrmse) and np.isfinite(s.nrmse_prior)]
        if not finite:
            return math.nan, math.nan
        return float(np.mean([s.nrmse for s in finite])), float(np.mean([s.nrmse_prior for s in finite]))

    def worse_than_prior(self) -> bool:
        """The fit predicts the held-out chunks worse than the parameters it started from: a
        fit to write only on purpose (a unit mistake in a log, or a model that cannot explain it)."""
        fitted, prior = self.mean_nrmse()
        return bool(fitted > prior)


def _predict(ds: Dataset, chunks: list[Chunk], params: RobotParams, lead: list[int], substeps: int) -> np.ndarray:
    lead_chunks = [Chunk(c.start, c.start + m, c.kind, c.log) for c, m in zip(chunks, lead)]
    X0 = initial_states(ds, lead_chunks, params)
    prob = ChunkProblem(ds, lead_chunks, params, [], np.zeros(0), X0, substeps)
    prob.weights_from_noise(ds.noise)
    res = least_squares(prob, np.zeros(prob.n_z), jac_sparsity=prob.sparsity(), method="trf",
                        tr_solver="lsmr", x_scale="jac", max_nfev=30,
                        tr_options={"atol": 1e-12, "btol": 1e-12, "conlim": 1e14})
    X0 = prob.states(res.x)
    out = np.full((len(ds.t), 3), np.nan)
    simulate_chunks(np.array([c.kind for c in chunks], dtype=np.int64), np.array([c.start for c in chunks], dtype=np.int64),
                    np.array([c.n for c in chunks], dtype=np.int64), X0, ds.t, ds.u_leg, ds.u_hip,
                    ps.vector(params, {}), substeps, out)
    return out


def validate(ds: Dataset, chunks: list[Chunk], fitted: RobotParams, prior: RobotParams,
             lead_frac: float = 0.2, min_lead: int = 15, substeps: int = 1) -> Validation:
    held = [c for c in chunks if c.holdout]
    if not held:
        return Validation([], [], ["no held-out chunks: validation skipped"])
    lead = [min(c.n - 5, max(min_lead, int(lead_frac * c.n))) for c in held]
    sim = _predict(ds, held, fitted, lead, substeps)
    sim0 = _predict(ds, held, prior, lead, substeps)
    acc: dict[str, list[list[np.ndarray]]] = {}
    traces: list[ChunkTrace] = []
    for c, m in zip(held, lead):
        sl = slice(c.start, c.stop)
        traces.append(ChunkTrace(c, ds.t[sl], ds.q[sl], sim[sl], sim0[sl], m))
        ev = slice(c.start + m, c.stop)
        for ch in COMPARED[c.kind]:
            y = ds.q[ev, ch]
            a = acc.setdefault(f"{KIND_NAMES[c.kind]} {CHANNELS[ch]}", [[], [], []])
            a[0].append(sim[ev, ch] - y)
            a[1].append(sim0[ev, ch] - y)
            a[2].append(y - y.mean())
    scores = []
    for label, (e, e0, d) in acc.items():
        e, e0, d = np.concatenate(e), np.concatenate(e0), np.concatenate(d)
        den = np.linalg.norm(d)
        scores.append(ChannelScore(label, len(e), float(np.linalg.norm(e) / den) if den > 0 else np.nan,
                                   float(np.linalg.norm(e0) / den) if den > 0 else np.nan,
                                   float(np.sqrt(np.mean(e**2))), float(np.sqrt(np.mean(e0**2)))))
    return Validation(scores, traces)


_UNITS = {"theta": ("deg", np.degrees), "L": ("mm", lambda v: 1e3 * v), "La": ("mm", lambda v: 1e3 * v)}


def plot_validation(val: Validation, max_chunks: int = 6):
    """Measured vs simulated (fitted and prior) on held-out chunks; a matplotlib Figure."""
    from matplotlib.figure import Figure

    picks: list[ChunkTrace] = []
    for kind in (1, 0, 2):  # stance first: it shows all three channels
        picks += [tr for tr in val.traces if tr.chunk.kind == kind][: max(1, max_chunks // 3)]
    picks = picks[:max_chunks]
    fig = Figure(figsize=(11, 2.3 * max(1, len(picks))), layout="constrained")
    if not picks:
        ax = fig.add_subplot(1, 1, 1)
        ax.text(0.5, 0.5, "no held-out chunks", ha="center", va="center")
        ax.set_axis_off()
        return fig
    axes = fig.subplots(len(picks), 3, squeeze=False)
    for r, tr in enumerate(picks):
        tt = tr.t - tr.t[0]
        for ch in range(3):
            ax = axes[r, ch]
            if ch not in COMPARED[tr.chunk.kind]:
                ax.set_axis_off()
                continue
            unit, f = _UNITS[CHANNELS[ch]]
            ax.plot(tt, f(tr.meas[:, ch]), ".", ms=1.5, color="0.35", label="measured")
            ax.plot(tt, f(tr.sim_prior[:, ch]), "--", lw=1.0, color="tab:orange", label="prior params")
            ax.plot(tt, f(tr.sim[:, ch]), "-", lw=1.1, color="tab:blue", label="fitted params")
            ax.axvspan(0, tt[min(tr.lead, len(tt) - 1)], color="0.9", zorder=0)
            ax.set_ylabel(f"{CHANNELS[ch]} [{unit}]")
            ax.set_title(f"{KIND_NAMES[tr.chunk.kind]} chunk at t = {tr.t[0]:.3f} s", fontsize=8)
            if r == len(picks) - 1:
                ax.set_xlabel("time in chunk [s]")
    axes[0, 2 if 2 in COMPARED[picks[0].chunk.kind] else 0].legend(fontsize=7, loc="best")
    fig.suptitle("held-out chunks: measured vs simulated (grey band: lead-in used for the initial state)",
                 fontsize=9)
    return fig


def plot_residuals(ds: Dataset, chunks: list[Chunk], sim: np.ndarray, sigma: dict[str, float]):
    """Histogram of fit residuals per channel, in units of the fitted noise level."""
    from matplotlib.figure import Figure

    res: dict[str, list[np.ndarray]] = {}
    for c in chunks:
        for ch in COMPARED[c.kind]:
            lab = f"{KIND_NAMES[c.kind]} {CHANNELS[ch]}"
            res.setdefault(lab, []).append(sim[c.start:c.stop, ch] - ds.q[c.start:c.stop, ch])
    labels = sorted(res)
    fig = Figure(figsize=(3.0 * max(1, len(labels)), 2.6), layout="constrained")
    axes = fig.subplots(1, max(1, len(labels)), squeeze=False)[0]
    x = np.linspace(-4, 4, 200)
    for ax, lab in zip(axes, labels):
        r = np.concatenate(res[lab]) / sigma[lab]
        ax.hist(r, bins=60, range=(-5, 5), density=True, color="tab:blue", alpha=0.6)
        ax.plot(x, np.exp(-x**2 / 2) / np.sqrt(2 * np.pi), color="k", lw=1)
        ax.set_title(f"{lab}: sigma = {sigma[lab]:.3g}", fontsize=8)
        ax.set_xlabel("residual / sigma")
    return fig
