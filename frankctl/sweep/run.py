"""Running a sweep on dask.distributed: a LocalCluster by default, or any scheduler by address.

The client alone writes the sweep directory; workers only compute and return one compact row per
point, so a cluster needs no shared filesystem (unless per-point run directories are asked for).
Rows are appended to points.csv as points finish, in completion order, and flushed; once every
point has a row the file is rewritten in point order, so a finished sweep's points.csv depends
only on the sweep file, never on scheduling. Layout: docs/sweep.md.
"""
from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import logging
import math
import os
import shutil
import signal
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator


from frankctl.config.load import dump_config
from frankctl.config.schema import ExperimentConfig
from frankctl.userfiles import ConfigError
from frankctl.runs.rundir import claim_dir, release_claim
from frankctl.runs.writers import write_new
from frankctl.runs.writers import fmt as run_fmt
from frankctl.userfiles import MAX_CSV_BYTES, UserFileError, read_json_object, read_text
from frankctl.sweep.spec import METRICS, STEP_LENGTH_METRICS, SweepPlan, yaml_value

POINTS_CSV = "points.csv"
SWEEP_JSON = "sweep.json"
ALL_METRICS = (*METRICS, *STEP_LENGTH_METRICS)
ERROR_MAX_CHARS = 500


class SchedulerError(Exception):
    """The scheduler cannot be reached, or its workers cannot run frankctl."""


def columns(plan: SweepPlan) -> list[str]:
    return ["point", *plan.columns, "status", "reason", "hops", *plan.metric_columns, "run_dir", "error"]


# --------------------------------------------------------------------------- one point (worker side)

@dataclass(frozen=True)
class PointTask:
    point: int
    cfg: ExperimentConfig
    overrides: tuple[str, ...]
    run_dir: str | None = None  # absolute path on the worker, when per-point run dirs are kept
    run_dir_rel: str = ""  # as recorded in points.csv, relative to the sweep directory


