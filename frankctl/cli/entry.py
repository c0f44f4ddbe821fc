"""The console script `frankctl`: the CLI app, with Ctrl-C during start-up said and exited 130.

The imports alone take a second or more (numpy, numba, typer): a Ctrl-C there would print a
KeyboardInterrupt traceback from inside importlib, and one while click parses the command line
is click's "Aborted!" with exit 1. Both end here as a terminal expects: one line, exit 130.
"""
from __future__ import annotations

import signal
import sys

_seen: list[int] = []


def _on_sigint(signum, frame):  # noqa: ARG001 - the signal module's handler signature
    _seen.append(signum)
    raise KeyboardInterrupt


def run() -> None:
    # Only when SIGINT is not ignored (a shell's background job ignores it; keep that).
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        from frankctl.cli.main import app
    except KeyboardInterrupt:
        sys.stderr.write("frankctl: interrupted while starting; nothing was run or written\n")
        raise SystemExit(130) from None
    try:
        app()
    except SystemExit as e:
        # Our handler fired, so no command's own signal handling was in place yet: the Ctrl-C
        # came while the command was still importing what it needs. Typer ends that with
        # exit 130 (or click's "Aborted!", 1) and an empty line; say what happened.
        if _seen and e.code in (1, 130):
            sys.stderr.write("frankctl: interrupted during start-up, before the command began; nothing was "
                             "run or written\n")
            raise SystemExit(130) from None
        raise
