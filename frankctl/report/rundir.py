"""Load one run directory (docs/run-format.md) into memory for the report.

A run directory may be read while its run is still going, or after it was killed: steps.csv and
trace.csv are flushed row by row, so the last line can be cut anywhere. Such a run is still
loaded (every complete row is kept) and marked incomplete, with the reasons in ``problems``;
only a directory that is not a run at all raises.
"""
from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from frankctl.runs import COMPLETED_STATUSES, FINAL_STATUSES  # noqa: F401  (re-exported for report modules)
from frankctl.userfiles import UserFileError, read_json_object, read_yaml

KNOWN_STATUSES = FINAL_STATUSES | {"running", "interrupted", "error", "aborted"}

# Files written at start: a directory with neither was never a run.
START_FILES = ("metadata.json", "config.yaml")

Columns = dict[str, np.ndarray]

# commands.csv `kind` (docs/hardware.md) as numbers: the report only needs "control" apart.
COMMAND_KINDS = {"control": 0.0, "resend": 1.0, "close": 2.0, "close_unsent": 3.0}


class ReportError(Exception):
    """Input the report cannot be made from; the message is meant for the user."""


class NotARunError(ReportError):
    """The path is not a run directory."""


class MixedKindsError(ReportError):
    """Runs of different experiment kinds were given together."""


@dataclass
class Table:
    """One CSV file as float columns, in file order (0/1 flags and NaN kept as floats)."""

    columns: Columns
    n_rows: int
    truncated: bool = False  # the last line was cut mid-row and dropped
    bad_rows: int = 0  # complete lines that could not be parsed, dropped

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def has(self, *names: str) -> bool:
        return all(n in self.columns for n in names)

    def get(self, name: str) -> np.ndarray | None:
        return self.columns.get(name)


@dataclass
class LoadedRun:
    """A run directory as the report reads it (:func:`load_run`): its JSON and YAML files, and
    steps.csv and trace.csv as column tables; ``problems`` says what was cut or unusable. The
    writing side is frankctl.runs.rundir.RunWriter."""

    path: Path
    name: str
    config: dict[str, Any]
    metadata: dict[str, Any]
    status: dict[str, Any]
    summary: dict[str, Any] | None
    overrides: list[str] | None
    steps: Table | None
    trace: Table | None
    problems: list[str] = field(default_factory=list)
    # Hardware runs only (docs/hardware.md): every TELEMETRY received, every COMMAND sent.
    telemetry: Table | None = None
    commands: Table | None = None

    @property
    def incomplete(self) -> bool:
        return bool(self.problems)

    @property
    def status_name(self) -> str:
        return str(self.status.get("status", "unknown"))

    @property
    def kind(self) -> str | None:
        return experiment_kind(self.metadata, self.summary, self.config)

    @property
    def controller_kind(self) -> str | None:
        ctrl = self.config.get("controller")
        if isinstance(ctrl, dict) and ctrl.get("kind") is not None:
            return str(ctrl["kind"])
        return None

    @property
    def plant_engine(self) -> str:
        """The plant the run was simulated on: "frankctl" (its own equations) or "mujoco"."""
        plant = self.config.get("plant")
        return str(plant.get("engine", "frankctl")) if isinstance(plant, dict) else "frankctl"

    @property
    def label(self) -> str:
        # "baseline (baseline)" says nothing twice: the controller only when the name lacks it;
        # a MuJoCo plant is named, as its figures are judged on physics the model does not have
        ck = self.controller_kind
        parts = [ck] if ck and ck.lower() not in self.name.lower() else []
        if self.plant_engine == "mujoco":
            parts.append("MuJoCo plant")
        return f"{self.name} ({', '.join(parts)})" if parts else self.name

    @property
    def source(self) -> str:
        """"hardware" for `run-hardware` runs (metadata.json has a "hardware" block), else "sim"."""
        return "hardware" if isinstance(self.metadata, dict) and "hardware" in self.metadata else "sim"

    @property
    def u_max(self) -> float | None:
        """Current limit [A] from the resolved config, wherever the robot parameters sit."""
        value = find_key(self.config, "u_max")
        try:
            return float(value) if value is not None else None
        except (TypeError, ValueError):
            return None