def _one_line(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".replace("\r", " ").replace("\n", " | ")
    return text[:ERROR_MAX_CHARS]


def point_row(point: int, summary: dict | None, run_dir: str = "", error: str = "") -> dict:
    """The result part of a points.csv row from a run's summary (or an error)."""
    if summary is None:
        row = {"point": point, "status": "error", "reason": "", "hops": 0}
        row.update({m: math.nan for m in ALL_METRICS})
    else:
        row = {"point": point, "status": summary["status"], "reason": summary["reason"],
               "hops": summary["hops"]}
        row.update({m: summary.get(m, math.nan) for m in ALL_METRICS})
    row.update(run_dir=run_dir, error=error)
    return row


def run_point(task: PointTask) -> dict:
    """Simulate one point; any exception becomes an error row instead of failing the task."""
    from frankctl.experiments.simulate import run_simulation

    try:
        out = None
        if task.run_dir is not None:
            out = Path(task.run_dir)
            # A dir without a points.csv row is left over from an interrupted attempt.
            shutil.rmtree(out, ignore_errors=True)
        res = run_simulation(task.cfg, out=out, write=out is not None, trace=False, keep_trace=False,
                             overrides=list(task.overrides), stem=f"point{task.point}",
                             argv=["frankctl", "sweep", f"point={task.point}"])
        return point_row(task.point, res.summary, task.run_dir_rel if out is not None else "")
    except Exception as exc:  # noqa: BLE001 - a failing point is data, not a reason to stop
        return point_row(task.point, None, "", _one_line(exc))


def run_batch(tasks: list[PointTask], runner: Callable[[PointTask], dict] | None = None) -> list[dict]:
    """Several points in one task, one after the other: a point of a short sweep costs a few ms
    to simulate, about what the scheduler spends on a task, so points travel in batches."""
    rows = []
    for task in tasks:
        try:
            rows.append((runner or run_point)(task))
        except Exception as exc:  # noqa: BLE001 - an injected runner's failure is that point's alone
            rows.append(point_row(task.point, None, "", _one_line(exc)))
    return rows


BATCH_MAX = 16        # points per task at most: a batch's rows reach points.csv together
BATCHES_PER_WORKER = 4  # at least this many tasks per worker, so the load stays balanced


def batch_size(n_points: int, n_workers: int) -> int:
    """Points per task for n_points on n_workers (1 for small sweeps)."""
    return max(1, min(BATCH_MAX, n_points // (BATCHES_PER_WORKER * max(n_workers, 1))))


def _warm(cfg: ExperimentConfig) -> bool:
    from frankctl.experiments.simulate import warm_up

    warm_up(cfg)
    return True


# --------------------------------------------------------------------------- points.csv

def points_cell(v: Any) -> str:
    """CSV text of a value (frankctl.runs.writers.fmt), with axis values that are lists or mappings as YAML."""
    if isinstance(v, (list, dict)):
        return yaml_value(v)
    return run_fmt(v)


def format_rows(cols: list[str], rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in rows:
        w.writerow([points_cell(row.get(c, math.nan)) for c in cols])
    return buf.getvalue()


def points_csv_text(plan: SweepPlan, results: list[dict]) -> str:
    """points.csv of a finished sweep from result rows (point_row): what run_sweep writes."""
    by_point = {r["point"]: r for r in results}
    rows = [{**by_point[p.index], **p.values} for p in plan.points if p.index in by_point]
    return format_rows(columns(plan), rows)


class PointsFile:
    """points.csv, appended row by row and flushed; read back (tolerating a torn last line) on resume."""

    def __init__(self, path: Path, cols: list[str]):
        self.path, self.cols = path, cols
        self._fh = None

    def read(self) -> dict[int, dict[str, str]]:
        if not self.path.exists():
            return {}
        text = read_text(self.path, what="points.csv", max_bytes=MAX_CSV_BYTES)
        lines = text.splitlines(keepends=True)
        if lines and not lines[-1].endswith("\n"):
            lines = lines[:-1]  # a row cut by a hard kill: that point runs again
        reader = csv.reader(lines)
        header = next(reader, None)
        if header is None:
            return {}
        if header != self.cols:
            raise ConfigError([f"{self.path}: columns differ from this sweep's; not the same sweep"])
        done: dict[int, dict[str, str]] = {}
        for fields in reader:
            if len(fields) != len(self.cols):
                continue
            row = dict(zip(self.cols, fields))
            if not row["point"].isdigit():
                raise UserFileError(self.path, f"point {row['point'][:20]!r} is not a point number; "
                                               "not a points.csv this sweep wrote")
            done[int(row["point"])] = row
        return done

    def rewrite(self, rows: list[dict[str, str]]) -> None:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.cols)
        for row in rows:
            w.writerow([row[c] for c in self.cols])
        tmp = self.path.with_suffix(".csv.tmp")
        tmp.write_text(buf.getvalue())
        tmp.replace(self.path)

    def open_append(self) -> None:
        if not self.path.exists():
            self.rewrite([])
        self._fh = open(self.path, "a", newline="")
        self._writer = csv.writer(self._fh, lineterminator="\n")

    def append(self, row: dict) -> dict[str, str]:
        text = {c: points_cell(row.get(c, math.nan)) for c in self.cols}
        self._writer.writerow([text[c] for c in self.cols])
        self._fh.flush()
        return text

    def close(self) -> None:
        if self._fh is not None and not self._fh.closed:
            self._fh.close()


def read_points(sweep_dir: Path) -> tuple[list[str], list[dict[str, str]]]:
    """(columns, rows) of a sweep directory's points.csv, rows in file order."""
    with open(Path(sweep_dir) / POINTS_CSV, newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


# --------------------------------------------------------------------------- the sweep directory

def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _write_json(path: Path, obj: Any) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    tmp.replace(path)


def sweep_meta(plan: SweepPlan) -> dict:
    return {
        "name": plan.name,
        "sweep_file": str(plan.spec_path),
        "base_config": str(plan.base_path),
        "fingerprint": plan.fingerprint,
        "n_points": len(plan.points),
        "axes": [{"column": a.column, "kind": a.kind, "key": a.key} for a in plan.axes],
        "metrics": list(plan.spec.metrics),
        "fixed_overrides": list(plan.spec.fixed),
        "created_utc": _now(),
        "sessions": [],
    }


def prepare_sweep_dir(plan: SweepPlan, sweep_dir: Path, resume: bool) -> dict:
    """Create the sweep directory, or check that an existing one holds this very sweep."""
    sweep_dir = Path(sweep_dir)
    meta_path = sweep_dir / SWEEP_JSON
    if meta_path.exists():
        if not resume:
            raise FileExistsError(f"{sweep_dir} already holds a sweep; pass --resume to continue it, "
                                  "or --out for a new directory")
        meta = read_json_object(meta_path, what="sweep.json")
        if meta.get("fingerprint") != plan.fingerprint:
            raise ConfigError([f"{sweep_dir} holds a different sweep (fingerprint {meta.get('fingerprint')}, "
                               f"this file gives {plan.fingerprint}): the sweep file, its base config or "
                               "the robot file changed; use a new --out"])
        return meta
    if sweep_dir.is_dir() and any(sweep_dir.iterdir()):
        raise FileExistsError(f"{sweep_dir} exists, is not empty and holds no sweep")
    claim_dir(sweep_dir, "a sweep")  # atomic: of two sweeps started into one --out, one proceeds
    write_new(sweep_dir / "sweep.yaml", plan.spec_text)
    release_claim(sweep_dir)
    write_new(sweep_dir / "base_config.yaml", dump_config(plan.base_config))
    meta = sweep_meta(plan)
    _write_json(meta_path, meta)
    return meta


# --------------------------------------------------------------------------- dask

def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def check_scheduler(scheduler: str, timeout_s: float = 5.0) -> None:
    """SchedulerError unless ``scheduler`` is a tcp:// (or host:port) address something listens
    on: checked before the sweep directory is created, so an unreachable or garbled address
    leaves nothing behind (issue 28). The full handshake is still dask_client's."""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        proto, loc = parse_address(scheduler, strict=False)
        if proto not in ("tcp", "tls", "ws", "wss"):
            raise ValueError(f"protocol {proto!r}; a sweep's scheduler is a tcp://, tls://, ws:// or wss:// address")
        host, port = parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise SchedulerError(f"--scheduler {scheduler}: not a scheduler address ({exc})") from None
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except (OSError, ValueError) as exc:
        raise SchedulerError(f"cannot reach the dask scheduler at {scheduler}: "
                             f"{getattr(exc, 'strerror', None) or exc}") from None


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A distributed Client: on the scheduler at ``scheduler``, else on a fresh LocalCluster."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(f"cannot reach the dask scheduler at {scheduler}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    # Processes, one thread each: the simulator releases the GIL only in its compiled tick loop and
    # apex planners (most of an apex-height run, a fifth of a step-length run: benchmarks/gil_share.py),
    # so threads would wait for each other on the rest.
    # Any free port for the scheduler's HTTP server (the dashboard, with bokeh): a fixed one
    # clashes when two sweeps, or a sweep and a notebook cluster, run side by side. Loopback
    # only, scheduler and dashboard: a sweep is nobody else's business.
    # The workers are started with SIGINT ignored (a child keeps an ignored signal, and Python
    # leaves it so): Ctrl-C in the terminal reaches the whole process group, and only the client
    # should act on it; it cancels the points and closes the cluster, without a traceback from
    # every worker.
    prev_int = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
    try:
        # silence_logs: the workers' own loggers (their processes, out of reach of the levels set
        # below): on a Ctrl-C under load a worker's heartbeat can still run after the scheduler
        # closed and printed a CommClosedError traceback (tests/hardening/test_signals.py)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL)
    finally:
        if prev_int is not None:
            signal.signal(signal.SIGINT, prev_int)
    client = Client(cluster)
    # A terminal's SIGTERM reaches the workers with the client: the cluster's event-loop thread can
    # see a worker die (and log a CommClosedError traceback through tornado) before the main
    # thread has run the signal handler. A worker lost for another reason still reaches the user,
    # as a point's error row or KilledWorker, so these loggers say nothing of their own.
    quiet = [logging.getLogger(n) for n in ("tornado.application", "distributed.nanny", "distributed.comm")]
    levels = [q.level for q in quiet]
    for q in quiet:
        q.setLevel(logging.CRITICAL)
    try:
        yield client
    except BaseException:
        # Closing on Ctrl-C kills busy workers; their comm errors are expected, not news.
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        raise
    finally:
        client.close()
        cluster.close()
        for q, level in zip(quiet, levels):
            q.setLevel(level)


@dataclass
class SweepResult:
    sweep_dir: Path
    rows: list[dict[str, str]]  # every row in points.csv, in point order
    ran: list[int] = field(default_factory=list)  # points computed by this call
    skipped: int = 0  # points already done before this call
    wall_s: float = 0.0  # from first submission to last result
    workers: int = 0
    total: int = 0

    @property
    def complete(self) -> bool:
        return len(self.rows) == self.total

    @property
    def points_per_s(self) -> float:
        return len(self.ran) / self.wall_s if self.wall_s > 0 else math.nan


def run_sweep(plan: SweepPlan, sweep_dir: Path, *, client: Any = None, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, retry_failed: bool = False,
              run_dirs: bool = False, warm: bool = True,
              on_start: Callable[[int, int, int], None] | None = None,
              on_point: Callable[[dict[str, str]], None] | None = None,
              runner: Callable[[PointTask], dict] | None = None, batch: int | None = None) -> SweepResult:
    """Run (or continue) a sweep into ``sweep_dir``; returns when every point has a row.

    ``client`` reuses a caller's dask Client (left open); otherwise one is made from
    ``scheduler``/``workers`` and closed at the end. ``on_start(total, done, n_workers)`` is
    called once before the first point, ``on_point(row)`` per finished point. ``runner`` replaces
    :func:`run_point` (it must be importable or picklable on the workers). An interruption
    (KeyboardInterrupt) cancels outstanding points and propagates; points.csv keeps every row.
    ``batch`` points go to a worker per task (default ``batch_size``); each point's row is the
    same whatever the batch, and a finished points.csv is in point order either way.
    """
    sweep_dir = Path(sweep_dir)
    meta = prepare_sweep_dir(plan, sweep_dir, resume)
    pfile = PointsFile(sweep_dir / POINTS_CSV, columns(plan))
    done = pfile.read()
    if retry_failed:
        done = {p: r for p, r in done.items() if r["status"] != "error"}
    pfile.rewrite([done[p] for p in sorted(done)])  # drops a torn last line, and retried rows
    todo = [p for p in plan.points if p.index not in done]
    result = SweepResult(sweep_dir, [], skipped=len(done), total=len(plan.points))

    def task(p) -> PointTask:
        rel = f"runs/p{p.index:05d}" if run_dirs else ""
        return PointTask(p.index, plan.configs[p.index], tuple(p.override_strings()),
                         str((sweep_dir / rel).resolve()) if run_dirs else None, rel)

    session = {"started_utc": _now(), "points_to_run": len(todo), "skipped": len(done),
               "scheduler": scheduler or ("client" if client is not None else "local")}
    if not todo:
        result.rows = [done[p] for p in sorted(done)]
        if on_start:
            on_start(len(plan.points), len(done), 0)
        return result
    with (_borrowed(client) if client is not None else dask_client(scheduler, workers)) as cl:
        n_workers = len(cl.scheduler_info().get("workers", {}))
        result.workers = n_workers
        session["workers"] = n_workers
        if warm:
            # Compile (or load numba's cache) on every worker up front, so the progress bar and
            # timings measure simulation; workers that join later warm up on their first point.
            try:
                cl.run(_warm, plan.configs[0])
            except Exception as exc:  # noqa: BLE001 - every point would fail the same way
                raise SchedulerError(f"the workers cannot run frankctl (is the same version installed "
                                     f"on them?): {_one_line(exc)}") from None
        if on_start:
            on_start(len(plan.points), len(done), n_workers)
        pfile.open_append()
        token = uuid.uuid4().hex[:8]
        t0 = time.perf_counter()
        futures = []
        try:
            from dask.distributed import as_completed

            nb = batch or batch_size(len(todo), n_workers)
            groups = [todo[i:i + nb] for i in range(0, len(todo), nb)]
            members = {f"frankctl-batch-{g[0].index}-{token}": [p.index for p in g] for g in groups}
            futures = [cl.submit(run_batch, [task(p) for p in g], runner, key=f"frankctl-batch-{g[0].index}-{token}",
                                 pure=False) for g in groups]
            # with_results: results are fetched in the background as tasks finish, not one
            # round trip per batch; errors come back as (type, exception, traceback).
            for fut, out in as_completed(futures, with_results=True, raise_errors=False):
                points = members[fut.key]
                if fut.status == "finished":
                    rows = out
                else:
                    exc = out[1] if isinstance(out, tuple) else out
                    rows = [point_row(pt, None, "", _one_line(exc) if exc else f"task {fut.status}")
                            for pt in points]
                fut.release()
                for point, res in zip(points, rows):
                    text = pfile.append({**res, **plan.points[point].values})
                    done[point] = text
                    result.ran.append(point)
                    if on_point:
                        on_point(text)
        except BaseException as exc:
            session["end"] = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"error: {_one_line(exc)}"
            if futures:
                cl.cancel(futures)
            raise
        finally:
            pfile.close()
            result.wall_s = time.perf_counter() - t0
            session.update(finished_utc=_now(), points_run=len(result.ran), wall_s=result.wall_s,
                           complete=len(done) == len(plan.points))
            meta.setdefault("sessions", []).append(session)
            _write_json(sweep_dir / SWEEP_JSON, meta)
    result.rows = [done[p] for p in sorted(done)]
    if len(done) == len(plan.points):
        pfile.rewrite(result.rows)
    return result


@contextmanager
def _borrowed(client: Any) -> Iterator[Any]:
    yield client
