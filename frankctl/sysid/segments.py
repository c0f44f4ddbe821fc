"""Logs -> one dataset of encoder samples, cut into single-phase chunks (pure).

A chunk is a run of consecutive samples of one log, one episode (``step``) and one kind
(flight, stance, held) with no gap in time, at most ``max_chunk_s`` long. Output-error fitting
gives each chunk its own initial state, so a chunk never spans an impact and a long record
cannot drag a fit into the wrong oscillation period. Derivatives for the equation-error step
are Savitzky–Golay estimates over whole single-phase segments (so a chunk boundary inside a
segment is a central estimate, not an edge).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_filter

from frankctl.sysid.model import KIND_FLIGHT, KIND_HELD, KIND_STANCE


@dataclass
class LogArrays:
    """The columns sysid uses from one log (what :mod:`frankctl.sysid.logs` returns)."""

    name: str                 # file, for messages
    t: np.ndarray
    contact: np.ndarray       # 1 in stance (measured contact)
    held: np.ndarray          # 1 on bench rows (body clamped)
    step: np.ndarray          # episode / hop index: a change starts a new segment
    theta: np.ndarray
    L: np.ndarray
    La: np.ndarray
    u_leg: np.ndarray
    u_hip: np.ndarray
    line: np.ndarray          # line number of each sample in the file (messages)


@dataclass
class Dataset:
    """All logs end to end; ``q`` columns are (theta, L, La) as measured."""

    t: np.ndarray
    kind: np.ndarray
    q: np.ndarray
    u_leg: np.ndarray
    u_hip: np.ndarray
    u_leg_mid: np.ndarray     # current at the sample instant: the mean of the two held values around it
    u_hip_mid: np.ndarray
    log: np.ndarray           # index into names
    line: np.ndarray
    names: list[str]
    segment: np.ndarray       # segment id per sample
    seg_bounds: list[tuple[int, int]]
    dt: float                 # median sample period [s]
    # Savitzky–Golay estimates (filled by derivatives()):
    q_s: np.ndarray | None = None
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    sg_ok: np.ndarray | None = None   # sample far enough from a segment edge for the EE step
    noise: np.ndarray | None = None   # per (kind, channel): high-pass estimate of encoder noise


@dataclass
class Chunk:
    start: int
    stop: int                 # exclusive
    kind: int
    log: int
    holdout: bool = False

    @property
    def n(self) -> int:
        return self.stop - self.start


@dataclass
class Chunking:
    chunks: list[Chunk]
    dropped_short: int = 0
    notes: list[str] = field(default_factory=list)


def row_kind(contact: np.ndarray, held: np.ndarray) -> np.ndarray:
    k = np.where(contact > 0.5, KIND_STANCE, KIND_FLIGHT)
    return np.where(held > 0.5, KIND_HELD, k).astype(np.int64)


def build_dataset(logs: list[LogArrays], gap_factor: float = 1.5) -> Dataset:
    """Concatenate logs; a segment ends at a log/episode/kind change or a time gap."""
    dts = np.concatenate([np.diff(lg.t) for lg in logs if len(lg.t) > 1]) if logs else np.array([])
    dt = float(np.median(dts)) if len(dts) else math.nan
    t, kind, q, ul, uh, log, line, seg = [], [], [], [], [], [], [], []
    bounds: list[tuple[int, int]] = []
    offset = 0
    for i, lg in enumerate(logs):
        k = row_kind(lg.contact, lg.held)
        n = len(lg.t)
        brk = np.zeros(n, dtype=bool)
        brk[0] = True
        if n > 1:
            brk[1:] = (k[1:] != k[:-1]) | (lg.step[1:] != lg.step[:-1]) | (np.diff(lg.t) > gap_factor * dt)
        starts = np.flatnonzero(brk)
        ends = np.append(starts[1:], n)
        sid = np.cumsum(brk) - 1 + len(bounds)
        bounds += [(offset + a, offset + b) for a, b in zip(starts, ends)]
        t.append(lg.t); kind.append(k); q.append(np.column_stack([lg.theta, lg.L, lg.La]))
        ul.append(lg.u_leg); uh.append(lg.u_hip); log.append(np.full(n, i)); line.append(lg.line); seg.append(sid)
        offset += n
    cat = np.concatenate
    ds = Dataset(t=cat(t), kind=cat(kind), q=np.vstack(q), u_leg=cat(ul), u_hip=cat(uh),
                 u_leg_mid=np.empty(0), u_hip_mid=np.empty(0), log=cat(log), line=cat(line),
                 names=[lg.name for lg in logs], segment=cat(seg), seg_bounds=bounds, dt=dt)
    ds.u_leg_mid = _midpoints(ds.u_leg, bounds)
    ds.u_hip_mid = _midpoints(ds.u_hip, bounds)
    return ds


def _midpoints(u: np.ndarray, bounds: list[tuple[int, int]]) -> np.ndarray:
    # Row i's current acts over [t_i, t_i+1]; at the instant t_i the acceleration a
    # second difference sees is the mean of the currents either side (exact for a double
    # integrator under a zero-order hold).
    out = u.copy()
    for a, b in bounds:
        out[a + 1:b] = 0.5 * (u[a:b - 1] + u[a + 1:b])
    return out


def derivatives(ds: Dataset, window_s: float = 0.031, polyorder: int = 4) -> None:
    """Savitzky–Golay position, rate and acceleration per segment; flags rows usable by EE."""
    n = len(ds.t)
    ds.q_s, ds.qd, ds.qdd = np.full((n, 3), np.nan), np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    ds.sg_ok = np.zeros(n, dtype=bool)
    w_min = polyorder + 1 if polyorder % 2 == 0 else polyorder + 2  # odd and above polyorder
    w = max(w_min, int(round(window_s / ds.dt)) | 1)
    hp = {}
    for a, b in ds.seg_bounds:
        m = b - a
        ww = min(w, m if m % 2 else m - 1)
        if ww <= polyorder:
            continue
        for c in range(3):
            x = ds.q[a:b, c]
            ds.q_s[a:b, c] = savgol_filter(x, ww, polyorder, deriv=0, mode="interp")
            ds.qd[a:b, c] = savgol_filter(x, ww, polyorder, deriv=1, delta=ds.dt, mode="interp")
            ds.qdd[a:b, c] = savgol_filter(x, ww, polyorder, deriv=2, delta=ds.dt, mode="interp")
            hp.setdefault((int(ds.kind[a]), c), []).append(x - ds.q_s[a:b, c])
        if ww == w and m > 2 * w:
            # The interp-mode edge estimates are far noisier than the central ones.
            ds.sg_ok[a + w // 2:b - w // 2] = True
    ds.noise = np.full((3, 3), np.nan)
    for (k, c), parts in hp.items():
        r = np.concatenate(parts)
        # The smoother removes a share of the white noise too; its residual variance is
        # sigma^2 * (1 - h0), h0 the centre tap of the smoothing filter.
        h0 = _sg_centre_tap(w, polyorder)
        ds.noise[k, c] = float(np.sqrt(np.mean(r**2) / max(1e-9, 1.0 - h0)))


def _sg_centre_tap(w: int, polyorder: int) -> float:
    from scipy.signal import savgol_coeffs

    return float(savgol_coeffs(w, polyorder)[w // 2])


def make_chunks(ds: Dataset, max_chunk_s: float = 0.5, min_rows: int = 30,
                holdout_every: int = 0) -> Chunking:
    """Cut segments into chunks of at most max_chunk_s; every ``holdout_every``-th chunk of each
    kind (counting from the 3rd) is held out for validation (0 = none)."""
    out = Chunking([])
    max_rows = max(min_rows, int(round(max_chunk_s / ds.dt)))
    for a, b in ds.seg_bounds:
        m = b - a
        if m < min_rows:
            out.dropped_short += 1
            continue
        pieces = math.ceil(m / max_rows)
        edges = np.linspace(a, b, pieces + 1).round().astype(int)
        for s, e in zip(edges[:-1], edges[1:]):
            out.chunks.append(Chunk(int(s), int(e), int(ds.kind[a]), int(ds.log[a])))
    if holdout_every > 1:
        for k in (KIND_FLIGHT, KIND_STANCE, KIND_HELD):
            idx = [i for i, c in enumerate(out.chunks) if c.kind == k]
            if len(idx) >= 3:
                for j in idx[2::holdout_every]:
                    out.chunks[j].holdout = True
    if out.dropped_short:
        out.notes.append(f"{out.dropped_short} segment(s) shorter than {min_rows} samples left out")
    return out
