"""A run's directory as the run writes it: claimed for one writer (``--out``) or made fresh under
a root, then config.yaml, overrides.yaml, metadata.json, status.json and the streams
(docs/run-format.md). The report's reading side is frankctl.report.rundir."""
from __future__ import annotations

import datetime as _dt
import errno
import json
import math
import os
import platform
import stat
import sys
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

import frankctl

from .provenance import git_state, versions
from .writers import _NEW_FLAGS, BackgroundCsvStream, CsvStream, _write_all, open_new, write_new

# status.json's size on disk (spaces after the JSON): the room an in-place rewrite has when the
# disk is full (RunDir.write_status).
STATUS_RESERVE = 4096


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
    held; :meth:`RunWriter.write_start` drops the lock after its first file, from when on the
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


class RunWriter:
    """One run's directory; every file in it is written here."""

    def __init__(self, path: Path):
        self.path = path
        self.streams: dict[str, Any] = {}

    @classmethod
    def create(cls, out: Path | None, root: Path, stem: str, seed: int) -> "RunWriter":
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
            **versions(),
            "started_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(),
            "kind": kind,
            "params_hash": params_hash,
            "plant_params_hash": plant_params_hash,
            "host": platform.node(),
            "pid": os.getpid(),
        }
        self.write_json("metadata.json", meta)
        self.write_status("running", "", 0)

    def write_json(self, name: str, obj: Any, pad_to: int = 0) -> None:
        tmp = self.path / (name + ".tmp")
        text = json.dumps(obj, indent=2, default=_json_default) + "\n"
        text += " " * max(0, pad_to - len(text.encode()))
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
        """status.json, replaced atomically; padded with spaces (valid JSON) to STATUS_RESERVE
        bytes so that on a full disk, where the atomic write has no room for its new file, the
        status is rewritten in place over blocks the file already owns: a run that fails for
        want of space still says so, instead of "running" forever."""
        obj = {"status": status, "reason": reason, "hops": hops}
        try:
            self.write_json("status.json", obj, pad_to=STATUS_RESERVE)
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or not self._status_in_place(obj):
                raise

    def _status_in_place(self, obj: dict) -> bool:
        """Overwrite status.json's reserved bytes (never growing it); False if it cannot."""
        path = self.path / "status.json"
        try:
            fd = os.open(path, os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            return False
        try:
            size = os.fstat(fd).st_size
            text = json.dumps(obj, indent=2, default=_json_default) + "\n"
            if len(text.encode()) > size:  # a long reason: cut it to fit the reserve
                room = size - len(json.dumps({**obj, "reason": ""}, indent=2).encode()) - 8
                obj = {**obj, "reason": str(obj["reason"])[:max(0, room // 4)] + "..."}
                text = json.dumps(obj, indent=2, default=_json_default) + "\n"
            data = text.encode().ljust(size, b" ")
            if len(data) > size:
                return False
            os.lseek(fd, 0, os.SEEK_SET)
            _write_all(fd, data)
            return True
        except OSError:
            return False
        finally:
            os.close(fd)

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
