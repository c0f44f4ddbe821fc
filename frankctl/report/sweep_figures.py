"""Figures of a sweep directory (docs/sweep.md): each metric against each axis, heat maps of
two-axis grids, and metric histograms. Reads only points.csv and sweep.json, so it works on a
sweep that is still running or was interrupted (it shows the points done so far). Agg canvases
on bare Figures, as in figures.py: no pyplot state, safe next to other report code.
"""
from __future__ import annotations

import io
import csv
import itertools
import json
import math
import re
from pathlib import Path
from typing import Sequence

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from frankctl.userfiles import MAX_CSV_BYTES, read_json_object, read_text
from frankctl.report.rundir import ReportError
from frankctl.runs import COMPLETED_STATUSES

PNG_DPI = 110
STYLE = {"font.size": 8, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 7}
STATUS_COLORS = {"completed": "tab:blue", "fell": "tab:orange"}
DISCRETE_KINDS = ("grid", "ground", "seed")
MAX_DISCRETE = 16  # distinct values up to which an axis is drawn per value rather than as a cloud
MAX_HEATMAPS = 6  # axis pairs, per metric


class NotASweepError(ReportError):
    """The path is not a sweep directory."""


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "x"


def _num(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def load_sweep_dir(sweep_dir: Path) -> tuple[dict, list[dict[str, str]]]:
    sweep_dir = Path(sweep_dir)
    meta_path, points_path = sweep_dir / "sweep.json", sweep_dir / "points.csv"
    if not meta_path.exists():
        raise NotASweepError(f"{sweep_dir}: no sweep.json, not a sweep directory")
    meta = read_json_object(meta_path, what="sweep.json")
    if not points_path.exists():
        raise NotASweepError(f"{sweep_dir}: no points.csv yet")
    text = read_text(points_path, what="points.csv", max_bytes=MAX_CSV_BYTES)
    rows = [r for r in csv.DictReader(io.StringIO(text)) if r.get("status")]
    return meta, rows


def _new(nrows: int, ncols: int, size: tuple[float, float]):
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=PNG_DPI)
    return path


class _Axis:
    def __init__(self, column: str, kind: str, rows: list[dict[str, str]]):
        self.column, self.kind = column, kind
        raw = [r[column] for r in rows]
        nums = [_num(v) for v in raw]
        self.numeric = all(v == v for v in nums)
        order = list(dict.fromkeys(raw))  # categories in sweep order, which is the file's order
        if self.numeric:
            order = sorted(order, key=_num)
        self.levels = order
        self.discrete = (kind in DISCRETE_KINDS and len(order) <= MAX_DISCRETE) or not self.numeric


def _axes(meta: dict, rows: list[dict[str, str]]) -> list[_Axis]:
    # A drawn seed only names a noise realisation: a metric against it says nothing.
    return [_Axis(a["column"], a["kind"], rows) for a in meta.get("axes", [])
            if a["kind"] != "sample" and not (a["kind"] == "draw" and a["key"] == "seed")
            and rows and a["column"] in rows[0]]


def _metric(rows: list[dict[str, str]], m: str) -> np.ndarray:
    return np.array([_num(r.get(m, "")) for r in rows])


