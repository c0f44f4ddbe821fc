"""Everything sysid reads or writes: logs in, params files, excitation runs and fit reports out.

The other sysid modules are pure; this one is the only place that touches files.

A log is either a run directory (``frankctl simulate``, ``frankctl sysid excite``, later
``run-hardware``: ``trace.csv`` with ``metadata.json`` and ``config.yaml`` beside it) or a user
CSV in the format of docs/sysid.md: the run format's column names, of which sysid needs
``t, m_contact (or phase), m_theta, m_L, m_La, u_leg, u_hip`` and reads ``step`` and ``held``
when present. Leading ``# key: value`` lines may carry ``plant_params_hash``.
"""
from __future__ import annotations

import errno
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml
from pydantic import ValidationError

from frankctl.userfiles import MAX_CSV_BYTES, UserFileError, read_json_object, read_text, read_yaml_mapping
from frankctl.config.load import format_validation_error, load_config
from frankctl.params import RobotParams
from frankctl.sysid.errors import LogError, SysidError
from frankctl.sysid.excite import ExciteConfig, ExciteResult
from frankctl.sysid.segments import LogArrays

REQUIRED = ("t", "m_theta", "m_L", "m_La", "u_leg", "u_hip")
CONTACT = ("m_contact", "phase")   # the first one present is used
OPTIONAL = ("step", "held")


@dataclass
class Log:
    path: Path                         # the CSV that was read
    run_dir: Path | None
    arrays: LogArrays
    plant_params_hash: str | None      # the robot the log was recorded on
    plant_params: RobotParams | None   # its parameters, when the run directory says (config.yaml)
    contact_column: str
    notes: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------- reading logs

def read_log(path: str | Path) -> Log:
    """Read a run directory (or its trace.csv) or a user CSV; every problem names file and row."""
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file or directory")
    run_dir = None
    if path.is_dir():
        run_dir, csv_path = path, path / "trace.csv"
        if not csv_path.exists() and (path / "trace.arrows").exists():
            csv_path = path / "trace.arrows"
        if not csv_path.exists():
            raise LogError(f"{path}: a run directory needs trace.csv (run `frankctl simulate` without "
                           "--no-trace, or `frankctl sysid excite`)")
    else:
        csv_path = path
        if path.name in ("trace.csv", "trace.arrows") and (path.parent / "metadata.json").exists():
            run_dir = path.parent
    reader = _read_arrow if csv_path.suffix == ".arrows" else _read_csv
    meta, arrays, contact_col, notes = reader(csv_path)
    plant_hash = meta.get("plant_params_hash")
    plant_params = None
    if run_dir is not None:
        plant_hash, plant_params = _run_identity(run_dir, csv_path)
    return Log(path=csv_path, run_dir=run_dir, arrays=arrays, plant_params_hash=plant_hash,
               plant_params=plant_params, contact_column=contact_col, notes=notes)