def experiment_kind(metadata: dict, summary: dict | None, config: dict) -> str | None:
    for source in (metadata, summary or {}, config):
        value = source.get("kind")
        if isinstance(value, str) and value:
            return value
    exp = config.get("experiment")
    if isinstance(exp, str):
        return exp
    if isinstance(exp, dict) and isinstance(exp.get("kind"), str):
        return exp["kind"]
    return None


def find_key(tree: Any, key: str) -> Any:
    """Breadth-first search of nested dicts, so a top-level or shallow key wins over deep ones."""
    queue = [tree]
    while queue:
        node = queue.pop(0)
        if isinstance(node, dict):
            if key in node:
                return node[key]
            queue.extend(v for v in node.values() if isinstance(v, dict))
    return None


def _parse_float(text: str) -> float:
    text = text.strip()
    if text == "":
        return math.nan
    lowered = text.lower()
    if lowered in ("true", "false"):
        return 1.0 if lowered == "true" else 0.0
    return float(text)


def parse_csv_text(text: str, codes: dict[str, dict[str, float]] | None = None) -> Table:
    """Parse run CSV text; a final line without its newline is a cut row and is dropped.

    ``codes`` maps a text column (commands.csv's ``kind``) to numbers per value, so the table
    stays all-float; an unknown value reads as NaN rather than dropping the row.
    """
    truncated = bool(text) and not text.endswith("\n")
    lines = text.splitlines()
    if truncated:
        lines = lines[:-1]
    if not lines:
        return Table(columns={}, n_rows=0, truncated=truncated)
    header = [h.strip() for h in next(csv.reader([lines[0]]))]
    body = [ln for ln in lines[1:] if ln.strip()]
    n_cols = len(header)
    if not body:
        return Table({h: np.empty(0) for h in header}, 0, truncated)

    coded = {header.index(c): m for c, m in (codes or {}).items() if c in header}
    try:
        if coded:
            raise ValueError("text columns")  # loadtxt cannot map them: the row-wise path
        # Fast path for clean numeric files; trace.csv is tens of thousands of rows.
        data = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", ndmin=2, dtype=float)
        if data.shape[1] != n_cols:
            raise ValueError("column count")
        bad = 0
    except ValueError:
        rows, bad = [], 0
        for fields in csv.reader(body):
            if len(fields) != n_cols:
                bad += 1
                continue
            try:
                rows.append([coded[j].get(f.strip(), math.nan) if j in coded else _parse_float(f)
                             for j, f in enumerate(fields)])
            except ValueError:
                bad += 1
        data = np.asarray(rows, dtype=float).reshape(len(rows), n_cols)
    columns = {h: np.ascontiguousarray(data[:, j]) for j, h in enumerate(header)}
    return Table(columns=columns, n_rows=data.shape[0], truncated=truncated, bad_rows=bad)


def _read_json(path: Path, problems: list[str]) -> dict | None:
    if not path.exists():
        return None
    try:
        return read_json_object(path, what=path.name)
    except UserFileError as exc:
        problems.append(f"{path.name} is unusable ({exc.rule})")
        return None


def _read_yaml(path: Path, problems: list[str]) -> Any:
    if not path.exists():
        return None
    try:
        return read_yaml(path, what=path.name, empty=None)
    except UserFileError as exc:
        problems.append(f"{path.name} is unusable ({exc.rule})")
        return None


def _looks_like_run(path: Path) -> bool:
    return any((path / f).is_file() for f in START_FILES)


