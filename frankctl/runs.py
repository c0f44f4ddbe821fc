"""Run directories: resolved config, overrides, metadata, status, and streaming CSV writers.

Rows are flushed as they are written, so a run that is interrupted keeps every row up to then
(docs/run-format.md).
"""
from __future__ import annotations

import contextlib
import errno
import datetime as _dt
import json
import math
import os
import platform
import signal
import stat
import _signal  # signal's C core: no enum round trip (interrupts_deferred runs every hop)
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import yaml

import frankctl

# A run that did every hop: "completed_with_clamps" when some commands were out of the robot's
# reach and the planner aimed at the nearest reachable hop instead (steps.csv "clamped").
# "completed_degraded": a hardware run that did every hop on a link too late too often for the
# hops to count as the controller's (frankctl/experiments/hardware.py degraded_reason).
COMPLETED_STATUSES = frozenset({"completed", "completed_with_clamps", "completed_degraded"})
# Statuses after which the run wrote everything it was going to write. "fell" is a legitimate
# end of an experiment (the robot lost balance), not a broken run.
FINAL_STATUSES = COMPLETED_STATUSES | {"fell"}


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
        self._fh.write((",".join(fmt(row.get(c, float("nan"))) for c in self.columns) + "\n").encode())
        self._fh.flush()

    def write_array(self, rows: np.ndarray, fmt: str = "%.9g") -> None:
        """Rows as np.savetxt(fmt, delimiter=",") writes them, byte for byte; ``%.Pg`` formats
        (P <= 12) in compiled code, anything else with Python's ``%`` in one operation per block
        (tests/runs/test_trace_formats.py, tests/runs/test_gformat.py)."""
        if not len(rows):
            return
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


def git_state(src: Path | None = None) -> tuple[str, bool, bool]:
    """(commit, dirty, untracked) of frankctl's own source checkout; ('unknown', False, False)
    when the package is not in one.

    The checkout must be the project itself (its top level holds this package, tracked): an
    installed copy that happens to sit inside some other repository, or a run started from
    inside another checkout, must not record that repository's commit as frankctl's.
    ``dirty`` is a change to a tracked file of the project; ``untracked`` an unignored file git
    does not know (a new module or config a run may have used).
    """
    pkg = (src or Path(frankctl.__file__)).resolve()
    pkg = pkg if pkg.is_dir() else pkg.parent

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", str(pkg), *args], capture_output=True, text=True, timeout=5)

    try:
        top = git("rev-parse", "--show-toplevel").stdout.strip()
        if not top or Path(top).resolve() != pkg.parent:
            return "unknown", False, False
        if git("ls-files", "--error-unmatch", "--", "__init__.py").returncode != 0:
            return "unknown", False, False
        commit = git("rev-parse", "HEAD").stdout.strip() or "unknown"
        status = git("-C", top, "status", "--porcelain", "--untracked-files=all").stdout.splitlines()
        dirty = any(not line.startswith("??") for line in status)
        untracked = any(line.startswith("??") for line in status)
        return commit, dirty, untracked
    except (OSError, subprocess.SubprocessError):
        return "unknown", False, False


