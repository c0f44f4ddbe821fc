"""`frankctl sweep SWEEP.yaml`: a parameter study or Monte Carlo run of many simulate points on Dask."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table
from rich.text import Text

from frankctl.cli.common import ROBOT_HELP, err_console, error_line, out_path, user_errors, with_robot

console = Console()


def default_out(plan) -> Path:
    """results/sweeps/<sweep name>: where `frankctl sweep` writes without --out."""
    # Fixed, not timestamped: running the same command again finds the sweep to --resume.
    return Path("results") / "sweeps" / plan.name


def _num(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _stats(values: list[float]) -> tuple[float, float, float, float]:
    import numpy as np

    a = np.array([v for v in values if v == v], dtype=float)
    if a.size == 0:
        return (math.nan,) * 4
    return float(a.mean()), float(np.percentile(a, 50)), float(np.percentile(a, 95)), float(a.max())


def _f(v: float, fmt: str = "{:.3f}") -> str:
    return "–" if v != v else fmt.format(v)


def result_tables(plan, rows: list[dict[str, str]], sweep_dir: Path) -> list[Table]:
    """The console tables of a finished sweep: point counts by status, metric statistics in the
    units the report shows (sat_share in %, step-length errors in mm; points.csv keeps SI), and
    the best points, the same ranking as the sweep report's page (frankctl/sweep/best.py)."""
    from frankctl.report.labels import quantity
    from frankctl.runs import COMPLETED_STATUSES
    from frankctl.sweep.best import best_points, shown_columns

    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    title = f"sweep {plan.name}: {len(rows)}/{len(plan.points)} points  (" + ", ".join(
        f"{n} {s}" for s, n in sorted(counts.items())) + ")"
    t = Table(title=Text(title), caption=Text(f"{sweep_dir / 'points.csv'} keeps SI units"))
    t.add_column("metric (completed points)", overflow="fold")
    t.add_column("unit", overflow="fold")
    for c in ("mean", "p50", "p95", "max"):
        t.add_column(c, justify="right")
    ok = [r for r in rows if r["status"] in COMPLETED_STATUSES]
    for m in plan.spec.metrics:
        q = quantity(m)
        t.add_row(Text(m), Text(q.unit), *(Text(_f(v * q.scale)) for v in _stats([_num(r[m]) for r in ok])))
    tables = [t]
    headline = plan.spec.metrics[0]
    shown = shown_columns([{"column": a.column, "kind": a.kind} for a in plan.axes])
    best = best_points(rows, headline)
    if best and shown and len(shown) <= 6:
        # one row per setting, one column per point: the dotted keys are too long to be column
        # headers (rich cut them to "controller.poles.omeg…" in an 80-column terminal)
        b = Table(title=Text(f"best points by {headline} (smallest first)"))
        b.add_column(Text("setting [unit]"), overflow="fold")
        for k in range(len(best)):
            b.add_column(f"#{k + 1}", justify="right")
        b.add_row(Text("point"), *(Text(r["point"]) for r in best))
        for c in shown + [headline]:
            q = quantity(c)
            unit = f" [{q.unit}]" if q.unit else ""
            b.add_row(Text(c + unit), *(Text(_value(r[c], q.scale)) for r in best))
        tables.append(b)
    return tables


def _value(text: str, scale: float) -> str:
    """A points.csv cell in its display unit; a category (a ground profile) as it is."""
    v = _num(text)
    return text if v != v else f"{v * scale:.4g}"


