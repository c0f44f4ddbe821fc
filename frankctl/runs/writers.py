"""A run's files: each created new, never through a name planted in its way (issue 28), and the
CSV writers that stream steps.csv and trace.csv, flushed as they go (docs/run-format.md)."""
from __future__ import annotations

import contextlib
import errno
import os
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np


def _fmt_float(v: Any) -> str:
    f = float(v)
    return "nan" if f != f else repr(f)


def _fmt_any(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return _fmt_float(v)
    return str(v)


# fmt() by exact type first: the isinstance chain costs about 1 us a value, the most of a
# steps.csv row's cost (tests/runs/test_fmt.py holds both paths to the same text)
_FMT_BY_TYPE: dict[type, Callable[[Any], str]] = {float: _fmt_float, np.float64: _fmt_float, int: str, str: str,
                bool: lambda v: "1" if v else "0", np.bool_: lambda v: "1" if v else "0",
                np.int64: lambda v: str(int(v)), type(None): lambda v: ""}


def fmt(v: Any) -> str:
    """CSV text of a value; floats in repr, so a row reads back to the exact numbers."""
    f = _FMT_BY_TYPE.get(type(v))
    return f(v) if f is not None else _fmt_any(v)


@contextlib.contextmanager
def naming(path: Path):
    """An OSError raised inside names ``path``: a failed write() or flush() has no file name,
    and "No space left on device" alone does not say which file of which run."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            exc.filename = str(path)
        raise


class CsvStream:
    """A CSV file written row by row (or block by block) and flushed, with a fixed header.

    Binary underneath: the compiled formatter (frankctl/gformat.py) hands over bytes, and the
    text layer would cost a decode and an encode per block for nothing."""

    def __init__(self, path: Path, columns: Iterable[str]):
        self.path = path
        self.columns = list(columns)
        self._fh = open_new(path)
        self._fh.write((",".join(self.columns) + "\n").encode())
        self._fh.flush()
        self._formatters: dict[int, Any] = {}

    def write_row(self, row: dict) -> None:
        with naming(self.path):
            self._fh.write((",".join(fmt(row.get(c, float("nan"))) for c in self.columns) + "\n").encode())
            self._fh.flush()

    def write_array(self, rows: np.ndarray, fmt: str = "%.9g") -> None:
        """Rows as np.savetxt(fmt, delimiter=",") writes them, byte for byte; ``%.Pg`` formats
        (P <= 12) in compiled code, anything else with Python's ``%`` in one operation per block
        (tests/runs/test_trace_formats.py, tests/runs/test_gformat.py)."""
        if not len(rows):
            return
        with naming(self.path):
            self._write_array(rows, fmt)

    def _write_array(self, rows: np.ndarray, fmt: str) -> None:
        from frankctl.gformat import BlockFormatter, parse_g

        prec = parse_g(fmt)
        if prec is not None:
            f = self._formatters.get(prec)
            if f is None:
                f = self._formatters[prec] = BlockFormatter(prec)
            self._fh.write(f.format(rows))
        else:
            rows = np.asarray(rows, dtype=float)
            if rows.ndim == 1:  # savetxt's reading of a 1-D array: one column
                rows = rows[:, None]
            line = ",".join([fmt] * rows.shape[1]) + "\n"
            self._fh.write(((line * rows.shape[0]) % tuple(rows.ravel().tolist())).encode())
        self._fh.flush()

    def close(self) -> None:
        if not self._fh.closed:
            with naming(self.path):
                self._fh.close()


class BackgroundCsvStream:
    """A CSV of float rows (trace.csv) formatted and written by a writer thread.

    :meth:`write_array` copies the rows into a ring buffer and returns; the thread formats
    whatever has gathered in one compiled call that releases the GIL (frankctl/gformat.py) and
    hands the bytes to the OS, so on a second core the writing overlaps the simulation. The
    bytes are np.savetxt(fmt="%.Pg", delimiter=",")'s, in order. The thread wakes for a batch of
    ``batch_rows`` rows or ``batch_wait_s`` after the last wake, not per call: every wake costs
    GIL hand-overs and a write call, which per control phase (~150 rows) would cost the run
    more than the formatting the thread takes off it.

    What a run keeps (docs/run-format.md):

    - a hard kill: every row handed over more than ``max_wait_s`` of wall time before it. The
      thread writes as soon as it gets the GIL (milliseconds); if it falls behind (a starved
      core), the next :meth:`write_array` waits for it once the oldest unwritten row is
      ``max_wait_s`` old, so the bound holds whatever the scheduler does;
    - Ctrl-C / SIGTERM: everything, since the run closes its streams on the way out and
      :meth:`close` waits for the thread;
    - an error in the thread (a full disk) is raised in the caller's thread by the next
      :meth:`write_array` or by :meth:`close`, once.
    """

    def __init__(self, path: Path, columns: Iterable[str], prec: int = 9, ring_rows: int = 16384,
                 max_wait_s: float = 0.25, batch_rows: int = 4096, batch_wait_s: float = 0.05):
        from frankctl.gformat import BlockFormatter

        self.path = path
        self.columns = list(columns)
        self.max_wait_s = max_wait_s
        self.batch_rows, self.batch_wait_s = min(batch_rows, ring_rows), batch_wait_s
        self._urgent = False  # sync() is waiting: write without waiting for a full batch
        self._clock = time.monotonic  # replaceable in tests
        self._ring = np.empty((ring_rows, len(self.columns)))
        self._formatter = BlockFormatter(prec)
        self._fd = open_new_fd(path)
        _write_all(self._fd, (",".join(self.columns) + "\n").encode())
        # rows handed over (head) and rows on disk (tail), counted from the start of the run
        self._head = self._tail = 0
        self._pending_since = 0.0  # monotonic time the oldest row not yet on disk was handed over
        self._cond = threading.Condition()
        self._closing = False
        self._error: BaseException | None = None
        self._raised = False
        self._thread = threading.Thread(target=self._run, name=f"csv-writer {path.name}", daemon=True)
        self._thread.start()

    def write_array(self, rows: np.ndarray) -> None:
        if self._fd is None:
            raise ValueError(f"{self.path.name} is closed")
        self._check()
        n = len(rows)
        if not n:
            return
        cap = len(self._ring)
        done = 0
        while done < n:
            with self._cond:
                while self._head - self._tail >= cap and self._error is None:
                    self._cond.wait(0.1)  # ring full: the thread is behind; wait for room
                self._check()
                if self._head == self._tail:
                    self._pending_since = self._clock()
                start = self._head % cap
                m = min(n - done, cap - (self._head - self._tail), cap - start)
            self._ring[start:start + m] = rows[done:done + m]  # the caller reuses its buffer
            with self._cond:
                self._head += m
                if self._head - self._tail >= self.batch_rows:
                    self._cond.notify_all()
            done += m
        if self._head != self._tail and self._clock() - self._pending_since > self.max_wait_s:
            self.sync()

    def sync(self) -> None:
        """Wait until every row handed over is with the OS."""
        with self._cond:
            self._urgent = True
            self._cond.notify_all()
            while self._tail < self._head and self._error is None and self._thread.is_alive():
                self._cond.wait(0.1)
            self._urgent = False
        self._check()

    def _check(self, again: bool = True) -> None:
        """Raise the writer thread's error: every time (rows can no longer be written), or with
        ``again=False`` only if it was not raised yet (close() in a finally: block must not
        replace the error on its way up with the same one)."""
        if self._error is not None and (again or not self._raised):
            self._raised = True
            raise self._error

    def _run(self) -> None:
        cap = len(self._ring)
        try:
            while True:
                with self._cond:
                    timed_out = False  # wake for a batch, close(), sync(), or rows batch_wait_s old
                    while not (self._closing or self._head - self._tail >= self.batch_rows
                               or ((timed_out or self._urgent) and self._head != self._tail)):
                        timed_out = not self._cond.wait(self.batch_wait_s)
                    if self._head == self._tail:
                        if self._closing:
                            return  # everything written
                        continue
                    t_snap, head = self._clock(), self._head
                    start = self._tail % cap
                    end = start + min(head - self._tail, cap - start)  # up to the ring's end
                _write_all(self._fd, self._formatter.format(self._ring[start:end]))
                with self._cond:
                    self._tail += end - start
                    if self._tail == head:  # what is left came after the snapshot (or nothing)
                        self._pending_since = t_snap
                    self._cond.notify_all()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            if isinstance(exc, OSError) and exc.filename is None:
                exc.filename = str(self.path)
            with self._cond:
                self._error = exc
                self._cond.notify_all()

    def close(self) -> None:
        if self._fd is None:
            return
        try:
            with self._cond:
                self._closing = True
                self._cond.notify_all()
            interrupted = False
            while self._thread.is_alive():  # a second Ctrl-C must not cut the flush short
                try:
                    self._thread.join()
                except KeyboardInterrupt:
                    interrupted = True
            if interrupted:
                raise KeyboardInterrupt
        finally:
            os.close(self._fd)
            self._fd = None
        self._check(again=False)


# Every file of a run is created new (O_EXCL) and never through a link (O_NOFOLLOW): a name planted
# in the run directory by someone else (a symlink to a file outside it, issue 28) is an error,
# not a file to write through.
_NEW_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


def open_new_fd(path: Path, mode: int = 0o644) -> int:
    """A file descriptor of a new file at ``path``; FileExistsError (naming the path and the
    rule) when anything, a symlink included, already has that name."""
    try:
        return os.open(path, _NEW_FLAGS, mode)
    except FileExistsError:
        raise FileExistsError(errno.EEXIST, "exists already (run files are only ever created new, "
                              "never written through a file or link in their way)", str(path)) from None


def open_new(path: Path, text: bool = False):
    """:func:`open_new_fd` as a file object (binary unless ``text``)."""
    fd = open_new_fd(path)
    return os.fdopen(fd, "w", encoding="utf-8", newline="") if text else os.fdopen(fd, "wb")


def write_new(path: Path, text: str) -> None:
    """A new file holding ``text`` (:func:`open_new`)."""
    with open_new(path, text=True) as fh:
        fh.write(text)


def _write_all(fd: int, data) -> None:
    view = memoryview(data)
    while len(view):
        view = view[os.write(fd, view):]
