"""Shared CLI plumbing: clear errors without tracebacks."""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape

from frankctl.config import ConfigError
from frankctl.userfiles import UserFileError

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
    from rich.markup import escape as _escape
    from typer import rich_utils

    make_text = rich_utils._make_rich_text

    def literal_text(*, text: str, style: str = "", markup_mode):
        return make_text(text=_escape(text) if markup_mode == "rich" else text, style=style, markup_mode=markup_mode)

    rich_utils._make_rich_text = literal_text
    TyperOption.display_type_rich = display_type_rich
    if hasattr(TyperArgument, "_usage_display_name"):
        TyperArgument._usage_display_name = usage_name
    TyperOption._frankctl_patched = True


_patch_help()

ROBOT_HELP = ("robot parameter file (e.g. a `sysid fit` result) replacing the config's robot; "
              "same as --set robot=FILE; --set robot.KEY=... still applies on top")


def with_robot(set_: list[str], robot) -> list[str]:
    """`--robot FILE` as the override it stands for, ahead of the --set values."""
    from frankctl.config import robot_override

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


def os_error_text(exc: OSError) -> str:
    """One line for an OSError: the path it concerns and the OS's words, no errno noise."""
    name = exc.filename if exc.filename is not None else ""
    return f"{name}: {exc.strerror or exc}".lstrip(": ")
