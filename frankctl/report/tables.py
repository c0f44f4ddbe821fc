"""The report's numbers: one summary row per run, and the config keys that differ between runs.

Pure computation on loaded runs. Row keys reuse summary.json's names so report.csv and
summary.json can be compared column by column, and the statistics are defined as the simulator's
summary defines them (sample std, numpy's linear percentiles), so the two agree; only the
saturated share differs on purpose (tick-weighted here, a mean of per-step shares there).
Statistics skip NaN (step 0 has no step length, the first plan may not be timed).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .rundir import LoadedRun


@dataclass(frozen=True)
class Column:
    key: str  # the row's key: summary.json's name, SI as there
    header: str  # with the unit people read, for the page and the terminal
    fmt: str  # format spec for floats, applied after ``scale``
    scale: float = 1.0  # SI value times this is the value in ``header``'s unit
    csv_unit: str = ""  # report.csv writes ``key`` + this suffix where the name lacks its unit

    @property
    def csv_name(self) -> str:
        return self.key + self.csv_unit


# One unit per quantity in every human output (page, terminal): step-length errors in mm, the
# saturated share in %; report.csv keeps SI (m, a 0..1 fraction) and says so in the name.
COLUMNS: tuple[Column, ...] = (
    Column("run", "run", ""),
    Column("controller", "controller", ""),
    Column("status", "status", ""),
    Column("complete", "complete", ""),
    Column("hops", "hops", "d"),
    Column("apex_error_pct_mean", "apex error mean [% of clearance]", ".2f"),
    Column("apex_error_pct_std", "apex error std [% of clearance]", ".2f"),
    Column("apex_error_height_pct_mean", "apex error mean [% of height]", ".2f"),
    Column("apex_error_height_pct_std", "apex error std [% of height]", ".2f"),
    Column("step_length_error_mean", "step-length error mean [mm]", ".3f", 1e3, "_m"),
    Column("step_length_error_std", "step-length error std [mm]", ".3f", 1e3, "_m"),
    Column("u_peak_max", "peak current [A]", ".2f", 1.0, "_A"),
    Column("sat_share", "saturated share [%]", ".2f", 100.0, "_frac"),
    Column("L_rms_mm_mean", "L RMS error mean [mm]", ".3f"),
    Column("plan_ms_p50", "plan p50 [ms]", ".2f"),
    Column("plan_ms_p99", "plan p99 [ms]", ".2f"),
)
ROW_KEYS = tuple(c.key for c in COLUMNS) + ("kind",)

# |u_leg| within this fraction of u_max counts as saturated: the clip writes u_max itself, the
# tolerance only absorbs the CSV's decimal round trip.
SAT_REL_TOL = 1e-9


def _finite(values: np.ndarray | None) -> np.ndarray:
    if values is None:
        return np.empty(0)
    values = np.asarray(values, dtype=float)
    return values[np.isfinite(values)]


def _mean(values: np.ndarray | None) -> float:
    v = _finite(values)
    return float(np.mean(v)) if v.size else math.nan


def _std(values: np.ndarray | None) -> float:
    """Sample std (ddof=1), 0 for a single value: the definition summary.json is written with."""
    v = _finite(values)
    if v.size == 0:
        return math.nan
    return float(np.std(v, ddof=1)) if v.size > 1 else 0.0


def mean_std(values: np.ndarray | None) -> tuple[float, float]:
    """Mean and sample std of the finite values, as the summary table states them."""
    return _mean(values), _std(values)


def _max(values: np.ndarray | None) -> float:
    v = _finite(values)
    return float(np.max(v)) if v.size else math.nan


def _percentile(values: np.ndarray | None, q: float) -> float:
    v = _finite(values)
    return float(np.percentile(v, q)) if v.size else math.nan


def feasible_mask(run: LoadedRun) -> np.ndarray | None:
    """Steps the step-length planner marked feasible; all steps if the column is absent."""
    if run.steps is None:
        return None
    feasible = run.steps.get("feasible")
    if feasible is None:
        return np.ones(run.steps.n_rows, dtype=bool)
    return np.isfinite(feasible) & (feasible > 0.5)


def step_length_errors(run: LoadedRun) -> np.ndarray | None:
    """step_length_error [m] of feasible steps, or None for runs without the column."""
    if run.steps is None or "step_length_error" not in run.steps:
        return None
    return run.steps["step_length_error"][feasible_mask(run)]


def stance_mask(run: LoadedRun) -> np.ndarray | None:
    if run.trace is None or "phase" not in run.trace:
        return None
    return np.round(run.trace["phase"]) == 1


def saturated_share(run: LoadedRun) -> tuple[float, str]:
    """Share of stance ticks at |u_leg| = u_max, and where it came from ("trace" or "steps").

    Tick-weighted over the whole run from trace.csv when it has the currents; otherwise the
    per-step shares weighted by stance duration, which is the same weighting at a fixed rate.
    """
    u_max = run.u_max
    stance = stance_mask(run)
    if stance is not None and "u_leg" in run.trace and u_max is not None and stance.any():
        u_leg = np.abs(run.trace["u_leg"][stance])
        return float(np.mean(u_leg >= u_max * (1.0 - SAT_REL_TOL))), "trace"
    if run.steps is None or "sat_share" not in run.steps:
        return math.nan, "none"
    share = run.steps["sat_share"]
    weight = np.ones_like(share)
    if run.steps.has("t_td", "t_to"):
        weight = run.steps["t_to"] - run.steps["t_td"]
    ok = np.isfinite(share) & np.isfinite(weight) & (weight > 0)
    if not ok.any():
        return math.nan, "none"
    return float(np.sum(share[ok] * weight[ok]) / np.sum(weight[ok])), "steps"


def peak_current(run: LoadedRun) -> float:
    """Largest |u_leg| [A] in stance: steps.csv's u_peak, else the trace's stance ticks."""
    if run.steps is not None and "u_peak" in run.steps and _finite(run.steps["u_peak"]).size:
        return _max(run.steps["u_peak"])
    stance = stance_mask(run)
    if stance is not None and "u_leg" in run.trace and stance.any():
        return float(np.max(np.abs(run.trace["u_leg"][stance])))
    return math.nan


def summary_row(run: LoadedRun) -> dict[str, Any]:
    steps = run.steps
    col = (lambda name: steps.get(name)) if steps is not None else (lambda name: None)
    hops = steps.n_rows if steps is not None else int(run.status.get("hops") or 0)
    sl_err = step_length_errors(run)
    sat, _ = saturated_share(run)
    return {
        "run": run.name,
        "controller": run.controller_kind or "",
        "status": run.status_name,
        "complete": not run.incomplete,
        "hops": hops,
        "apex_error_pct_mean": _mean(col("apex_error_pct")),
        "apex_error_pct_std": _std(col("apex_error_pct")),
        "apex_error_height_pct_mean": _mean(col("apex_error_height_pct")),
        "apex_error_height_pct_std": _std(col("apex_error_height_pct")),
        "step_length_error_mean": _mean(sl_err),
        "step_length_error_std": _std(sl_err),
        "u_peak_max": peak_current(run),
        "sat_share": sat,
        "L_rms_mm_mean": _mean(col("L_rms_mm")),
        "plan_ms_p50": _percentile(col("plan_ms"), 50),
        "plan_ms_p99": _percentile(col("plan_ms"), 99),
        "kind": run.kind or "",
    }


def clamped_hops_note(run: LoadedRun) -> str | None:
    """What the headline apex error counts when some commands were out of reach, or None.

    The headline (summary.json's apex_error_pct_mean, the tables' "apex error") is over all
    hops, clamped ones included: a clamped hop's error is against the command it could not
    reach. This says so and gives the error over the hops in reach beside it.
    """
    st = run.steps
    if st is None or "clamped" not in st or "apex_error_pct" not in st:
        return None
    clamped = st["clamped"] == 1
    if not clamped.any():
        return None
    mean, std = mean_std(st["apex_error_pct"][~clamped])
    hops = ", ".join(str(int(h) + 1) for h in st["step"][clamped]) if "step" in st else "?"
    return (f"{run.name}: the apex error counts all {st.n_rows} hops, the {int(clamped.sum())} "
            f"clamped (command out of reach: hop{'s' if clamped.sum() > 1 else ''} {hops}) "
            f"among them; over the {int((~clamped).sum())} hops in reach it is "
            f"{mean:.2f} ± {std:.2f} % of clearance.")


def summary_mismatches(run: LoadedRun, row: dict[str, Any]) -> list[str]:
    """Where summary.json disagrees with what the CSVs give: a sign the two writers drifted.

    sat_share is not compared: the two are weighted differently by design.
    """
    if run.summary is None or run.incomplete:
        return []
    out = []
    for key in ("hops", "apex_error_pct_mean", "apex_error_pct_std", "apex_error_height_pct_mean",
                "apex_error_height_pct_std", "u_peak_max",
                "L_rms_mm_mean", "plan_ms_p50", "plan_ms_p99", "step_length_error_mean",
                "step_length_error_std"):
        if key not in run.summary:
            continue
        try:
            theirs = float(run.summary[key])
        except (TypeError, ValueError):
            continue
        ours = float(row[key])
        if math.isnan(theirs) and math.isnan(ours):
            continue
        if not math.isclose(theirs, ours, rel_tol=1e-6, abs_tol=1e-9):
            out.append(f"{run.name}: summary.json {key}={theirs:g} but steps.csv gives {ours:g}")
    return out


def format_cell(column: Column, value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return format(value * column.scale, column.fmt or "g")
    return str(value)


# --- config differences ------------------------------------------------------------------


class _Missing:
    """A key absent from one run's config (distinct from an explicit null)."""

    def __repr__(self) -> str:
        return "<missing>"

    def __bool__(self) -> bool:
        return False