def _vs_axis(ax, axis: _Axis, rows: list[dict[str, str]], metric: str) -> None:
    y = _metric(rows, metric)
    status = [r["status"] for r in rows]
    if axis.discrete:
        pos = {lvl: i for i, lvl in enumerate(axis.levels)}
        x = np.array([pos[r[axis.column]] for r in rows], dtype=float)
        jitter = (np.random.default_rng(0).random(len(rows)) - 0.5) * 0.25 if len(rows) > len(axis.levels) else 0.0
        for st, color in STATUS_COLORS.items():
            m = np.array([s == st for s in status]) & np.isfinite(y)
            if m.any():
                ax.scatter((x + jitter)[m], y[m], s=8, color=color, alpha=0.6, label=st, lw=0)
        means = [np.nanmean(y[(x == i) & np.isfinite(y)]) if np.any((x == i) & np.isfinite(y)) else np.nan
                 for i in range(len(axis.levels))]
        ax.plot(range(len(axis.levels)), means, "k-o", ms=3, lw=1, label="mean")
        ax.set_xticks(range(len(axis.levels)))
        ax.set_xticklabels(axis.levels, rotation=30 if len(axis.levels) > 4 else 0, ha="right" if len(axis.levels) > 4 else "center")
    else:
        x = np.array([_num(r[axis.column]) for r in rows])
        for st, color in STATUS_COLORS.items():
            m = np.array([s == st for s in status]) & np.isfinite(y)
            if m.any():
                ax.scatter(x[m], y[m], s=6, color=color, alpha=0.5, label=st, lw=0)
        ok = np.isfinite(y) & np.isfinite(x)
        if ok.sum() >= 10:
            edges = np.quantile(x[ok], np.linspace(0, 1, 9))
            centers, med = [], []
            for lo, hi in zip(edges[:-1], edges[1:]):
                m = ok & (x >= lo) & (x <= hi)
                if m.any():
                    centers.append(np.median(x[m]))
                    med.append(np.median(y[m]))
            ax.plot(centers, med, "k-", lw=1, label="binned median")
        ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 3))
    ax.set_xlabel(axis.column)


def vs_axes_figure(meta: dict, rows: list[dict[str, str]], metric: str, axes: list[_Axis]) -> Figure:
    n = len(axes)
    ncols = min(n, 4)
    nrows = math.ceil(n / ncols)
    fig, grid = _new(nrows, ncols, (3.0 * ncols, 2.4 * nrows + 0.4))
    for i, axis in enumerate(axes):
        ax = grid[i // ncols][i % ncols]
        _vs_axis(ax, axis, rows, metric)
        if i % ncols == 0:
            ax.set_ylabel(metric)
        if i == 0:
            ax.legend(loc="best")
    for j in range(n, nrows * ncols):
        grid[j // ncols][j % ncols].set_visible(False)
    counts = {s: sum(r["status"] == s for r in rows) for s in ("fell", "error")}
    counts["completed"] = sum(r["status"] in COMPLETED_STATUSES for r in rows)
    fig.suptitle(f"{meta.get('name', 'sweep')}: {metric} against each axis  "
                 f"({counts['completed']} completed, {counts['fell']} fell, {counts['error']} errors "
                 f"of {meta.get('n_points', len(rows))} points)")
    return fig


def heatmap_figure(meta: dict, rows: list[dict[str, str]], metric: str, a: _Axis, b: _Axis) -> Figure:
    """Mean of the metric over the points in each (a, b) cell, other axes pooled."""
    ia = {v: i for i, v in enumerate(a.levels)}
    ib = {v: i for i, v in enumerate(b.levels)}
    total = np.zeros((len(b.levels), len(a.levels)))
    count = np.zeros_like(total)
    fell = np.zeros_like(total)
    for r in rows:
        i, j = ib[r[b.column]], ia[r[a.column]]
        v = _num(r.get(metric, ""))
        if r["status"] not in COMPLETED_STATUSES:
            fell[i, j] += 1
        if r["status"] in COMPLETED_STATUSES and v == v:
            total[i, j] += v
            count[i, j] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / count, np.nan)
    fig, grid = _new(1, 1, (1.2 + 0.9 * len(a.levels) + 1.2, 1.0 + 0.6 * len(b.levels) + 0.6))
    ax = grid[0][0]
    ax.grid(False)
    im = ax.imshow(np.ma.masked_invalid(mean), origin="lower", aspect="auto", cmap="viridis")
    fig.colorbar(im, ax=ax, label=metric)
    finite = mean[np.isfinite(mean)]
    mid = (finite.min() + finite.max()) / 2 if finite.size else 0.0
    for i in range(len(b.levels)):
        for j in range(len(a.levels)):
            text = "–" if not np.isfinite(mean[i, j]) else f"{mean[i, j]:.3g}"
            if fell[i, j]:
                text += f"\n{int(fell[i, j])} not completed"
            color = "white" if not np.isfinite(mean[i, j]) or mean[i, j] < mid else "black"
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color=color)
    ax.set_xticks(range(len(a.levels)))
    ax.set_xticklabels(a.levels)
    ax.set_yticks(range(len(b.levels)))
    ax.set_yticklabels(b.levels)
    ax.set_xlabel(a.column)
    ax.set_ylabel(b.column)
    pooled = "" if len(rows) == len(a.levels) * len(b.levels) else " (mean over the other axes)"
    ax.set_title(f"{metric}{pooled}")
    return fig