def _read_csv(path: Path) -> tuple[dict[str, str], LogArrays, str, list[str]]:
    try:
        text = read_text(path, what="log", max_bytes=MAX_CSV_BYTES)
    except UserFileError as exc:
        raise LogError(str(exc)) from None
    lines = text.splitlines()
    meta: dict[str, str] = {}
    h = 0
    while h < len(lines) and (lines[h].startswith("#") or not lines[h].strip()):
        body = lines[h].lstrip("#").strip()
        if ":" in body:
            k, v = body.split(":", 1)
            meta[k.strip()] = v.strip()
        h += 1
    if h == len(lines):
        raise LogError(f"{path}: empty file (no header line)")
    header = [c.strip() for c in lines[h].split(",")]
    col = {c: i for i, c in enumerate(header)}
    missing = [c for c in REQUIRED if c not in col]
    contact_col = next((c for c in CONTACT if c in col), None)
    if contact_col is None:
        missing.append("m_contact (or phase)")
    if missing:
        raise LogError(f"{path}: line {h + 1} (header): missing column(s) {', '.join(missing)}; "
                       f"the header has {', '.join(header[:12])}{' ...' if len(header) > 12 else ''} "
                       "(docs/sysid.md lists the columns)")
    wanted = list(REQUIRED) + [contact_col] + [c for c in OPTIONAL if c in col]
    data_lines = lines[h + 1:]
    while data_lines and not data_lines[-1].strip():
        data_lines.pop()
    notes: list[str] = []
    n_fields = len(header)
    # Rows are written whole with their newline: a last line without one was cut by a kill,
    # wherever the cut fell (even just after its last comma, when its field count is right).
    torn = bool(data_lines) and not text.endswith(("\n", "\r")) and data_lines[-1] == lines[-1]
    if data_lines and (torn or len(data_lines[-1].split(",")) < n_fields):
        # An interrupted run keeps every row up to the moment; the last one may be cut short.
        notes.append(f"{path}: last line {h + 1 + len(data_lines)} is incomplete (interrupted run?); ignored")
        data_lines.pop()
    if not data_lines:
        raise LogError(f"{path}: no data rows after the header (line {h + 1})")
    idx = [col[c] for c in wanted]
    out = np.empty((len(data_lines), len(wanted)))
    for i, line in enumerate(data_lines):
        parts = line.split(",")
        if len(parts) != n_fields:
            raise LogError(f"{path}: row {i + 1} (line {h + 2 + i}): {len(parts)} fields, the header has {n_fields}")
        for j, k in enumerate(idx):
            try:
                out[i, j] = float(parts[k])
            except ValueError:
                raise LogError(f"{path}: row {i + 1} (line {h + 2 + i}): {wanted[j]} = {parts[k].strip()!r} "
                               "is not a number") from None
    return meta, *_checked(path, wanted, out, contact_col, h + 1), notes


def _read_arrow(path: Path) -> tuple[dict[str, str], LogArrays, str, list[str]]:
    """trace.arrows (frankctl/traceio.py): the same columns and checks as trace.csv."""
    from frankctl.traceio import read_arrow_trace

    try:
        cols, n, truncated = read_arrow_trace(path)
    except (OSError, ValueError) as exc:
        raise LogError(f"{path}: unreadable ({exc})") from None
    contact_col = next((c for c in CONTACT if c in cols), None)
    missing = [c for c in REQUIRED if c not in cols] + (["m_contact (or phase)"] if contact_col is None else [])
    if missing:
        raise LogError(f"{path}: missing column(s) {', '.join(missing)} (docs/sysid.md lists the columns)")
    notes = [f"{path}: the last record batch is incomplete (interrupted run?); ignored"] if truncated else []
    if n == 0:
        raise LogError(f"{path}: no data rows")
    wanted = list(REQUIRED) + [contact_col] + [c for c in OPTIONAL if c in cols]
    out = np.column_stack([cols[c] for c in wanted])
    # no header line: "line" is the row number + 1, as if it were trace.csv
    return {}, *_checked(path, wanted, out, contact_col, 1), notes


def _checked(path: Path, wanted: list[str], out: np.ndarray, contact_col: str, h: int) -> tuple[LogArrays, str]:
    """The log's arrays after the checks sysid needs; h is the header's line number (CSV)."""
    h -= 1
    bad = ~np.isfinite(out)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise LogError(f"{path}: row {i + 1} (line {h + 2 + i}): {wanted[j]} is {float(out[i, j])} "
                       f"({int(bad.any(axis=1).sum())} row(s) with NaN or inf in the columns sysid needs)")
    t = out[:, 0]
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise LogError(f"{path}: row {i + 1} (line {h + 2 + i}): time is not increasing (t = {float(t[i])!r} after "
                       f"t = {float(t[i - 1])!r} on the row before); logs must be in time order, one sample per row")
    get = {c: out[:, j] for j, c in enumerate(wanted)}
    for c in (contact_col, "held"):
        if c in get and not np.all((get[c] == 0) | (get[c] == 1)):
            i = int(np.flatnonzero((get[c] != 0) & (get[c] != 1))[0])
            raise LogError(f"{path}: row {i + 1} (line {h + 2 + i}): {c} = {float(get[c][i])!r}, expected 0 or 1")
    n = len(t)
    arrays = LogArrays(name=str(path), t=t, contact=get[contact_col],
                       held=get.get("held", np.zeros(n)), step=get.get("step", np.zeros(n)),
                       theta=get["m_theta"], L=get["m_L"], La=get["m_La"], u_leg=get["u_leg"],
                       u_hip=get["u_hip"], line=np.arange(1, n + 1) + (h + 1))
    return arrays, contact_col


