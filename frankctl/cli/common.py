"""Shared CLI plumbing: clear errors without tracebacks."""
from __future__ import annotations

from contextlib import contextmanager

import typer
from rich.console import Console
from rich.markup import escape

from frankctl.config import ConfigError
from frankctl.userfiles import UserFileError

err_console = Console(stderr=True)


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
        error_line(str(exc))
        raise typer.Exit(2)
    except (IsADirectoryError, NotADirectoryError, PermissionError, FileNotFoundError) as exc:
        error_line(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))
        raise typer.Exit(2)
