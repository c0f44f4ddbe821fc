"""`frankctl simulate CONFIG`: one simulated experiment into a run directory."""
from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.markup import escape
from rich.table import Table

from frankctl.cli.common import (ROBOT_HELP, err_console, error_line, interruptible, status_text, user_errors,
                                 out_path, warn_implausible, with_robot)

console = Console()


def summary_table(summary: dict, run_dir: Path | None, steps: list[dict] | None = None) -> Table:
    """The console table `frankctl simulate` prints from a run's summary.json (and its steps,
    for the apex error over the hops in reach when some were clamped)."""
    t = Table(title=f"run {run_dir}" if run_dir else "run", show_header=True)
    t.add_column("metric")
    t.add_column("value", justify="right")
    def f(v, fmt="{:.3f}"):
        return "–" if v is None or v != v else fmt.format(v)
    rows = [
        ("status", status_text(summary["status"], summary["reason"])),
        ("hops", f"{summary['hops']}/{summary['hops_requested']}"),
    ]
    clamped = int(summary.get("clamped_commands", 0) or 0)
    # a step-length run has no apex commands: its apex rows would read "– ± –"
    if summary.get("kind") not in ("step_length", "foothold"):
        among = f", {clamped} clamped among them" if clamped else ""
        rows += [
            (f"apex error mean ± std, all hops{among} [% of clearance]",
             f"{f(summary['apex_error_pct_mean'])} ± {f(summary['apex_error_pct_std'])}"),
            ("apex error mean ± std, all hops [% of height]",
             f"{f(summary.get('apex_error_height_pct_mean'))} ± {f(summary.get('apex_error_height_pct_std'))}"),
        ]
        if clamped and steps:
            import math

            import numpy as np

            # the error against commands the robot could reach, beside the headline
            e = np.array([s["apex_error_pct"] for s in steps if s.get("clamped") != 1], float)
            e = e[np.isfinite(e)]
            mean = float(e.mean()) if e.size else math.nan
            std = float(e.std(ddof=1)) if e.size > 1 else (0.0 if e.size else math.nan)
            rows.append((f"apex error mean ± std, the {e.size} hops in reach [% of clearance]",
                         f"{f(mean)} ± {f(std)}"))
        rows += [
            ("apex error max [%]", f(summary["apex_error_pct_max"])),
            ("apex error mean, hops 3+ [%]", f(summary.get("apex_error_pct_mean_hop3on"))),
            ("commands out of reach (clamped)", str(clamped)),
        ]
    rows.append(("apex speed error |mean| / max, hops 5+ [%]",
                 f"{f(summary.get('xdot_error_pct_abs_mean_hop5on'), '{:.2f}')} / "
                 f"{f(summary.get('xdot_error_pct_abs_max_hop5on'), '{:.2f}')}"))
    if "step_length_error_mean" in summary:
        rows.append(("step-length error mean ± std [mm]",
                     f"{f(summary['step_length_error_mean'] * 1e3)} ± {f(summary['step_length_error_std'] * 1e3)}"))
    rows += [
        ("stance |L - L_ref| RMS [mm]", f(summary["L_rms_mm_mean"], "{:.4f}")),
        ("peak |u_leg| [A]", f(summary["u_peak_max"], "{:.2f}")),
        # in %, as the report's tables (frankctl/report/tables.py COLUMNS); summary.json keeps 0..1
        ("saturated share of stance [%]", f(100.0 * summary["sat_share"], "{:.2f}")),
        ("plan time p50 / p99 [ms]", f"{f(summary['plan_ms_p50'])} / {f(summary['plan_ms_p99'])}"),
        ("simulated / wall [s]", f"{f(summary['sim_time_s'], '{:.2f}')} / {f(summary['wall_s'], '{:.2f}')}"),
    ]
    for k, v in rows:
        t.add_row(escape(k), escape(v))
    return t


def simulate(
    config: Path = typer.Argument(..., help="experiment config YAML, e.g. configs/apex_height.yaml", exists=False),
    set_: list[str] = typer.Option([], "--set", metavar="KEY=VALUE",
                                   help="override a config value: dotted.key=value (repeatable)"),
    robot: Optional[Path] = typer.Option(None, "--robot", metavar="FILE", help=ROBOT_HELP),
    seed: Optional[int] = typer.Option(None, "--seed", help="random seed (sensor noise, rough ground)"),
    out: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="run directory (default: a new one under results/)"),
    no_trace: bool = typer.Option(False, "--no-trace", help="skip trace.csv (controller-rate log)"),
    trace_format: str = typer.Option("csv", "--trace-format",
                                     help="trace file: csv (trace.csv) or arrow (trace.arrows, Arrow IPC "
                                          "stream: columnar binary, far cheaper to write)"),
    report: bool = typer.Option(False, "--report", help="write the report into the run directory at the end"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
) -> None:
    """Run an apex-height or step-length experiment in simulation."""
    from frankctl.config.load import load_experiment
    from frankctl.experiments.loop import clamp_warning
    from frankctl.experiments.compile import compile_status
    from frankctl.experiments.simulate import COMPILE_NOTE, run_simulation
    from frankctl.runs import FINAL_STATUSES
    from frankctl.traceio import TRACE_FORMATS

    if trace_format not in TRACE_FORMATS:
        error_line(f"--trace-format {trace_format!r}: must be one of {', '.join(TRACE_FORMATS)}")
        raise typer.Exit(2)
    with user_errors(), interruptible() as stop:
        overrides = with_robot(set_, robot)
        cfg, _ = load_experiment(config, overrides, seed)
        warn_implausible(cfg)
        with Progress(TextColumn("[bold]hops"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      TextColumn("{task.fields[last]}"), console=console, disable=quiet, transient=True) as bar:
            task = bar.add_task("hops", total=cfg.n_hops, last="")

            compiling = ExitStack()  # the compile's progress, closed (its total said) at the first hop

            def on_hop(i: int, row: dict) -> None:
                compiling.close()
                bar.update(task, advance=1, last=f"apex err {row['apex_error_pct']:.2f} %")
                if row.get("clamped") == 1:
                    console.print(f"[yellow]{escape(clamp_warning(cfg, i, row))}[/]")

            # the command line as an equivalent argv, so a run records how to reproduce it
            argv = ["frankctl", "simulate", str(config)] + (["--robot", str(robot)] if robot else [])
            for s in set_:
                argv += ["--set", s]
            argv += (["--seed", str(seed)] if seed is not None else []) + (["--out", str(out)] if out else [])
            argv += (["--no-trace"] if no_trace else []) + (["--report"] if report else [])
            argv += ["--trace-format", trace_format] if trace_format != "csv" else []
            # a cold cache compiles for minutes before the first hop: say what compiles as it goes
            with compiling:
                def on_compile() -> None:
                    err_console.print(f"{COMPILE_NOTE} ...", highlight=False)
                    compiling.enter_context(compile_status(
                        lambda line: err_console.print(escape(line), highlight=False)))

                res = run_simulation(cfg, out=out, overrides=overrides, stem=config.stem, trace=not no_trace,
                                     trace_format=trace_format, argv=argv, on_hop=on_hop, on_compile=on_compile)
    console.print(summary_table(res.summary, res.run_dir, res.steps))
    if report:
        from frankctl.report import make_report

        rep = make_report([res.run_dir], res.run_dir / "report")
        console.print(f"report: {rep.out_dir / 'report.html'}")
    if res.summary["status"] == "interrupted":
        raise typer.Exit(stop.exit_code)
    if res.summary["status"] not in FINAL_STATUSES:
        raise typer.Exit(1)