def _run_identity(run_dir: Path, csv_path: Path) -> tuple[str | None, RobotParams | None]:
    """(plant_params_hash, plant parameters) of a run directory, checked against each other."""
    meta_path, cfg_path = run_dir / "metadata.json", run_dir / "config.yaml"
    h = None
    if meta_path.exists():
        try:
            h = read_json_object(meta_path, what="metadata.json").get("plant_params_hash")
        except UserFileError as exc:
            raise LogError(str(exc)) from None
    params = None
    if cfg_path.exists():
        try:
            cfg = read_yaml_mapping(cfg_path, what="config.yaml")
            robot = cfg.get("robot")
            scale = (cfg.get("plant") or {}).get("scale") or {}
            if isinstance(robot, dict):
                params = RobotParams.model_validate(robot).scaled(scale)
        except UserFileError as exc:
            raise LogError(str(exc)) from None
        except (ValidationError, KeyError, TypeError, AttributeError) as exc:
            raise LogError(f"{cfg_path}: its robot parameters cannot be read: {exc}") from None
    if params is not None and h is not None and params.params_hash() != h:
        raise LogError(f"{run_dir}: metadata.json says plant_params_hash {h}, but config.yaml's robot "
                       f"(with plant.scale) hashes to {params.params_hash()}: the run directory was altered")
    return h, params


def check_robot(logs: list[Log], prior: RobotParams, prior_name: str, fit: Iterable[str],
                allow_mismatch: bool = False) -> list[str]:
    """All logs from one robot, and that robot is the one --params describes (up to the fitted
    parameters). Raises LogError naming the first offending file."""
    notes: list[str] = []
    hashes = [(lg, lg.plant_params_hash) for lg in logs if lg.plant_params_hash]
    if len({h for _, h in hashes}) > 1:
        first, h0 = hashes[0]
        other, h1 = next((lg, h) for lg, h in hashes if h != h0)
        raise LogError(f"{other.path}: recorded on a different robot (plant params hash {h1}) than "
                       f"{first.path} ({h0}); fit one robot's logs at a time")
    if allow_mismatch:
        return notes
    fit = set(fit)
    ref = prior.model_dump()
    ref["d_l"] = prior.d_l_value
    for lg in logs:
        if lg.plant_params is not None:
            got = lg.plant_params.model_dump()
            got["d_l"] = lg.plant_params.d_l_value
            diffs = [n for n in ref if n not in fit and not _same(ref[n], got[n])]
            if diffs:
                shown = ", ".join(f"{n} = {got[n]!r} in the log vs {ref[n]!r}" for n in diffs[:4])
                raise LogError(
                    f"{lg.path}: recorded on a different robot (plant params hash {lg.plant_params_hash}) "
                    f"than {prior_name} (hash {prior.params_hash()}) describes, in parameters that are not "
                    f"being fitted: {shown}{' ...' if len(diffs) > 4 else ''}. Fit them (--fit), pass the "
                    "params file the log was recorded with (--params), or --allow-robot-mismatch")
        elif lg.plant_params_hash and lg.plant_params_hash != prior.params_hash():
            raise LogError(
                f"{lg.path}: recorded on robot {lg.plant_params_hash}, but {prior_name} is "
                f"{prior.params_hash()}, and the log does not say which values differ. Pass the params "
                "file it was recorded with (--params), or --allow-robot-mismatch if you know the "
                "parameters you are not fitting are right")
    return notes


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


