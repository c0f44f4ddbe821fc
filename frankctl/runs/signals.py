"""SIGTERM ends a run as Ctrl-C does, and interrupts can be held back for bookkeeping that must
not be cut in half (docs/run-format.md, "Interrupted runs")."""
from __future__ import annotations

import _signal  # signal's C core: no enum round trip (interrupts_deferred runs every hop)
import contextlib
import signal
import threading
from pathlib import Path


class Stop:
    """Which signal ended a run: ``signum`` is SIGTERM once one arrived under :func:`stop_signals`,
    else None (a KeyboardInterrupt then came from Ctrl-C, SIGINT's default handler)."""

    def __init__(self) -> None:
        self.signum: int | None = None

    @property
    def what(self) -> str:
        return "SIGTERM" if self.signum == signal.SIGTERM else "Ctrl-C (SIGINT)"

    @property
    def exit_code(self) -> int:
        """The shell's convention for a process ended by a signal: 128 + its number (130, 143)."""
        return 128 + int(signal.SIGTERM if self.signum == signal.SIGTERM else signal.SIGINT)


_active_stop: Stop | None = None


class StartupInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM before a run's loop started (compile, connect): ``message`` says where,
    and whether ``run_dir`` (None: nothing was written) holds its status.json."""

    def __init__(self, message: str, run_dir: Path | None, stop: Stop):
        super().__init__(message)
        self.message, self.run_dir, self.stop = message, run_dir, stop


@contextlib.contextmanager
def stop_signals():
    """SIGTERM ends a run like Ctrl-C (a KeyboardInterrupt), so `kill` also ends it cleanly:
    a hardware run disarms, a simulation or sweep writes its status as interrupted and keeps
    its data (docs/run-format.md). Yields a :class:`Stop` that says which of the two it was;
    nested blocks (the CLI's around a run's own) share the outermost one. No-op outside the
    main thread."""
    global _active_stop
    if threading.current_thread() is not threading.main_thread():
        yield Stop()
        return
    if _active_stop is not None:
        yield _active_stop
        return
    stop = _active_stop = Stop()

    def _term(signum, frame):
        stop.signum = signum
        raise KeyboardInterrupt

    _term.frankctl_stop = True  # interrupts_deferred may hold it back
    prev = signal.signal(signal.SIGTERM, _term)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGTERM, prev)
        _active_stop = None


@contextlib.contextmanager
def interrupts_deferred():
    """Ctrl-C (and SIGTERM under stop_signals) arriving inside the block take effect at its end,
    as a KeyboardInterrupt: for bookkeeping that must not be cut in half, such as a hop counted
    in the run's status but not yet in steps.csv. Other handlers are left alone; no-op outside
    the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def _defer(signum, frame):
        pending.append(signum)

    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        h = _signal.getsignal(sig)
        if h is signal.default_int_handler or getattr(h, "frankctl_stop", False):
            saved[sig] = h
            _signal.signal(sig, _defer)
    try:
        yield
    finally:
        for sig, h in saved.items():
            _signal.signal(sig, h)
        if pending:
            if pending[0] == signal.SIGTERM and _active_stop is not None:
                _active_stop.signum = signal.SIGTERM  # held back here, so _term never saw it
            raise KeyboardInterrupt