MISSING: Any = _Missing()


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Nested mappings to dotted keys; lists stay whole values (a foothold list is one setting)."""
    if isinstance(tree, dict) and tree:
        out: dict[str, Any] = {}
        for key, value in tree.items():
            dotted = f"{prefix}.{key}" if prefix else str(key)
            out.update(flatten(value, dotted))
        return out
    return {prefix: tree} if prefix else {}


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if type(a) is not type(b) and not (
        isinstance(a, (int, float)) and isinstance(b, (int, float))
        and not isinstance(a, bool) and not isinstance(b, bool)
    ):
        return False  # 1 and True, or "1" and 1, are different settings
    return a == b


def transport(port: Any) -> str:
    """How a run-hardware port reached the device: the emulator's TCP, a pty, or a serial port."""
    port = str(port or "")
    if port.startswith("socket://"):
        return "tcp"
    if port.startswith("/dev/pts/") or port.startswith("/dev/ptmx"):
        return "pty"
    return "serial" if port else "unknown"


# run_identity's keys in the order the page lists them: what ran, over what, with which device.
IDENTITY_KEYS = ("source", "transport", "port", "baud", "dry_run", "device_id", "firmware",
                 "protocol", "horizon", "device_horizon_max", "tick_rate_hz", "watchdog_ms",
                 "device_u_max_A", "scheduling")


