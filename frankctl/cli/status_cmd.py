"""`frankctl status RUN_DIR`: how a run ended, or that it ended without a word (issue 28)."""
from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import typer

from frankctl.cli.common import error_line


def _alive_frankctl(pid: int) -> bool:
    """Whether process ``pid`` on this host still runs frankctl (a recycled pid does not count)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process: it exists; assume the run's
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return True  # no /proc: the pid exists, say so
    return b"frankctl" in cmdline


def run_state(run_dir: Path) -> tuple[str, str]:
    """(status, one line) of a run directory, from status.json and, while it says "running",
    whether the writer named in metadata.json (host, pid) still exists."""
    try:
        status = json.loads((run_dir / "status.json").read_text())
    except FileNotFoundError:
        raise ValueError(f"{run_dir}: not a run directory (no status.json)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{run_dir}/status.json: unreadable ({exc})") from None
    st, reason, hops = status.get("status", "?"), status.get("reason", ""), status.get("hops", 0)
    if st != "running":
        return st, f"{st}{': ' + reason if reason else ''} ({hops} hops)"
    try:
        meta = json.loads((run_dir / "metadata.json").read_text())
    except (OSError, json.JSONDecodeError):
        meta = {}
    pid, host = meta.get("pid"), meta.get("host")
    if not isinstance(pid, int):
        return "running", f"running ({hops} hops so far; no writer recorded to check)"
    if host and host != platform.node():
        return "running", f"running on {host} (pid {pid}; cannot be checked from here), {hops} hops so far"
    if _alive_frankctl(pid):
        return "running", f"running (pid {pid}), {hops} hops so far"
    return "ended_without_a_word", (f"ended without a word: status.json still says running, but its writer "
                                    f"(pid {pid}) is gone (killed hard, or the machine stopped); "
                                    f"{hops} hops were counted, steps.csv holds what was written")


def status_command(run_dir: Path = typer.Argument(..., help="a run directory", show_default=False)) -> None:
    """Say how a run ended, or that its writer is gone while status.json still says running."""
    try:
        state, line = run_state(run_dir)
    except ValueError as exc:
        error_line(str(exc))
        raise typer.Exit(2)
    print(line)
    raise typer.Exit(0 if state != "ended_without_a_word" else 1)
