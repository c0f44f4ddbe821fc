"""Figures of a sweep directory (docs/sweep.md): each metric against each axis, heat maps of
two-axis grids, and metric histograms. Reads only points.csv and sweep.json, so it works on a
sweep that is still running or was interrupted (it shows the points done so far). Drawn on the
report's canvas (report/canvas.py) as the run figures are: no pyplot state.
"""
from __future__ import annotations

import html
import io
import csv
import itertools
import math
import re
from pathlib import Path
from typing import Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from frankctl.userfiles import MAX_CSV_BYTES, read_json_object, read_text
from frankctl.report.canvas import PNG_DPI, STYLE as RUN_STYLE, agg_figure
from frankctl.report.labels import axis_label, quantity
from frankctl.report.rundir import ReportError
from frankctl.runs import COMPLETED_STATUSES
from frankctl.sweep.best import best_points, shown_columns

# the run figures' style (report/canvas.py), a point smaller: a sweep page shows many figures
STYLE = {**RUN_STYLE, "font.size": 8, "legend.fontsize": 7}
STATUS_COLORS = {"completed": "tab:blue", "fell": "tab:orange"}
DISCRETE_KINDS = ("grid", "ground", "seed")
MAX_DISCRETE = 16  # distinct values up to which an axis is drawn per value rather than as a cloud
MAX_HEATMAPS = 6  # axis pairs, per metric
# Trend through a cloud: a binned median only where each bin has enough points to have a median
# (BIN_MIN_POINTS in each of up to 8 bins); with fewer points a least-squares line, whose label
# says so; under FIT_MIN_POINTS no trend at all. A median of 1-2 points per bin draws zig-zags.
BIN_MIN_POINTS = 5
BINNED_MIN_POINTS = 40
FIT_MIN_POINTS = 10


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
    fig = agg_figure(size)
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
    """The metric's values in its display unit (labels.quantity): sat_share in %, for one."""
    return np.array([_num(r.get(m, "")) for r in rows]) * quantity(m).scale