def load_run(path: Path | str) -> LoadedRun:
    """Load a run directory; raises :class:`NotARunError` if ``path`` is not one."""
    path = Path(path)
    if not path.exists():
        raise NotARunError(f"{path}: no such directory")
    if not path.is_dir():
        raise NotARunError(f"{path}: not a directory (pass the run directory, not a file in it)")
    if not _looks_like_run(path):
        inner = sorted(p.name for p in path.iterdir() if p.is_dir() and _looks_like_run(p))
        hint = ""
        if inner:
            shown = ", ".join(inner[:3]) + (", …" if len(inner) > 3 else "")
            hint = f"; it contains {len(inner)} run directories ({shown}): pass those instead"
        raise NotARunError(
            f"{path}: not a run directory (no metadata.json or config.yaml){hint}"
        )

    problems: list[str] = []
    for f in START_FILES:
        if not (path / f).is_file():
            problems.append(f"{f} is missing")

    metadata = _read_json(path / "metadata.json", problems) or {}
    config = _read_yaml(path / "config.yaml", problems)
    if config is not None and not isinstance(config, dict):
        problems.append("config.yaml is not a mapping")
        config = None
    config = config or {}
    overrides = _read_yaml(path / "overrides.yaml", problems)
    if overrides is not None and not isinstance(overrides, list):
        overrides = [str(overrides)]

    status = _read_json(path / "status.json", problems)
    if status is None:
        if not (path / "status.json").exists():
            problems.append("status.json is missing")
        status = {"status": "unknown", "reason": "", "hops": None}
    state = str(status.get("status", "unknown"))
    if state not in FINAL_STATUSES:
        reason = status.get("reason") or ""
        problems.append(f"status is {state!r}" + (f" ({reason})" if reason else ""))

    summary = _read_json(path / "summary.json", problems)
    if summary is None and state in FINAL_STATUSES and not (path / "summary.json").exists():
        problems.append("summary.json is missing")

    steps = _load_table(path / "steps.csv", problems)
    trace = _load_trace(path, problems)
    telemetry = commands = None
    if isinstance(metadata.get("hardware"), dict):
        telemetry = _load_table(path / "telemetry.csv", problems)
        commands = _load_table(path / "commands.csv", problems, codes={"kind": COMMAND_KINDS})

    hops = status.get("hops")
    if state in FINAL_STATUSES and steps is not None and isinstance(hops, int):
        if hops != steps.n_rows:
            problems.append(f"status.json says {hops} hops but steps.csv has {steps.n_rows} rows")

    return LoadedRun(
        path=path,
        name=path.resolve().name,
        config=config,
        metadata=metadata,
        status=status,
        summary=summary,
        overrides=overrides,
        steps=steps,
        trace=trace,
        problems=problems,
        telemetry=telemetry,
        commands=commands,
    )


def _load_trace(run: Path, problems: list[str]) -> Table | None:
    """trace.csv, or trace.arrows (``--trace-format arrow``) when the run wrote that instead."""
    arrow = run / "trace.arrows"
    if (run / "trace.csv").is_file() or not arrow.is_file():
        return _load_table(run / "trace.csv", problems)
    from frankctl.traceio import read_arrow_trace

    try:
        cols, n, truncated = read_arrow_trace(arrow)
    except (OSError, ValueError) as exc:
        problems.append(f"{arrow.name} is unreadable ({exc})")
        return None
    if truncated:
        problems.append(f"{arrow.name} ends mid-batch (truncated); the partial batch was dropped")
    if not cols:
        problems.append(f"{arrow.name} is empty")
    return Table(columns=cols, n_rows=n, truncated=truncated)


def _load_table(path: Path, problems: list[str],
                codes: dict[str, dict[str, float]] | None = None) -> Table | None:
    if not path.is_file():
        problems.append(f"{path.name} is missing")
        return None
    try:
        table = parse_csv_text(path.read_text(encoding="utf-8", errors="replace"), codes)
    except OSError as exc:
        problems.append(f"{path.name} is unreadable ({exc})")
        return None
    if table.truncated:
        problems.append(f"{path.name} ends mid-row (truncated); the partial row was dropped")
    if table.bad_rows:
        problems.append(f"{path.name} has {table.bad_rows} malformed rows, dropped")
    if not table.columns:
        problems.append(f"{path.name} is empty")
    return table


def load_runs(paths: Iterable[Path | str]) -> list[LoadedRun]:
    """Load several runs, requiring one experiment kind; names are made unique for labels."""
    runs = [load_run(p) for p in paths]
    if not runs:
        raise ReportError("no run directories given")
    check_kinds(runs)
    taken: set[str] = set()
    for run in runs:
        # Two runs of the same name (e.g. copied from two machines) would share figure files.
        name, n = run.name, 1
        while name in taken:
            name, n = f"{run.name}-{n}", n + 1
        run.name = name
        taken.add(name)
    return runs


def check_kinds(runs: list[LoadedRun]) -> None:
    kinds = {r.kind for r in runs if r.kind is not None}
    if len(kinds) > 1:
        listing = "; ".join(f"{r.path} is {r.kind or 'of unknown kind'}" for r in runs)
        raise MixedKindsError(
            f"runs of different experiment kinds cannot share one report ({listing}); "
            f"make one report per kind"
        )