def histogram_figure(meta: dict, rows: list[dict[str, str]], metrics: Sequence[str], split: _Axis | None) -> Figure:
    n = len(metrics)
    fig, grid = _new(1, n, (3.2 * n, 2.6))
    ok = [r for r in rows if r["status"] in COMPLETED_STATUSES]
    groups = [(lvl, [r for r in ok if r[split.column] == lvl]) for lvl in split.levels] if split else [("all", ok)]
    for k, m in enumerate(metrics):
        ax = grid[0][k]
        allv = _metric(ok, m)
        allv = allv[np.isfinite(allv)]
        if allv.size == 0:
            ax.set_title(f"{m}: no completed points")
            continue
        bins = np.histogram_bin_edges(allv, bins=min(30, max(5, int(math.sqrt(allv.size)))))
        for name, grp in groups:
            v = _metric(grp, m)
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=bins, histtype="step", lw=1.2,
                        label=f"{name}: p50 {np.median(v):.3g}, p95 {np.percentile(v, 95):.3g}")
        ax.set_xlabel(m)
        ax.set_ylabel("points")
        ax.legend(loc="best")
    fig.suptitle(f"{meta.get('name', 'sweep')}: distribution over {len(ok)} completed points")
    return fig


def sweep_report(sweep_dir: Path, out_dir: Path) -> list[Path]:
    """Write the sweep's PNG figures into ``out_dir``; returns their paths.

    Raises :class:`NotASweepError` (a ReportError) when ``sweep_dir`` is not a sweep directory.
    """
    meta, rows = load_sweep_dir(Path(sweep_dir))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not rows:
        return []
    metrics = [m for m in meta.get("metrics", ["apex_error_pct_mean"]) if m in rows[0]]
    axes = _axes(meta, rows)
    paths: list[Path] = []
    with matplotlib.rc_context(STYLE):
        for m in metrics:
            if axes:
                paths.append(_save(vs_axes_figure(meta, rows, m, axes), out_dir / f"sweep_{_safe(m)}_vs_axes.png"))
            grid_axes = [a for a in axes if a.kind in DISCRETE_KINDS and a.discrete and len(a.levels) > 1]
            for a, b in list(itertools.combinations(grid_axes, 2))[:MAX_HEATMAPS]:
                paths.append(_save(heatmap_figure(meta, rows, m, a, b),
                                   out_dir / f"sweep_{_safe(m)}_heatmap_{_safe(a.column)}__{_safe(b.column)}.png"))
        split = next((a for a in axes if a.kind == "ground" and len(a.levels) > 1), None)
        if metrics:
            paths.append(_save(histogram_figure(meta, rows, metrics, split), out_dir / "sweep_histograms.png"))
    return paths


