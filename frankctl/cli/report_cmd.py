"""`frankctl report RUN_DIR [RUN_DIR ...]`: figures, table and one page from run directories."""
from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from frankctl.cli.common import os_error_text, out_path, stage_progress
from frankctl.userfiles import ConfigError

# frankctl.report (matplotlib) is imported where a report is made, not here: `frankctl --help`
# imports every command module, and must answer at once (tests/cli/test_lazy_imports.py).


def check_out_dir(out_dir: Path) -> None:
    """Before any run is read: ``out_dir`` is a directory, or can be made in its nearest existing
    ancestor (writable, on a writable file system); ReportError naming it otherwise (issue 28)."""
    from frankctl.report import ReportError  # here, not at module level: --help must stay light

    if out_dir.exists() and not out_dir.is_dir():
        raise ReportError(f"--out {out_dir}: is a file, not a directory; the report needs a directory")
    anc = out_dir if out_dir.exists() else next((p for p in out_dir.parents if p.exists()), Path("."))
    if not anc.is_dir():
        raise ReportError(f"--out {out_dir}: {anc} is a file, not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):  # EROFS counts too, root included
        raise ReportError(f"--out {out_dir}: cannot be written ({anc} is read-only or not writable)")


def _cell(key: str, row: dict) -> str:
    from frankctl.report.tables import COLUMNS, format_cell

    return format_cell(next(c for c in COLUMNS if c.key == key), row.get(key))


def _pm(mean: float, std: float, fmt: str) -> str:
    """mean ± std for the terminal table; the page and report.csv have them apart."""
    if mean != mean:  # NaN: the run has no such column
        return "–"
    return f"{mean:{fmt}} ± {std:{fmt}}"


MAX_REPORT_HOPS = 1000  # hops drawn by one report (docs/limits.md)


def parse_hops(text: str | None) -> list[int] | None:
    """'3,5-7' -> [3, 5, 6, 7]; None or '' -> None (the report picks hops itself).
    At most MAX_REPORT_HOPS hops, counted before any list is built."""
    if text is None or not text.strip():
        return None
    hops: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part[1:]:
                lo, hi = part.split("-", 1)
                a, b = int(lo), int(hi)
                if b < a:
                    raise ValueError
                if b - a + 1 + len(hops) > MAX_REPORT_HOPS:
                    raise OverflowError
                hops.extend(range(a, b + 1))
            else:
                hops.append(int(part))
        except OverflowError:
            raise ValueError(f"--hops: {part[:40]!r} asks for more than {MAX_REPORT_HOPS} hops; "
                             f"a report draws at most {MAX_REPORT_HOPS}") from None
        except ValueError:
            raise ValueError(f"--hops: {part[:40]!r} is not a hop number or range like 5-7") from None
        if len(hops) > MAX_REPORT_HOPS:
            raise ValueError(f"--hops: more than {MAX_REPORT_HOPS} hops; a report draws at most {MAX_REPORT_HOPS}")
    if any(h < 0 for h in hops):
        raise ValueError("--hops: hop numbers start at 0")
    return sorted(set(hops))


def default_out_dir(run_dirs: list[Path], now: datetime | None = None) -> Path:
    """Where `frankctl report` writes without --out: RUN/report for one run, else results/report_<UTC stamp>."""
    if len(run_dirs) == 1:
        return run_dirs[0] / "report"
    stamp = (now or datetime.now(timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    base = Path("results") / f"report_{stamp}"
    out, n = base, 1
    while out.exists():  # a comparison is never written over another
        out, n = base.with_name(f"{base.name}-{n}"), n + 1
    return out


def _write_sweep_report(make, out_dir: Path, done: str) -> None:
    """Run one of the sweep report writers, list what it wrote; a ReportError is exit 2."""
    from frankctl.report import ReportError

    try:
        paths = make(out_dir)
    except (ReportError, ConfigError) as exc:
        typer.echo(f"frankctl report: {exc}", err=True)
        raise typer.Exit(2) from None
    for p in paths:
        typer.echo(str(p))
    typer.echo(f"{done}: {len(paths)} files in {out_dir}")


def _sweep(sweep_dir: Path, out: Path | None) -> None:
    from frankctl.report.sweep_figures import sweep_report

    out_dir = out if out is not None else sweep_dir / "report"
    _write_sweep_report(lambda d: sweep_report(sweep_dir, d), out_dir, "sweep report")


def _sweeps(dirs: list[Path], sweeps: list[Path], out: Path | None) -> None:
    from frankctl.report.sweep_figures import sweep_comparison

    if len(sweeps) != len(dirs):
        other = next(d for d in dirs if d not in sweeps)
        typer.echo(f"frankctl report: {other}: not a sweep directory (no sweep.json); sweeps are "
                   f"compared with sweeps, runs with runs", err=True)
        raise typer.Exit(2)
    out_dir = out if out is not None else default_out_dir(dirs)
    _write_sweep_report(lambda d: sweep_comparison(sweeps, d), out_dir, f"sweep comparison of {len(sweeps)} sweeps")


def report_command(
    run_dirs: Annotated[
        list[Path],
        typer.Argument(help="Run directories (results/<run>); several are compared.",
                       show_default=False),
    ],
    out: Annotated[
        Optional[Path],
        typer.Option("--out", "-o", parser=out_path, help="Output directory [default: <run>/report for one run, "
                     "results/report_<timestamp> for several]", show_default=False),
    ] = None,
    hops: Annotated[
        Optional[str],
        typer.Option("--hops", help="Hops for the stance figures and animation, e.g. '3,5-7', "
                     "counted from 1 as the figures count them (steps.csv's step + 1).",
                     show_default=False),
    ] = None,
    no_animation: Annotated[
        bool, typer.Option("--no-animation", help="Skip the GIF (the slowest part).")
    ] = False,
    style: Annotated[
        str, typer.Option("--style", help="Figure preset: screen (6.4 in, 110 dpi), ieee-column "
                          "(3.5 in, 300 dpi, 7 pt) or ieee-double (7.16 in, 300 dpi, 8 pt).")
    ] = "screen",
    fmt: Annotated[
        str, typer.Option("--format", help="File written next to each figure's PNG: pdf "
                          "(fonts embedded), svg, or png (PNG only).")
    ] = "pdf",
) -> None:
    """Turn run directories into the paper's figures, a summary table and report.html.

    A sweep directory (from `frankctl sweep`) gets its own figures: each metric against each
    axis, and heat maps for two-axis grids.
    """
    from frankctl.report import ReportError, make_report
    from frankctl.report.figures import FORMATS, PRESETS

    if style not in PRESETS:
        typer.echo(f"frankctl report: --style {style!r}: must be one of {', '.join(PRESETS)}",
                   err=True)
        raise typer.Exit(2)
    if fmt not in FORMATS:
        typer.echo(f"frankctl report: --format {fmt!r}: must be one of {', '.join(FORMATS)}",
                   err=True)
        raise typer.Exit(2)
    sweeps = [d for d in run_dirs if (d / "sweep.json").is_file()]
    if len(run_dirs) == 1 and sweeps:
        _sweep(run_dirs[0], out)
        return
    if sweeps:
        _sweeps(run_dirs, sweeps, out)
        return
    try:
        hop_list = parse_hops(hops)
        if hop_list is not None:
            # a person types the numbers the figures show; the report API takes steps.csv's
            # 0-based indices
            if 0 in hop_list:
                raise ValueError("--hops: hops are counted from 1, as the figures show them")
            hop_list = [h - 1 for h in hop_list]
        out_dir = out if out is not None else default_out_dir(run_dirs)
        check_out_dir(out_dir)
        with stage_progress("report") as progress:
            result = make_report(run_dirs, out_dir, hops=hop_list, animate=not no_animation,
                                 style=style, fmt=fmt, progress=progress)
    except (ReportError, ValueError, ConfigError, FileExistsError) as exc:
        typer.echo(f"frankctl report: {exc}", err=True)
        raise typer.Exit(2) from None
    except OSError as exc:  # a read-only, full or too long --out, an unreadable run file: the path
        typer.echo(f"frankctl report: {os_error_text(exc)}", err=True)
        raise typer.Exit(2) from None

    # Metrics down, runs across: a few runs with long names fit an 80-column terminal.
    table = Table(title="frankctl report")
    table.add_column("")
    for row in result.rows:
        table.add_column(Text(row["run"]), justify="right", overflow="fold",
                         style=None if row["complete"] else "yellow")
    lines = [
        ("controller", lambda r: r["controller"] or "–"),
        ("status", lambda r: r["status"] + ("" if r["complete"] else " (incomplete)")),
        ("hops", lambda r: str(r["hops"])),
    ]
    # a step-length run has no apex commands: rows of "– ± –" say nothing
    if any(r["apex_error_pct_mean"] == r["apex_error_pct_mean"] for r in result.rows):
        lines += [
            ("apex error, all hops [% of clearance]",
             lambda r: _pm(r["apex_error_pct_mean"], r["apex_error_pct_std"], ".2f")),
            # the same errors per commanded apex height instead of clearance (docs/paper.md)
            ("apex error, all hops [% of height]", lambda r: _pm(r["apex_error_height_pct_mean"],
                                                                r["apex_error_height_pct_std"], ".2f")),
        ]
    if any(r["step_length_error_mean"] == r["step_length_error_mean"] for r in result.rows):
        lines.append(("step-length error [mm]", lambda r: _pm(
            1e3 * r["step_length_error_mean"], 1e3 * r["step_length_error_std"], ".3f")))
    lines += [
        ("peak current [A]", lambda r: _cell("u_peak_max", r)),
        ("saturated share [%]", lambda r: _cell("sat_share", r)),
        ("plan p50 / p99 [ms]",
         lambda r: f"{_cell('plan_ms_p50', r)} / {_cell('plan_ms_p99', r)}"),
    ]
    for name, cell in lines:
        # Text, not markup: "[ms]" would otherwise be read as a style tag and vanish.
        table.add_row(Text(name), *(Text(cell(r)) for r in result.rows))
    Console().print(table)
    from frankctl.report.tables import clamped_hops_note

    for note in filter(None, (clamped_hops_note(r) for r in result.runs)):
        typer.echo(note)
    for warning in result.warnings + _ended_without_a_word(run_dirs):
        typer.echo(f"warning: {warning}", err=True)
    typer.echo(f"report: {result.html}")


def _ended_without_a_word(run_dirs: list[Path]) -> list[str]:
    """A run whose status.json still says running but whose writer is gone (killed hard) is
    reported on as "running" by the tables: the warning says what `frankctl status` would."""
    from frankctl.cli.status_cmd import run_state

    out = []
    for d in run_dirs:
        try:
            state, line = run_state(d)
        except ValueError:
            continue  # the report said what it could not read
        if state == "ended_without_a_word":
            out.append(f"{d}: {line}")
    return out