def sweep_command(
    sweep: Annotated[Path, typer.Argument(help="sweep file, e.g. configs/sweep_gains.yaml", show_default=False)],
    scheduler: Annotated[Optional[str], typer.Option(
        "--scheduler", help="address of a running dask scheduler, e.g. tcp://host:8786 "
        "[default: a LocalCluster on this machine]", show_default=False)] = None,
    workers: Annotated[Optional[int], typer.Option(
        "--workers", "-w", min=1, help="local worker processes [default: CPU count]", show_default=False)] = None,
    out: Annotated[Optional[Path], typer.Option(
        "--out", "-o", parser=out_path, help="sweep directory [default: results/sweeps/<name>]", show_default=False)] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="continue the sweep in the directory: points already in points.csv are skipped")] = False,
    retry_failed: Annotated[bool, typer.Option(
        "--retry-failed", help="with --resume, also run again the points recorded as errors")] = False,
    run_dirs: Annotated[bool, typer.Option(
        "--run-dirs", help="also keep a run directory per point (no trace.csv) under <out>/runs; "
        "workers write it, so a remote cluster needs a shared filesystem")] = False,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="expand and validate every point, print the axes, run nothing")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress bar")] = False,
    set_: Annotated[list[str], typer.Option(
        "--set", help="override a config value at every point: dotted.key=value (repeatable; recorded in "
        "sweep.json)", metavar="KEY=VALUE")] = [],
    robot: Annotated[Optional[Path], typer.Option("--robot", metavar="FILE", help=ROBOT_HELP + " (every point)",
                                                  show_default=False)] = None,
) -> None:
    """Run a sweep (grid, Monte Carlo, seeds, ground profiles) of simulate points on Dask."""
    from frankctl.runs.signals import stop_signals
    from frankctl.sweep.run import SchedulerError, check_scheduler, prepare_sweep_dir, run_sweep
    from frankctl.sweep.spec import load_sweep

    with user_errors():
        if scheduler and workers:
            error_line("--workers sizes the local cluster; it has no effect with --scheduler")
            raise typer.Exit(2)
        if retry_failed and not resume:
            error_line("--retry-failed needs --resume")
            raise typer.Exit(2)
        plan = load_sweep(sweep, with_robot(set_, robot))
        sweep_dir = out if out is not None else default_out(plan)
        axes = ", ".join(f"{a.column} ({a.kind})" for a in plan.axes) or "none"
        console.print(f"sweep [bold]{escape(plan.name)}[/]: {len(plan.points)} points validated; "
                      f"axes: {escape(axes)}", highlight=False)
        if dry_run:
            return
        if scheduler:  # before anything is created: a sweep that cannot start leaves nothing behind
            try:
                check_scheduler(scheduler)
            except SchedulerError as exc:
                error_line(str(exc))
                raise typer.Exit(2) from None
        # Before the progress bar: a directory that holds another sweep is a plain user error.
        prepare_sweep_dir(plan, sweep_dir, resume)
        with Progress(TextColumn("[bold]points"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      TimeRemainingColumn(), TextColumn("{task.fields[note]}"), console=console,
                      disable=quiet, transient=False) as bar:
            from frankctl.experiments.simulate import COMPILE_NOTE, compile_cache_cold

            # each worker compiles on a cold cache: say why the bar sits at 0 for a while
            starting = "starting workers" + (f"; {COMPILE_NOTE}" if compile_cache_cold() else "")
            task = bar.add_task("points", total=len(plan.points), note=starting, start=False)
            failed = 0

            def on_start(total: int, done: int, n_workers: int) -> None:
                where = scheduler or "local cluster"
                note = "all already done" if done == total else (
                    f"{n_workers} workers on {where}" + (f", {done} already done" if done else "")
                    + (f"; {COMPILE_NOTE}" if done < total and compile_cache_cold() else ""))
                bar.update(task, completed=done, note=escape(note))
                bar.start_task(task)

            def on_point(row: dict[str, str]) -> None:
                nonlocal failed
                failed += row["status"] == "error"
                note = f"last: point {row['point']} {row['status']}" + (f", {failed} errors" if failed else "")
                bar.update(task, advance=1, note=escape(note))

            try:
                # resume=True: the directory was prepared (or checked) just above.
                with stop_signals():  # SIGTERM like Ctrl-C: points.csv and sweep.json kept, session marked
                    res = run_sweep(plan, sweep_dir, scheduler=scheduler, workers=workers, resume=True,
                                    retry_failed=retry_failed, run_dirs=run_dirs, on_start=on_start,
                                    on_point=on_point)
            except SchedulerError as exc:
                error_line(str(exc))
                raise typer.Exit(2) from None
            except KeyboardInterrupt:
                err_console.print(f"interrupted: finished points are in {sweep_dir / 'points.csv'}; "
                                  f"run again with --resume to continue", highlight=False)
                raise typer.Exit(130) from None
    for t in result_tables(plan, res.rows, sweep_dir):
        console.print(t)
    if res.ran:
        console.print(f"{len(res.ran)} points in {res.wall_s:.1f} s on {res.workers} workers "
                      f"({res.points_per_s:.1f} points/s); {res.skipped} skipped as already done", highlight=False)
    else:
        console.print(f"nothing to run: all {len(res.rows)} points were already done", highlight=False)
    errors = [r for r in res.rows if r["status"] == "error"]
    for r in errors[:3]:
        err_console.print(f"point {r['point']} error: {escape(r['error'])}", highlight=False)
    if errors:
        err_console.print(f"{len(errors)} points failed (status error in points.csv); "
                          "--resume --retry-failed runs them again", highlight=False)
        raise typer.Exit(1)