def trend(x: np.ndarray, y: np.ndarray) -> tuple[str, np.ndarray, np.ndarray] | None:
    """(kind, x, y) of the trend line drawn through a cloud, or None with too few points.

    kind is "binned median" (quantile bins of >= BIN_MIN_POINTS points) or "least-squares line".
    """
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size >= BINNED_MIN_POINTS:
        n_bins = min(8, x.size // BIN_MIN_POINTS)
        order = np.argsort(x, kind="stable")
        centers, med = [], []
        for chunk in np.array_split(order, n_bins):  # equal counts, so every bin has enough
            centers.append(float(np.median(x[chunk])))
            med.append(float(np.median(y[chunk])))
        return "binned median", np.array(centers), np.array(med)
    if x.size >= FIT_MIN_POINTS and np.ptp(x) > 0:
        slope, icpt = np.polyfit(x, y, 1)
        xs = np.array([x.min(), x.max()])
        return "least-squares line", xs, slope * xs + icpt
    return None


def _vs_axis(ax, axis: _Axis, rows: list[dict[str, str]], metric: str) -> None:
    y = _metric(rows, metric)
    status = [r["status"] for r in rows]
    q = quantity(axis.column)
    if axis.discrete:
        pos = {lvl: i for i, lvl in enumerate(axis.levels)}
        x = np.array([pos[r[axis.column]] for r in rows], dtype=float)
        jitter = (np.random.default_rng(0).random(len(rows)) - 0.5) * 0.25 if len(rows) > len(axis.levels) else 0.0
        for st, color in STATUS_COLORS.items():
            m = np.array([s == st for s in status]) & np.isfinite(y)
            if m.any():
                ax.scatter((x + jitter)[m], y[m], s=8, color=color, alpha=0.6, label=st, lw=0)
        # per level: a median of the points at that setting (no line between categories)
        med = [np.nanmedian(y[(x == i) & np.isfinite(y)]) if np.any((x == i) & np.isfinite(y)) else np.nan
               for i in range(len(axis.levels))]
        ax.plot(range(len(axis.levels)), med, "k_", ms=14, mew=1.5, ls="none", label="median per setting")
        ax.set_xticks(range(len(axis.levels)))
        shown = [_level_text(v, q) for v in axis.levels]
        ax.set_xticklabels(shown, rotation=30 if len(axis.levels) > 4 else 0, ha="right" if len(axis.levels) > 4 else "center")
    else:
        x = np.array([_num(r[axis.column]) for r in rows]) * q.scale
        for st, color in STATUS_COLORS.items():
            m = np.array([s == st for s in status]) & np.isfinite(y)
            if m.any():
                ax.scatter(x[m], y[m], s=8, color=color, alpha=0.6, label=st, lw=0)
        t = trend(x, y)
        if t is not None:
            ax.plot(t[1], t[2], "k-", lw=1, label=t[0])
        ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.set_xlabel(q.axis_label)


def _level_text(value: str, q) -> str:
    v = _num(value)
    return f"{v * q.scale:g}" if v == v and q.scale != 1.0 else value


def vs_axes_figure(meta: dict, rows: list[dict[str, str]], metric: str, axes: list[_Axis]) -> Figure:
    n = len(axes)
    ncols = min(n, 4)
    nrows = math.ceil(n / ncols)
    fig, grid = _new(nrows, ncols, (3.0 * ncols, 2.4 * nrows + 0.8))
    handles: dict[str, object] = {}
    for i, axis in enumerate(axes):
        ax = grid[i // ncols][i % ncols]
        _vs_axis(ax, axis, rows, metric)
        if i % ncols == 0:
            ax.set_ylabel(axis_label(metric))
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    for j in range(n, nrows * ncols):
        grid[j // ncols][j % ncols].set_visible(False)
    # one legend for all panels, outside them: inside it would sit on the points
    fig.legend(list(handles.values()), list(handles.keys()), loc="outside lower center",
               ncol=len(handles))
    counts = {s: sum(r["status"] == s for r in rows) for s in ("fell", "error")}
    counts["completed"] = sum(r["status"] in COMPLETED_STATUSES for r in rows)
    fig.suptitle(f"{meta.get('name', 'sweep')}: {quantity(metric).label} against each axis\n"
                 f"({counts['completed']} completed, {counts['fell']} fell, {counts['error']} errors "
                 f"of {meta.get('n_points', len(rows))} points)")
    return fig


def constant_value(rows: list[dict[str, str]], metric: str) -> float | None:
    """The metric's one value [display unit] when every completed point has it, else None."""
    v = _metric([r for r in rows if r["status"] in COMPLETED_STATUSES], metric)
    v = v[np.isfinite(v)]
    if v.size < 2 or np.ptp(v) > 1e-9 * max(1.0, float(np.abs(v).max())):
        return None
    return float(v[0])


def heatmap_figure(meta: dict, rows: list[dict[str, str]], metric: str, a: _Axis, b: _Axis) -> Figure:
    """Mean of the metric over the points in each (a, b) cell, other axes pooled."""
    ia = {v: i for i, v in enumerate(a.levels)}
    ib = {v: i for i, v in enumerate(b.levels)}
    total = np.zeros((len(b.levels), len(a.levels)))
    count = np.zeros_like(total)
    fell = np.zeros_like(total)
    for r in rows:
        i, j = ib[r[b.column]], ia[r[a.column]]
        v = _num(r.get(metric, "")) * quantity(metric).scale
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
    fig.colorbar(im, ax=ax, label=axis_label(metric))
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
    ax.set_xticklabels([_level_text(v, quantity(a.column)) for v in a.levels])
    ax.set_yticks(range(len(b.levels)))
    ax.set_yticklabels([_level_text(v, quantity(b.column)) for v in b.levels])
    ax.set_xlabel(axis_label(a.column))
    ax.set_ylabel(axis_label(b.column))
    pooled = "" if len(rows) == len(a.levels) * len(b.levels) else " (mean over the other axes)"
    ax.set_title(f"{quantity(metric).label}{pooled}")
    return fig


def histogram_figure(meta: dict, rows: list[dict[str, str]], metrics: Sequence[str], split: _Axis | None) -> Figure:
    n = len(metrics)
    fig, grid = _new(1, n, (3.2 * n, 3.2))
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
        unit = quantity(m).unit
        for name, grp in groups:
            v = _metric(grp, m)
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=bins, histtype="step", lw=1.2,
                        label=f"{name}: p50 {np.median(v):.3g}, p95 {np.percentile(v, 95):.3g} {unit}")
        ax.set_xlabel(axis_label(m))
        ax.set_ylabel("points")
        # below the panel: inside, the legend covers the bars
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.22), frameon=False, fontsize=6.5)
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
    notes: list[str] = []
    with matplotlib.rc_context(STYLE):
        for m in metrics:
            if axes:
                paths.append(_save(vs_axes_figure(meta, rows, m, axes), out_dir / f"sweep_{_safe(m)}_vs_axes.png"))
            grid_axes = [a for a in axes if a.kind in DISCRETE_KINDS and a.discrete and len(a.levels) > 1]
            same = constant_value(rows, m)
            if same is not None:
                # a heatmap of one value is a page of one colour: say the value instead
                q = quantity(m)
                notes.append(f"{q.label} is {same:.3g} {q.unit} at every completed point"
                             f"{': no heatmap drawn' if grid_axes[1:] else ''}.")
                grid_axes = []
            for a, b in list(itertools.combinations(grid_axes, 2))[:MAX_HEATMAPS]:
                paths.append(_save(heatmap_figure(meta, rows, m, a, b),
                                   out_dir / f"sweep_{_safe(m)}_heatmap_{_safe(a.column)}__{_safe(b.column)}.png"))
        split = next((a for a in axes if a.kind == "ground" and len(a.levels) > 1), None)
        if metrics:
            paths.append(_save(histogram_figure(meta, rows, metrics, split), out_dir / "sweep_histograms.png"))
    html_path = out_dir / "report.html"
    html_path.write_text(_sweep_html(meta, rows, metrics, axes, paths, out_dir, notes), encoding="utf-8")
    return paths + [html_path]