# --------------------------------------------------------------------------- params files

def load_params_file(path: str | Path) -> RobotParams:
    path = Path(path)
    try:
        # An empty file is an error, not "the defaults": a prior nobody wrote is no prior.
        data = read_yaml_mapping(path, what="params file")
    except UserFileError as exc:
        raise SysidError(str(exc)) from None
    try:
        return RobotParams.model_validate(data)
    except ValidationError as exc:
        lines = format_validation_error(exc, data)
        raise SysidError(f"{path}: " + "; ".join(lines)) from None


def params_yaml(params: RobotParams, header: list[str]) -> str:
    """A params file in configs/frank.yaml's schema (loadable by frankctl.params.load_params)."""
    data = params.model_dump()
    data["d_l"] = params.d_l_value
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=False)
    return "".join(f"# {h}\n" for h in header) + body


def check_fit_outputs(out: Path, report_dir: Path) -> None:
    """Before a fit (minutes of work): ``out`` can be written as a file and ``report_dir`` made
    as a directory beside it, or OSError naming the path (read-only, missing, too long a name,
    a directory in the way of the file or a file in the way of the directory; issue 28)."""
    if out.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a directory; --out names the fitted params file", str(out))
    if report_dir.exists() and not report_dir.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "is a file; the fit's report directory goes there", str(report_dir))
    parent = out.parent
    if not parent.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "not a directory (or missing); --out must be in an existing one",
                                 str(parent))
    # a real file as long as the report directory's name: read-only, permissions, name length
    probe = parent / f".{report_dir.name}.{os.getpid()}.probe"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600))
    except OSError as exc:
        raise type(exc)(exc.errno, exc.strerror, str(out)) from None
    probe.unlink()


def write_text_new(path: Path, text: str, force: bool) -> None:
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; pass --force to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


# --------------------------------------------------------------------------- excitation runs

def load_excite_config(path: str | Path, overrides: list[str] | None = None,
                       seed: int | None = None) -> ExciteConfig:
    """Read an excitation config (``robot:`` a file relative to it, or inline), apply --set."""
    return load_config(path, ExciteConfig, overrides, seed)[0]


def write_excite_run(out: Path | None, cfg: ExciteConfig, result: ExciteResult, overrides: list[str], argv: list[str] | None,
                     stem: str = "sysid_excite", root: Path = Path("results")) -> Path:
    """A run directory in the run format (docs/run-format.md) holding the excitation log."""
    run = start_excite_run(out, cfg, overrides, argv, stem, root)
    finish_excite_run(run, cfg, result)
    return run.path


def start_excite_run(out: Path | None, cfg: ExciteConfig, overrides: list[str], argv: list[str] | None,
                     stem: str = "sysid_excite", root: Path = Path("results")):
    """Create the run directory and its start files (config.yaml, overrides, metadata.json)."""
    from frankctl.runs.rundir import RunWriter

    run = RunWriter.create(out, root, stem, cfg.seed)
    cfg_yaml = yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
    run.write_start(cfg_yaml, overrides, cfg.seed, cfg.kind, cfg.robot.params_hash(),
                    cfg.plant_params().params_hash(), argv)
    return run


def finish_excite_run(run, cfg: ExciteConfig, result: ExciteResult, status: str = "completed", reason: str = "",
                      extra_summary: dict | None = None) -> None:
    """trace.csv (the rows of ``result``), summary.json and status.json; closes the run."""
    from frankctl.runs.rundir import clean_json

    try:
        stream = run.stream("trace.csv", result.columns)
        if len(result.rows):
            stream.write_array(result.rows, fmt="%.10g")
    finally:
        run.close()
    caught = [e for e in result.episodes if e["ended"] != "completed"]
    run.write_json("summary.json", clean_json({"kind": cfg.kind, "episodes": result.episodes,
                                               "rows": int(len(result.rows))} | (extra_summary or {})))
    if status == "completed" and not reason and caught:
        reason = f"{len(caught)} episode(s) ended early"
    run.write_status(status, reason, len(result.episodes))
