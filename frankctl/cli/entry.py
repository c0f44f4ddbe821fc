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


# SIGINT's handler for the whole command: frankctl.runs.signals.interrupts_deferred holds it back
# as it does Python's default one (else a Ctrl-C could cut a hop's bookkeeping in half).
_on_sigint.frankctl_stop = True  # type: ignore[attr-defined]


def _unhandled_interrupt(exc: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt behind a SystemExit if no command handled it: Typer turns one that
    reaches it into exit 130, its Exit raised *from* the interrupt (``__cause__``); a command
    that said where it stopped raised its own exit after the run returned, ``from None``, or
    while handling the interrupt (``__context__`` only), and is not spoken over."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if isinstance(e.__cause__, KeyboardInterrupt):
            return e.__cause__
        e = e.__cause__ if e.__cause__ is not None else (None if e.__suppress_context__ else e.__context__)
    return None


def _work_began(ki: KeyboardInterrupt) -> bool:
    """Whether the interrupt landed in a command's work (a frankctl function outside the CLI),
    not in the imports and argument parsing of start-up."""
    import os

    pkg = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    tb = ki.__traceback__
    while tb is not None:
        code = tb.tb_frame.f_code
        if (code.co_filename.startswith(pkg + os.sep) and code.co_name != "<module>"
                and not code.co_filename.startswith(os.path.join(pkg, "cli") + os.sep)):
            return True
        tb = tb.tb_next
    return False


def run() -> None:
    # One try for all of it: an interrupt between installing the handler, the import and the
    # call would otherwise fall between two blocks and print a traceback.
    try:
        # Only when SIGINT is not ignored (a shell's background job ignores it; keep that).
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, _on_sigint)
        from frankctl.cli.main import app

        app()
    except KeyboardInterrupt:  # before app() took over: Typer turns any later one into exit 130
        sys.stderr.write("frankctl: interrupted while starting; nothing was run or written\n")
        raise SystemExit(130) from None
    except SystemExit as e:
        # A Ctrl-C no command handled (one while the command was still importing what it needs,
        # or in a command without handling of its own): Typer ends it with exit 130 and an
        # empty line; say what happened. One a command handled, it said itself.
        ki = _unhandled_interrupt(e) if _seen else None
        if ki is not None:
            if _work_began(ki):
                sys.stderr.write("frankctl: interrupted by Ctrl-C (SIGINT) during the command; what it was "
                                 "writing may be incomplete\n")
            else:
                sys.stderr.write("frankctl: interrupted during start-up, before the command began; nothing was "
                                 "run or written\n")
            raise SystemExit(130) from None
        raise
