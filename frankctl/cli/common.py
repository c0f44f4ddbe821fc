"""Shared CLI plumbing: clear errors without tracebacks."""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape

from frankctl.userfiles import ConfigError, UserFileError  # not frankctl.config: pydantic and numpy, for --help

err_console = Console(stderr=True)


def _patch_help() -> None:
    """Help that reads like click's: no ``<bool>`` after a flag (it takes no value),
    ``CONFIG`` rather than ``{config}`` (which reads as an unfilled template) in usage lines,
    and brackets kept. Typer renders these in the methods patched here; every frankctl app
    imports this module, and tests/cli/test_config_cli.py checks the help of each command."""
    from typer.core import TyperArgument, TyperOption

    if getattr(TyperOption, "_frankctl_patched", False):
        return
    shown = TyperOption.display_type_rich

    def display_type_rich(self, ctx):
        return None if self.is_flag and not self.count else shown(self, ctx)

    def usage_name(self):
        name = self.metavar if self.metavar is not None else (self.name or "").upper()
        return (name if self.required else f"[{name}]") + ("..." if self.nargs != 1 else "")

    # Help strings carry units in brackets ("[ms]", "[A]", "[default: ...]"); read as rich
    # markup they would vanish, so help text is shown literally (frankctl uses no markup there).
    # typer.rich_utils (rich.markdown, a quarter of a second) is only imported when help is
    # rendered, so the patch is applied there too: `frankctl --version` does not pay for it.
    from typer.core import TyperCommand, TyperGroup

    def patch_rich_utils() -> None:
        from rich.markup import escape as _escape
        from typer import rich_utils

        if getattr(rich_utils, "_frankctl_patched", False):
            return
        make_text = rich_utils._make_rich_text

        def literal_text(*, text: str, style: str = "", markup_mode):
            return make_text(text=_escape(text) if markup_mode == "rich" else text, style=style,
                             markup_mode=markup_mode)

        rich_utils._make_rich_text = literal_text
        rich_utils._frankctl_patched = True

    for cls in (TyperCommand, TyperGroup):
        def format_help(self, ctx, formatter, _shown=cls.format_help):
            patch_rich_utils()
            return _shown(self, ctx, formatter)

        cls.format_help = format_help
    TyperOption.display_type_rich = display_type_rich
    if hasattr(TyperArgument, "_usage_display_name"):
        TyperArgument._usage_display_name = usage_name
    TyperOption._frankctl_patched = True


_patch_help()

ROBOT_HELP = ("robot parameter file (e.g. a `sysid fit` result) replacing the config's robot; "
              "same as --set robot=FILE; --set robot.KEY=... still applies on top")


def with_robot(set_: list[str], robot) -> list[str]:
    """`--robot FILE` as the override it stands for, ahead of the --set values."""
    from frankctl.config.load import robot_override

    return ([robot_override(robot)] if robot is not None else []) + list(set_)


def out_path(value: str) -> Path:
    """--out as given: an empty name is refused here, as typed, because Path("") is "." and would
    write into the current directory (issue 28). Used as the options' ``parser``."""
    if not str(value).strip():
        error_line(f"--out {value!r}: empty; give a path (the current directory is never implied)")
        raise typer.Exit(2)
    return Path(value)


def error_line(text: str, prefix: str = "error") -> None:
    """One message line on stderr, never wrapped, markup in ``text`` shown as is."""
    err_console.print(f"[bold red]{prefix}:[/] {escape(text)}", highlight=False, soft_wrap=True)


