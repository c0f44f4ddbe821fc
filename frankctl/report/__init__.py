"""Reports from run directories: figures (PNG + PDF), report.csv and one self-contained page.

``make_report`` is the one entry point; everything it needs is in the run directories
(docs/run-format.md), so a report can be made long after the run, on another machine.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Sequence

from .figures import FigureFile, make_figures
from .html import render_html
from .rundir import MixedKindsError, NotARunError, ReportError, LoadedRun, load_runs
from .tables import COLUMNS, ROW_KEYS, format_config_value, run_config_diff, summary_mismatches, summary_row

__all__ = [
    "make_report",
    "ReportResult",
    "ReportError",
    "NotARunError",
    "MixedKindsError",
]


@dataclass
class ReportResult:
    out_dir: Path
    html: Path
    csv: Path
    files: list[Path]  # every file written, page and CSVs included
    rows: list[dict[str, Any]]  # one per run, keys tables.ROW_KEYS
    config_diff: dict[str, list[Any]]  # dotted key -> value per run (tables.MISSING if absent)
    figures: list[FigureFile] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # figures the data cannot support
    warnings: list[str] = field(default_factory=list)  # incomplete runs, failures, mismatches
    runs: list[LoadedRun] = field(default_factory=list)

    @property
    def incomplete(self) -> list[str]:
        return [r.name for r in self.runs if r.incomplete]


def make_report(
    run_dirs: Sequence[Path],
    out_dir: Path,
    hops: list[int] | None = None,
    animate: bool = True,
    style: str = "screen",
    fmt: str = "pdf",
    progress: Callable[[str], None] | None = None,
) -> ReportResult:
    """Write figures, report.csv and report.html for ``run_dirs`` into ``out_dir``.

    Raises :class:`NotARunError` for a path that is not a run directory and
    :class:`MixedKindsError` for runs of different experiment kinds. An interrupted or truncated
    run is reported with what it has and listed in ``warnings`` and ``incomplete``.
    ``progress`` is told each stage as it starts (the CLI shows it; figures take seconds).
    """
    say = progress or (lambda stage: None)
    say(f"reading {len(run_dirs)} run director{'y' if len(run_dirs) == 1 else 'ies'}")
    runs = load_runs([Path(p) for p in run_dirs])
    if all(r.steps is None or r.steps.n_rows == 0 for r in runs):
        # A report of nothing is not a report: say so before any file is written.
        raise ReportError(f"{', '.join(str(r.path) for r in runs)}: no steps to report (steps.csv has no rows"
                          f"{'' if len(runs) == 1 else ' in any run'}); nothing was written")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    warnings: list[str] = []
    from frankctl.sim.plant import TRACE_COLUMNS  # the writer's own list (docs/run-format.md)

    known = set(TRACE_COLUMNS) | {"held"}  # sysid excite logs add the bench flag
    for run in runs:
        unknown = [c for c in (run.trace.columns if run.trace is not None else ()) if c not in known]
        if unknown:
            warnings.append(f"{run.name}: trace.csv has columns frankctl does not write "
                            f"({', '.join(unknown[:5])}{', ...' if len(unknown) > 5 else ''}); they are ignored")
    for run in runs:
        if run.incomplete:
            warnings.append(f"{run.name} is incomplete: {'; '.join(run.problems)}")
        elif run.kind is None:
            warnings.append(f"{run.name}: experiment kind unknown (no 'kind' in metadata.json)")
    rows = [summary_row(r) for r in runs]
    for run, row in zip(runs, rows):
        warnings.extend(summary_mismatches(run, row))
    diff = run_config_diff(runs) if len(runs) > 1 else {}

    say("drawing figures" + (" and the animation" if animate else ""))
    figs = make_figures(runs, out_dir, hops=hops, animate=animate, style_name=style, fmt=fmt,
                        progress=lambda name: say(f"drawing {name}"))
    say("writing report.csv and report.html")
    warnings.extend(figs.warnings)

    files: list[Path] = [p for f in figs.figures for p in f.files]
    csv_path = out_dir / "report.csv"
    _write_rows(rows, csv_path)
    files.append(csv_path)
    if diff:
        diff_path = out_dir / "config_diff.csv"
        _write_diff(runs, diff, diff_path)
        files.append(diff_path)

    html_path = out_dir / "report.html"
    html_path.write_text(
        render_html(
            runs=runs, rows=rows, diff=diff, figures=figs, warnings=warnings, out_dir=out_dir,
            generated_utc=datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
        ),
        encoding="utf-8",
    )
    files.append(html_path)
    return ReportResult(
        out_dir=out_dir, html=html_path, csv=csv_path, files=files, rows=rows,
        config_diff=diff, figures=figs.figures, skipped=figs.skipped, warnings=warnings,
        runs=runs,
    )


# report.csv: SI values, the unit in each column's name (tables.COLUMNS)
CSV_HEADER = tuple(c.csv_name for c in COLUMNS) + ROW_KEYS[len(COLUMNS):]


def _cell(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return repr(value) if isinstance(value, float) else value


def _write_rows(rows: list[dict[str, Any]], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(CSV_HEADER)
        for row in rows:
            writer.writerow([_cell(row.get(k)) for k in ROW_KEYS])


def _write_diff(runs: list[LoadedRun], diff: dict[str, list[Any]], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(["key"] + [r.name for r in runs])
        for key, values in diff.items():
            writer.writerow([key] + [format_config_value(v) for v in values])
