"""Shared CLI plumbing: clear errors without tracebacks."""
from __future__ import annotations

from contextlib import contextmanager

import typer
from rich.console import Console

from frankctl.config import ConfigError

err_console = Console(stderr=True)


@contextmanager
def user_errors():
    """Turn expected user errors into a message and exit code 2."""
    try:
        yield
    except ConfigError as exc:
        for line in exc.problems:
            err_console.print(f"[bold red]config error:[/] {line}", highlight=False, soft_wrap=True)
        raise typer.Exit(2)
    except FileExistsError as exc:
        err_console.print(f"[bold red]error:[/] {exc}", highlight=False)
        raise typer.Exit(2)