def new_run_dir(root: Path, stem: str, seed: int) -> Path:
    """A fresh directory under root; never reuses an existing one."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    base = root / f"{stamp}_{stem}_s{seed}"
    path, n = base, 0
    while True:
        try:
            path.mkdir(parents=True, exist_ok=False)
            return path
        except FileExistsError:
            n += 1
            path = Path(f"{base}-{n}")


LOCK_NAME = ".frankctl-lock"


class OutDirError(FileExistsError):
    """--out cannot be used: it is a file, or cannot be created or written."""

    def __init__(self, path: Path, exc: OSError | None = None, rule: str | None = None):
        if rule is None:
            if isinstance(exc, FileExistsError) or (exc is not None and exc.errno == errno.ENOTDIR):
                rule = "a file (or a path through one) is in the way; --out must be a directory"
            elif isinstance(exc, PermissionError):
                rule = "cannot be created or written (permission denied)"
            else:
                rule = f"cannot be created or written: {getattr(exc, 'strerror', None) or exc}"
        super().__init__(f"--out {path}: {rule}")


def claim_dir(path: Path, what: str) -> Path:
    """Create ``path`` for one writer, atomically.

    The directory is made if missing, then claimed by creating a lock file in it with O_EXCL
    (exactly one of two racing runs succeeds) and checked for emptiness again once the lock is
    held; :meth:`RunDir.write_start` drops the lock after its first file, from when on the
    directory is not empty. An existing directory must be the user's own and not writable by
    others: anyone who can write into it could plant a link where a run file is about to be
    created (issue 28). Anything else raises FileExistsError (a non-empty directory, another
    writer) or :class:`OutDirError` (a file, unwritable, someone else's)."""
    if not str(path):
        raise OutDirError(path, rule=f"is empty; {what} needs a directory name")
    try:
        existed = True
        st = os.stat(path)
    except FileNotFoundError:
        existed = False
    except OSError as exc:
        raise OutDirError(path, exc) from None
    if existed and not stat.S_ISDIR(st.st_mode):
        raise OutDirError(path, rule=f"is a file, not a directory; {what} needs a new or empty directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
        st = os.stat(path)
    except OSError as exc:
        raise OutDirError(path, exc) from None
    if not stat.S_ISDIR(st.st_mode):
        raise OutDirError(path, rule=f"is a file, not a directory; {what} needs a new or empty directory")
    if existed and st.st_uid != os.geteuid():
        raise OutDirError(path, rule=f"belongs to another user (uid {st.st_uid}); {what} writes only into "
                                     "a directory of its own")
    if st.st_mode & stat.S_IWOTH:
        if existed:
            raise OutDirError(path, rule=f"is writable by others (mode {stat.S_IMODE(st.st_mode):o}); {what} "
                                         "writes only into a directory no one else can write (chmod o-w)")
        os.chmod(path, stat.S_IMODE(st.st_mode) & ~stat.S_IWOTH)  # made so under umask 0: ours to fix

    def _not_empty() -> bool:
        return any(p.name != LOCK_NAME for p in path.iterdir())

    if _not_empty():
        raise FileExistsError(f"{path} exists and is not empty; runs are never overwritten")
    try:
        fd = os.open(path / LOCK_NAME, _NEW_FLAGS, 0o644)
    except FileExistsError:
        raise FileExistsError(f"{path} is being written by another run (its {LOCK_NAME} exists); "
                              "runs are never overwritten") from None
    except OSError as exc:
        raise OutDirError(path, exc) from None
    os.close(fd)
    if _not_empty():  # another run claimed it, wrote and unlocked between our check and our lock
        (path / LOCK_NAME).unlink(missing_ok=True)
        raise FileExistsError(f"{path} exists and is not empty; runs are never overwritten")
    return path


def release_claim(path: Path) -> None:
    """Drop the lock of :func:`claim_dir` once the directory holds a file of its own."""
    (Path(path) / LOCK_NAME).unlink(missing_ok=True)


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for mod in ("numpy", "scipy", "numba", "pydantic"):
        try:
            out[mod] = __import__(mod).__version__
        except Exception:  # pragma: no cover - version lookup must never stop a run
            out[mod] = "unknown"
    return out


class RunDir:
    """One run's directory; every file in it is written here."""

    def __init__(self, path: Path):
        self.path = path
        self.streams: dict[str, Any] = {}

    @classmethod
    def create(cls, out: Path | None, root: Path, stem: str, seed: int) -> "RunDir":
        """A new run directory: ``out`` (which must not exist, or be an empty directory), else a
        fresh one under ``root``. Claimed atomically (:func:`claim_dir`), so of two runs started
        into the same ``--out`` exactly one proceeds; the other gets FileExistsError."""
        if out is None:
            try:
                return cls(new_run_dir(root, stem, seed))
            except OSError as exc:
                raise OutDirError(root, exc) from None
        return cls(claim_dir(Path(out), "a run"))

    def write_start(self, config_yaml: str, overrides: list[str], seed: int, kind: str,
                    params_hash: str, plant_params_hash: str, argv: list[str] | None = None) -> None:
        write_new(self.path / "config.yaml", config_yaml)
        release_claim(self.path)  # the directory is not empty from now on
        write_new(self.path / "overrides.yaml", yaml.safe_dump(list(overrides)))
        commit, dirty, untracked = git_state()
        argv = list(sys.argv if argv is None else argv)
        meta = {
            "seed": seed,
            "command": " ".join(argv),
            "argv": argv,
            "frankctl_version": frankctl.__version__,
            "git_commit": commit,
            "git_dirty": dirty,
            "git_untracked": untracked,
            **_versions(),
            "started_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(),
            "kind": kind,
            "params_hash": params_hash,
            "plant_params_hash": plant_params_hash,
            "host": platform.node(),
            "pid": os.getpid(),
        }
        self.write_json("metadata.json", meta)
        self.write_status("running", "", 0)

    def write_json(self, name: str, obj: Any) -> None:
        tmp = self.path / (name + ".tmp")
        text = json.dumps(obj, indent=2, default=_json_default) + "\n"
        try:
            fh = open_new(tmp, text=True)
        except FileExistsError:  # left by a write that failed (a full disk): ours, in our directory
            if os.path.islink(tmp) or not os.path.isfile(tmp):
                raise
            tmp.unlink()
            fh = open_new(tmp, text=True)
        try:
            with fh:
                fh.write(text)
        except BaseException:
            tmp.unlink(missing_ok=True)  # no torn .tmp left behind
            raise
        tmp.replace(self.path / name)  # a rename replaces a link planted at `name`, never writes through it

    def write_status(self, status: str, reason: str, hops: int) -> None:
        self.write_json("status.json", {"status": status, "reason": reason, "hops": hops})

    def stream_arrow(self, name: str, columns: Iterable[str]):
        """An Arrow IPC stream in the run directory (frankctl/traceio.py), closed with the run."""
        from frankctl.traceio import ArrowStream

        s = ArrowStream(self.path / name, columns)
        self.streams[name] = s
        return s

    def stream_floats(self, name: str, columns: Iterable[str]) -> BackgroundCsvStream:
        """A CSV of float rows written by a writer thread (:class:`BackgroundCsvStream`)."""
        s = BackgroundCsvStream(self.path / name, columns)
        self.streams[name] = s
        return s

    def stream(self, name: str, columns: Iterable[str]) -> CsvStream:
        s = CsvStream(self.path / name, columns)
        self.streams[name] = s
        return s

    def close(self) -> None:
        """Close every stream, each even when another fails; the first error is raised."""
        first: BaseException | None = None
        for s in self.streams.values():
            try:
                s.close()
            except BaseException as exc:  # noqa: BLE001 - re-raised below
                first = first or exc
        if first is not None:
            raise first


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)


def clean_json(obj: Any) -> Any:
    """NaN/inf -> None so summary.json stays valid JSON."""
    if isinstance(obj, dict):
        return {k: clean_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean_json(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