def _sweep_html(meta: dict, rows: list[dict[str, str]], metrics: list[str], axes: list[_Axis],
                paths: list[Path], out_dir: Path, notes: Sequence[str] = ()) -> str:
    ok = [r for r in rows if r["status"] in COMPLETED_STATUSES]
    stats = []
    for m in metrics:
        v = _metric(ok, m)
        v = v[np.isfinite(v)]
        q = quantity(m)
        stats.append({"metric": q.label, "unit": q.unit, "completed": int(v.size),
                      **{n: float(np.percentile(v, pct)) if v.size else math.nan
                         for n, pct in COMPARE_QUANTILES}})
    axis_rows = [{"column": a.column, "what": quantity(a.column).axis_label, "kind": a.kind,
                  "values": len(a.levels)} for a in axes]
    counts = {s: sum(r["status"] == s for r in rows) for s in ("fell", "error")}
    summary = (f"<p>{len(rows)} of {meta.get('n_points', len(rows))} points done: {len(ok)} "
               f"completed, {counts['fell']} fell, {counts['error']} errors. Trend lines: a "
               f"binned median with {BINNED_MIN_POINTS} or more points (bins of equal count, at "
               f"least {BIN_MIN_POINTS} each), a least-squares line with {FIT_MIN_POINTS}–"
               f"{BINNED_MIN_POINTS - 1}, none below; categories show the median per setting. "
               f"Values in the units shown; points.csv keeps SI.</p>"
               + "".join(f"<p>{html.escape(n)}</p>" for n in notes))
    sections = [("Summary", summary),
                ("Metrics over completed points",
                 _html_table(["metric", "unit", "completed", "p50", "p95", "max"], stats)),
                ("Axes", _html_table(["column", "what", "kind", "values"], axis_rows))]
    if metrics:
        sections.append(_best_section(meta, rows, metrics[0]))
    captions = []
    for p in paths:
        stem = p.stem
        if stem == "sweep_histograms":
            captions.append((p, "Distribution of each metric over completed points"))
        elif stem.endswith("_vs_axes"):
            m = next((m for m in metrics if stem == f"sweep_{_safe(m)}_vs_axes"), stem)
            captions.append((p, f"{quantity(m).axis_label} against each swept axis"))
        else:
            captions.append((p, "Mean of the metric per grid cell, other axes pooled"))
    return sweep_page(f"frankctl sweep: {meta.get('name', 'sweep')}", sections, captions, out_dir)


def _best_section(meta: dict, rows: list[dict[str, str]], headline: str) -> tuple[str, str]:
    """The best points by the headline metric, as `frankctl sweep` prints them at the end
    (frankctl/sweep/best.py ranks both), each column headed by its key and display unit."""
    cols = [c for c in shown_columns(meta.get("axes", [])) if rows and c in rows[0]] + [headline]
    best = best_points(rows, headline)
    heads = ["point"] + [f"{c} [{quantity(c).unit}]" if quantity(c).unit else c for c in cols]
    table = [{"point": r["point"], **{h: _shown_value(r[c], c) for h, c in zip(heads[1:], cols)}}
             for r in best]
    body = (_html_table(heads, table) if table else "<p>No completed point has a value.</p>")
    return (f"Best points by {quantity(headline).label} (smallest first)", body)