def run_identity(run: LoadedRun) -> dict[str, Any]:
    """Where a run ran, from metadata.json: config.yaml alone does not say a run was on hardware
    (its ``link:`` section is there, with defaults, in simulated runs too), nor which device
    answered. Keyed under ``run.`` in the config differences."""
    hw = run.metadata.get("hardware") if isinstance(run.metadata, dict) else None
    if not isinstance(hw, dict):
        return {"source": "simulated", "transport": "none (simulated plant)"}
    dev = hw.get("device") if isinstance(hw.get("device"), dict) else {}
    out = {"source": "hardware", "transport": transport(hw.get("port")), "port": hw.get("port"),
           "baud": hw.get("baud"), "dry_run": hw.get("dry_run"),
           "device_id": dev.get("device_id"), "firmware": dev.get("firmware"),
           "protocol": dev.get("protocol"), "horizon": hw.get("horizon"),
           "device_horizon_max": dev.get("horizon_max"), "tick_rate_hz": dev.get("tick_rate_hz"),
           "watchdog_ms": dev.get("watchdog_ms"), "device_u_max_A": dev.get("u_max_A"),
           "scheduling": hw.get("scheduling")}
    return {k: v for k, v in out.items() if v is not None}


def run_config_diff(runs: Sequence[LoadedRun]) -> dict[str, list[Any]]:
    """config_diff over each run's config plus its :func:`run_identity` under ``run.``, listed
    first: that a run was on hardware, over what and with which device is the difference that
    explains the rest."""
    # "run" is no config section (configs/*.yaml, frankctl/config/schema.py), so it cannot clash.
    trees = [{**(r.config or {}), "run": run_identity(r)} for r in runs]
    diff = config_diff(trees)
    order = {k: i for i, k in enumerate(IDENTITY_KEYS)}
    first = sorted((k for k in diff if k.startswith("run.")), key=lambda k: order.get(k[4:], 99))
    return {k: diff[k] for k in first + [k for k in diff if not k.startswith("run.")]}


def config_diff(configs: Sequence[dict[str, Any]]) -> dict[str, list[Any]]:
    """Dotted keys whose values differ between configs, with each config's value (or MISSING)."""
    flat = [flatten(c or {}) for c in configs]
    keys = sorted(set().union(*flat)) if flat else []
    diff: dict[str, list[Any]] = {}
    for key in keys:
        values = [f.get(key, MISSING) for f in flat]
        first = values[0]
        if any(
            (v is MISSING) != (first is MISSING) or (v is not MISSING and not _same(v, first))
            for v in values[1:]
        ):
            diff[key] = values
    return diff


def format_config_value(value: Any) -> str:
    if value is MISSING:
        return "(absent)"
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)
