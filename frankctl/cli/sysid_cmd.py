"""`frankctl sysid fit|excite`: identify the robot's parameters from logs; excite it to get them.

Registered by the main app as ``app.add_typer(sysid_app, name="sysid")``.
"""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from frankctl.cli.common import os_error_text, out_path, stage_progress, user_errors
from frankctl.sysid.errors import SysidError
from frankctl.userfiles import ConfigError

sysid_app = typer.Typer(no_args_is_help=True, add_completion=False,
                        help="System identification: fit robot parameters to logs, with uncertainty; "
                             "run excitation experiments.")
console = Console()
err = Console(stderr=True)


def _fail(cmd: str, msg: str) -> None:
    err.print(f"[bold red]frankctl sysid {cmd}:[/] {escape(msg)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def report_dir_for(out: Path) -> Path:
    """fitted.yaml -> fitted_report/ next to it."""
    return out.with_name(out.stem + "_report")


@sysid_app.command("fit")
def fit_cmd(
    logs: list[Path] = typer.Argument(..., help="run directories (or their trace.csv) or user CSVs (docs/sysid.md)",
                                      show_default=False),
    params: Path = typer.Option(Path("configs/frank.yaml"), "--params", help="robot parameters: the prior, and "
                                "the values of everything not fitted"),
    fit: str = typer.Option("k,gamma,b1,f1,b2,f2,b3", "--fit", help="comma-separated parameters to fit"),
    out: Path = typer.Option(Path("fitted.yaml"), "--out", parser=out_path, help="fitted params file (same schema as --params); "
                             "the report goes to <out stem>_report/ beside it"),
    holdout_every: int = typer.Option(5, "--holdout-every", min=0,
                                      help="hold out every N-th chunk of each kind for validation (0: none)"),
    chunk_s: float = typer.Option(0.5, "--chunk-s", min=0.05, help="longest chunk simulated from one initial state [s]"),
    no_output_error: bool = typer.Option(False, "--no-output-error", help="stop at the equation-error estimate"),
    allow_robot_mismatch: bool = typer.Option(False, "--allow-robot-mismatch",
                                              help="accept logs recorded with other values of the held parameters"),
    truth: Optional[Path] = typer.Option(None, "--truth", help="synthetic studies: a params file, or a simulated "
                                         "run directory (its recorded plant), to compare against in the report"),
    force: bool = typer.Option(False, "--force", help="overwrite --out and its report directory, and write a "
                               "fit even when its held-out validation is worse than the prior's"),
) -> None:
    """Fit the chosen parameters to logged data; write a params file and a report.

    A fit whose held-out validation (mean NRMSE over the channels) is worse than the prior's is
    refused (exit 1, the report still written) unless --force."""
    from frankctl.sysid import fit as F
    from frankctl.sysid import logs as io
    from frankctl.sysid.validate import plot_residuals, plot_validation
    from frankctl.report.fitpage import write_fit_report

    report_dir = report_dir_for(out)
    notes: list[str] = []
    try:
        if out.exists() and not force:
            raise FileExistsError(f"{out} exists; pass --force to overwrite it")
        io.check_fit_outputs(out, report_dir)
        prior = io.load_params_file(params)
        names = F.parse_fit_names(fit)
        F.influences(prior, names)
        loaded = [io.read_log(p) for p in logs]
        io.check_robot(loaded, prior, str(params), names, allow_robot_mismatch)
        true_params = None
        if truth is not None:
            true_params = io.read_log(truth).plant_params if truth.is_dir() else io.load_params_file(truth)
            if true_params is None:
                raise SysidError(f"--truth {truth}: the run directory does not record its robot (config.yaml)")
        with stage_progress("sysid fit", every_s=10.0) as say:
            # the fit's (stage, evaluations, cost): a line per stage and every 10 s in a log
            def progress(stage: str, n: int, cost: float) -> None:
                say(stage, f", {n} evaluations, cost {cost:.4g}" if n else "")

            opts = F.FitOptions(max_chunk_s=chunk_s, holdout_every=holdout_every, output_error=not no_output_error,
                                progress=progress)
            res = F.fit([lg.arrays for lg in loaded], prior, names, opts)
        fitted_nrmse, prior_nrmse = res.validation.mean_nrmse()
        refused = res.validation.worse_than_prior() and not force
        notes = [n for lg in loaded for n in lg.notes] + res.notes
        stamp = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        # the command line as an equivalent argv, so the params file says how to reproduce it
        cmd = ["frankctl", "sysid", "fit", *map(str, logs), "--params", str(params), "--fit", ",".join(names),
               "--out", str(out), "--holdout-every", str(holdout_every), "--chunk-s", f"{chunk_s:g}"]
        cmd += (["--no-output-error"] if no_output_error else []) + (
            ["--allow-robot-mismatch"] if allow_robot_mismatch else []) + (["--truth", str(truth)] if truth else [])
        header = [f"fitted by `{' '.join(cmd)}` on {stamp}",
                  f"prior: {params} (params hash {prior.params_hash()}); fitted: {', '.join(names)}",
                  f"logs: {', '.join(str(lg.run_dir or lg.path) for lg in loaded)}",
                  f"report: {report_dir}"]
        if truth is not None:
            header.append(f"truth for comparison: {truth}")
        if refused:
            header.append(f"NOT WRITTEN to {out}: the held-out validation is worse than the prior's")
        md = F.markdown(res, header, true_params)
        figs = {"validation": plot_validation(res.validation),
                "residuals": plot_residuals(res.dataset, res.oe.chunks, F.fitted_traces(res), res.oe.sigma)
                if res.oe else None}
        write_fit_report(report_dir, F.tables(res, true_params), md, F.summary(res) | {"header": header},
                            {k: v for k, v in figs.items() if v is not None}, force)
        if not refused:
            io.write_text_new(out, io.params_yaml(res.params, header), force=True)
    except (SysidError, ConfigError) as exc:
        _fail("fit", str(exc))
    except OSError as exc:  # ENOSPC, EROFS, ENAMETOOLONG, EISDIR, ENOTDIR: the path, one line
        _fail("fit", os_error_text(exc) if exc.filename is not None else str(exc))
    for note in notes:
        err.print(f"note: {escape(note)}", highlight=False)
    t = Table(title=f"fitted {', '.join(names)}")
    for c in ("parameter", "prior", "estimate", "std. error", "95 % interval"):
        t.add_column(c, justify="right" if c != "parameter" else "left")
    for r in res.table:
        t.add_row(r.name, f"{r.prior:.5g}", f"{r.estimate:.6g}", f"{r.se:.3g} ({100 * r.rel_se:.2f} %)",
                  f"[{r.ci_low:.6g}, {r.ci_high:.6g}]")
    console.print(t)
    if res.validation.scores:
        v = Table(title="held-out validation (NRMSE)")
        for c in ("channel", "fitted", "prior"):
            v.add_column(c)
        for s in res.validation.scores:
            v.add_row(s.label, f"{s.nrmse:.4f}", f"{s.nrmse_prior:.4f}")
        console.print(v)
    for w in res.warnings:
        err.print(f"[yellow]warning:[/] {escape(w)}", highlight=False, soft_wrap=True)
    if refused:
        # The report is written (it is how to see why); the params file is not, so nothing
        # downstream picks up a fit that predicts worse than its own starting point. Exit 1: the
        # input was valid, the result is not one to use.
        err.print(f"[bold red]frankctl sysid fit:[/] {escape(str(out))} not written: the fit predicts the held-out "
                  f"chunks worse than the prior (mean NRMSE {fitted_nrmse:.3g} against {prior_nrmse:.3g}); a unit "
                  f"mistake in a log, or a model that cannot explain it? report: {escape(str(report_dir / 'report.md'))}; "
                  "--force writes the fit anyway", highlight=False, soft_wrap=True)
        raise typer.Exit(1)
    console.print(f"params: {out}\nreport: {report_dir / 'report.md'}", highlight=False)


@sysid_app.command("excite")
def excite_cmd(
    config: Path = typer.Argument(..., help="excitation config, e.g. configs/sysid_excite.yaml", show_default=False),
    port: Optional[str] = typer.Option(None, "--port", help="run on the robot (or `frankctl emulate`) over this "
                                       "serial port / pyserial URL instead of in simulation"),
    baud: int = typer.Option(921_600, "--baud", help="with --port: serial baud rate"),
    yes: bool = typer.Option(False, "--yes", help="with --port: arm and start every episode without asking"),
    bench_clamped: bool = typer.Option(False, "--bench-clamped", help="with --port: state that the body is clamped "
                                       "in a fixture during bench episodes (the host cannot see it; their rows get "
                                       "held=1). Required if the config has bench episodes"),
    out: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="run directory (default: a new one under results/)"),
    set_: list[str] = typer.Option([], "--set", help="override a config value: dotted.key=value (repeatable)"),
    seed: Optional[int] = typer.Option(None, "--seed", help="random seed (chirp phases, drop heights, sensor noise)"),
) -> None:
    """Run an excitation experiment (SEA chirps on the bench, drops onto the leg); writes a run directory."""
    from frankctl.sysid import logs as io
    from frankctl.sysid.excite import run_excitation

    cmd = ["frankctl", "sysid", "excite", str(config)] + [a for s in set_ for a in ("--set", s)]
    cmd += (["--seed", str(seed)] if seed is not None else []) + (["--out", str(out)] if out else [])
    status, reason = "completed", ""
    with user_errors():
        cfg = io.load_excite_config(config, set_, seed)
        if port is not None:
            from frankctl.experiments.excite_link import check_hardware_config, run_excite_hardware

            cmd += ["--port", port, "--baud", str(baud)] + (["--yes"] if yes else []) + (
                ["--bench-clamped"] if bench_clamped else [])
            try:
                check_hardware_config(cfg, bench_clamped)
            except SysidError as exc:
                _fail("excite", str(exc))
            hw = run_excite_hardware(cfg, port, baud=baud, assume_yes=yes, bench_clamped=bench_clamped,
                                     confirm=lambda q: typer.confirm(q, default=False), out=out, overrides=set_,
                                     argv=cmd, stem=config.stem,
                                     on_episode=lambda e: err.print(f"episode {e['episode']} ({e['kind']}): "
                                                                    f"{e['rows']} samples, {escape(e['ended'])}",
                                                                    highlight=False))
            res, path, status, reason = hw.result, hw.run_dir, hw.status, hw.reason
        else:
            res = run_excitation(cfg)
            path = io.write_excite_run(out, cfg, res, set_, cmd, stem=config.stem)
    t = Table(title=f"excitation {path}")
    for c in ("episode", "kind", "samples", "ended"):
        t.add_column(c)
    for e in res.episodes:
        t.add_row(str(e["episode"]), e["kind"], str(e["rows"]), escape(e["ended"]))
    console.print(t)
    console.print(f"log: {path}\nfit it with: frankctl sysid fit {path} --params <robot params>", highlight=False)
    if status != "completed":
        _fail("excite", f"{status}: {reason} (zero current and DISARM were sent; the rows measured so far are in "
                        f"{path})")