COMPARE_QUANTILES = (("p50", 50), ("p95", 95), ("max", 100))
# What each points.csv metric is, with its unit (summary.json keys, docs/run-format.md)
METRIC_LABELS = {
    "apex_error_pct_mean": "mean apex error, all hops [% of clearance]",
    "apex_error_pct_mean_hop3on": "mean apex error, hops 3+ [% of clearance]",
    "apex_error_pct_max": "largest apex error [% of clearance]",
    "apex_error_pct_std": "apex error std [% of clearance]",
    "xdot_error_pct_abs_mean_hop5on": "mean |apex speed error|, hops 5+ [% of command]",
    "xdot_error_pct_abs_max_hop5on": "largest |apex speed error|, hops 5+ [% of command]",
    "L_rms_mm_mean": "stance |L - L_ref| RMS [mm]",
    "sat_share": "share of stance ticks at the current limit [-]",
    "u_peak_max": "peak |u_leg| [A]",
}


def _label(meta: dict) -> str:
    """A sweep's name in a comparison: its directory (sweeps of one file differ by --set)."""
    return meta.get("dir") or meta.get("name", "sweep")


def comparison_table(sweeps: Sequence[tuple[dict, list[dict[str, str]]]]) -> list[dict]:
    """Per metric common to the sweeps, each sweep's p50, p95 and max over completed points."""
    common = [m for m in sweeps[0][0].get("metrics", []) if all(m in s[0].get("metrics", []) for s in sweeps)]
    out = []
    for m in common:
        for meta, rows in sweeps:
            ok = [r for r in rows if r["status"] in COMPLETED_STATUSES]
            v = _metric(ok, m)
            v = v[np.isfinite(v)]
            row = {"metric": m, "sweep": _label(meta), "points": len(rows), "completed": len(ok)}
            for name, q in COMPARE_QUANTILES:
                row[name] = float(np.percentile(v, q)) if v.size else math.nan
            out.append(row)
    return out


def comparison_figure(sweeps: Sequence[tuple[dict, list[dict[str, str]]]], metric: str) -> Figure:
    """Empirical distribution of ``metric`` in each sweep, on shared axes."""
    fig, grid = _new(1, 1, (6.4, 3.4))
    ax = grid[0][0]
    positive = True
    for k, (meta, rows) in enumerate(sweeps):
        v = _metric([r for r in rows if r["status"] in COMPLETED_STATUSES], metric)
        v = np.sort(v[np.isfinite(v)])
        if not v.size:
            continue
        positive &= bool(np.all(v > 0))
        frac = np.arange(1, v.size + 1) / v.size
        ax.step(v, frac, where="post", lw=1.4,
                label=f"{_label(meta)}: p50 {np.median(v):.3g}, p95 {np.percentile(v, 95):.3g}")
    if positive:
        ax.set_xscale("log")  # errors before and after differ by an order of magnitude
    ax.axhline(0.95, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel(METRIC_LABELS.get(metric, metric))
    ax.set_ylabel("share of completed points")
    ax.set_ylim(0, 1.02)
    ax.legend(loc="lower right")
    ax.set_title(f"{metric}: cumulative distribution per sweep (dotted: p95)")
    return fig


def sweep_comparison(sweep_dirs: Sequence[Path], out_dir: Path) -> list[Path]:
    """Several sweeps side by side: one distribution figure per common metric and
    comparison.csv / comparison.md with p50, p95 and max per sweep."""
    sweeps = []
    for d in sweep_dirs:
        meta, rows = load_sweep_dir(Path(d))
        sweeps.append(({**meta, "dir": Path(d).name}, rows))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = comparison_table(sweeps)
    paths: list[Path] = []
    with matplotlib.rc_context(STYLE):
        for m in dict.fromkeys(r["metric"] for r in table):
            paths.append(_save(comparison_figure(sweeps, m), out_dir / f"compare_{_safe(m)}.png"))
    cols = ["metric", "sweep", "points", "completed"] + [n for n, _ in COMPARE_QUANTILES]
    with open(out_dir / "comparison.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(table)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in table:
        lines.append("| " + " | ".join(f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    (out_dir / "comparison.md").write_text("\n".join(lines) + "\n")
    return paths + [out_dir / "comparison.csv", out_dir / "comparison.md"]