def _shown_value(text: str, column: str) -> float | str:
    v = _num(text)
    return text if v != v else v * quantity(column).scale


COMPARE_QUANTILES = (("p50", 50), ("p95", 95), ("max", 100))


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
            # comparison.csv keeps points.csv's SI values; comparison.md shows the display unit
            v = _metric(ok, m) / quantity(m).scale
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
    lo, hi = math.inf, 0.0
    for k, (meta, rows) in enumerate(sweeps):
        v = _metric([r for r in rows if r["status"] in COMPLETED_STATUSES], metric)
        v = np.sort(v[np.isfinite(v)])
        if not v.size:
            continue
        positive &= bool(np.all(v > 0))
        lo, hi = min(lo, float(v[0])), max(hi, float(v[-1]))
        frac = np.arange(1, v.size + 1) / v.size
        ax.step(v, frac, where="post", lw=1.4,
                label=f"{_label(meta)}: p50 {np.median(v):.3g}, p95 {np.percentile(v, 95):.3g} {quantity(metric).unit}")
    if positive and hi > 10 * lo:
        ax.set_xscale("log")  # errors before and after differ by an order of magnitude
    ax.axhline(0.95, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel(axis_label(metric))
    ax.set_ylabel("share of completed points")
    ax.set_ylim(0, 1.02)
    ax.legend(loc="lower right")
    ax.set_title(f"{quantity(metric).label}: cumulative distribution per sweep (dotted: p95)")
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
    md_cols = ["metric", "unit", "sweep", "points", "completed"] + [n for n, _ in COMPARE_QUANTILES]
    shown = [{**r, "metric": quantity(r["metric"]).label, "unit": quantity(r["metric"]).unit,
              **{n: r[n] * quantity(r["metric"]).scale for n, _ in COMPARE_QUANTILES}} for r in table]
    lines = ["| " + " | ".join(md_cols) + " |", "|" + "---|" * len(md_cols)]
    for r in shown:
        # a label like "|L − L_ref| RMS" must not split its cell
        lines.append("| " + " | ".join(f"{r[c]:.4g}" if isinstance(r[c], float)
                                       else str(r[c]).replace("|", "\\|") for c in md_cols) + " |")
    (out_dir / "comparison.md").write_text("\n".join(lines) + "\n")
    html_path = out_dir / "report.html"
    html_path.write_text(sweep_page(
        f"frankctl sweep comparison: {', '.join(_label(m) for m, _ in sweeps)}",
        [("Percentiles over completed points", _html_table(md_cols, shown))],
        [(p, f"{quantity(p.stem[len('compare_'):]).label}: cumulative distribution per sweep") for p in paths],
        out_dir), encoding="utf-8")
    return paths + [out_dir / "comparison.csv", out_dir / "comparison.md", html_path]


def _html_table(cols: Sequence[str], rows: Sequence[dict]) -> str:
    from html import escape

    head = "".join(f"<th>{escape(c)}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(
            f'<td class="num">{r[c]:.4g}</td>' if isinstance(r[c], float)
            else f"<td>{escape(str(r[c]))}</td>" for c in cols) + "</tr>"
        for r in rows)
    return f'<div class="scroll"><table><tr>{head}</tr>{body}</table></div>'


def sweep_page(title: str, sections: Sequence[tuple[str, str]], figures: Sequence[tuple[Path, str]],
               out_dir: Path) -> str:
    """One self-contained page (images inline), styled as the run report's report.html."""
    from html import escape

    from frankctl.report.html import CSS, data_uri

    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>{escape(title)}</title><style>{CSS}</style></head><body>",
             f"<h1>{escape(title)}</h1>"]
    for heading, body in sections:
        parts.append(f"<h2>{escape(heading)}</h2>{body}")
    parts.append("<h2>Figures</h2>")
    for path, caption in figures:
        parts.append(f'<figure id="{escape(path.stem)}"><img src="{data_uri(path)}" '
                     f'alt="{escape(caption)}"><figcaption>{escape(caption)} '
                     f"(<code>{escape(path.name)}</code>)</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)