@contextmanager
def user_errors():
    """Turn expected user errors into a message and exit code 2 (docs/limits.md).

    User files are read (and their problems phrased) in frankctl.userfiles, configs are
    validated in frankctl.config; this only prints. An OSError that reaches here names its
    file: it is a path the user gave that cannot be used, not a bug to trace."""
    try:
        yield
    except UserFileError as exc:
        for line in exc.problems:
            error_line(line)
        raise typer.Exit(2)
    except ConfigError as exc:
        for line in exc.problems:
            error_line(line, "config error")
        raise typer.Exit(2)
    except FileExistsError as exc:
        error_line(os_error_text(exc) if exc.filename is not None else str(exc))
        raise typer.Exit(2)
    except OSError as exc:  # ENOSPC, EROFS, ENAMETOOLONG, ELOOP, ...: the path and what the OS said
        error_line(os_error_text(exc))
        raise typer.Exit(2)


def warn_implausible(cfg) -> None:
    """A warning line on stderr per value the physics hardly allows (frankctl/plausibility.py):
    the run goes ahead, the likely unit mistake is named."""
    from frankctl.plausibility import plausibility_warnings

    for line in plausibility_warnings(cfg):
        err_console.print(f"[bold yellow]warning:[/] {escape(line)}", highlight=False, soft_wrap=True)


def status_text(status: str, reason: str) -> str:
    """A run's status and reason as one phrase: "interrupted by SIGTERM during hop 3", not
    "interrupted interrupted by ..." (reasons often begin with the status's own word)."""
    if reason.startswith(status):
        return reason
    return f"{status}: {reason}" if reason else status


# Exit codes (README "Exit codes", docs/hardware.md): 0 the run did what was asked, 1 it ended
# early (aborted, error), 2 bad input, 3 a hardware run completed but degraded, 128 + signal
# number when a signal stopped it (130 Ctrl-C, 143 SIGTERM).
EXIT_DEGRADED = 3


@contextmanager
def interruptible():
    """SIGTERM like Ctrl-C for the whole command, start-up included, and either one ends it with
    128 + the signal's number and a line saying where it stopped. Yields the runs.Stop record
    the command's run shares (frankctl.runs.signals.stop_signals)."""
    from frankctl.runs.signals import StartupInterrupted, stop_signals

    with stop_signals() as stop:
        try:
            yield stop
        except StartupInterrupted as exc:
            where = (f"status in {exc.run_dir / 'status.json'}" if exc.run_dir is not None
                     else "no run directory was written")
            error_line(f"{exc.message}; {where}", "interrupted")
            raise typer.Exit(exc.stop.exit_code) from None
        except KeyboardInterrupt:
            error_line(f"by {stop.what} during start-up, before the run began; no run directory was written",
                       "interrupted")
            raise typer.Exit(stop.exit_code) from None


def os_error_text(exc: OSError) -> str:
    """One line for an OSError: the path it concerns and the OS's words, no errno noise."""
    name = exc.filename if exc.filename is not None else ""
    return f"{name}: {exc.strerror or exc}".lstrip(": ")


@contextmanager
def stage_progress(prefix: str, every_s: float = 0.0):
    """A progress callback ``say(stage, detail="")`` for a command's long stages, so a run of
    seconds or minutes never looks stuck: on a terminal a spinner "PREFIX: STAGE DETAIL (N s so
    far)"; otherwise (logs, CI) a line "PREFIX: STAGE DETAIL (N.N s)" on stderr at each new stage
    and, within one stage, at most every ``every_s`` seconds (0: every call)."""
    import math
    import sys
    import time

    t0 = time.monotonic()
    err = Console(stderr=True)
    if err.is_terminal:
        with err.status(f"{prefix}: starting", spinner="dots") as status:
            yield lambda stage, detail="": status.update(
                f"{prefix}: {stage}{detail} ({time.monotonic() - t0:.0f} s so far)")
        return
    last = {"stage": None, "t": -math.inf}

    def line(stage: str, detail: str = "") -> None:
        now = time.monotonic()
        if stage != last["stage"] or now - last["t"] >= every_s:
            last.update(stage=stage, t=now)
            print(f"{prefix}: {stage}{detail} ({now - t0:.1f} s)", file=sys.stderr, flush=True)
    yield line
