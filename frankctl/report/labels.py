"""One table of what each sweep column is, in which unit people read it: axis labels of the sweep
figures and pages, and the units of the comparison tables.

A config key's label comes from the config schema (the pydantic field's description and the
unit in its brackets), turned into a display unit where SI would print 0.00005 (metres of
sensor noise read as millimetres); a few keys the schema cannot name well (per-channel sensor
noise, plant factors, the ground profile) and the metrics of points.csv are listed here.
CSV files keep SI; only figures, pages and Markdown use the display unit.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Quantity:
    label: str  # what it is, for people
    unit: str  # display unit; "" for a category, "-" for a ratio
    scale: float = 1.0  # SI value times this is the value in ``unit``

    @property
    def axis_label(self) -> str:
        return f"{self.label} [{self.unit}]" if self.unit else self.label


# SI unit -> (display unit, scale) for quantities that are small in SI
_SMALL = {"m": ("mm", 1e3), "rad": ("mrad", 1e3), "m or rad": ("mm or mrad", 1e3)}
_CHANNEL = {"theta": ("leg angle θ", "rad"), "L": ("L", "m"), "La": ("L_a", "m"),
            "x": ("x", "m"), "y": ("y", "m")}
_SENSOR_FIELD = {"noise_std": "sensor noise σ", "resolution": "sensor resolution"}

# points.csv metrics (summary.json keys, docs/run-format.md); sat_share is a 0..1 fraction there
METRICS: dict[str, Quantity] = {
    "apex_error_pct_mean": Quantity("mean apex error, all hops", "% of clearance"),
    "apex_error_pct_mean_hop3on": Quantity("mean apex error, hops 3+", "% of clearance"),
    "apex_error_pct_max": Quantity("largest apex error", "% of clearance"),
    "apex_error_pct_std": Quantity("apex error std", "% of clearance"),
    "apex_error_height_pct_mean": Quantity("mean apex error, all hops", "% of height"),
    "apex_error_height_pct_std": Quantity("apex error std", "% of height"),
    "xdot_error_pct_abs_mean_hop5on": Quantity("mean |apex speed error|, hops 5+", "% of command"),
    "xdot_error_pct_abs_max_hop5on": Quantity("largest |apex speed error|, hops 5+", "% of command"),
    "L_rms_mm_mean": Quantity("stance |L − L_ref| RMS", "mm"),
    "sat_share": Quantity("saturated share of stance", "%", 100.0),
    "u_peak_max": Quantity("peak |u_leg|", "A"),
    "slip_steps": Quantity("steps with slip", "steps"),
    "clamped_commands": Quantity("commands out of reach", "commands"),
    "sim_time_s": Quantity("simulated time", "s"),
    "step_length_error_mean": Quantity("mean step-length error", "mm", 1e3),
    "step_length_abs_error_mean": Quantity("mean |step-length error|", "mm", 1e3),
    "step_length_abs_error_max": Quantity("largest |step-length error|", "mm", 1e3),
}

_FIXED: dict[str, Quantity] = {
    "ground": Quantity("ground profile", ""),
    "seed": Quantity("seed", ""),
    "sample": Quantity("Monte Carlo sample", ""),
}


def _schema_field(key: str) -> Any | None:
    """The pydantic FieldInfo of a dotted config key, or None."""
    from frankctl.config.schema import ExperimentConfig

    model: Any = ExperimentConfig
    info = None
    for part in key.split("."):
        fields = getattr(model, "model_fields", None)
        if not fields or part not in fields:
            return None
        info = fields[part]
        model = info.annotation
    return info


def quantity(column: str) -> Quantity:
    """Label, display unit and scale of a points.csv column (config key, axis or metric)."""
    if column in METRICS:
        return METRICS[column]
    if column in _FIXED:
        return _FIXED[column]
    m = re.fullmatch(r"sensors\.(\w+)\.(noise_std|resolution)", column)
    if m and m.group(1) in _CHANNEL:
        name, si = _CHANNEL[m.group(1)]
        unit, scale = _SMALL[si]
        return Quantity(f"{name} {_SENSOR_FIELD[m.group(2)]}", unit, scale)
    m = re.fullmatch(r"plant\.scale\.(\w+)", column)
    if m:
        return Quantity(f"plant {m.group(1)} ÷ model {m.group(1)}", "-")
    info = _schema_field(column)
    if info is not None and info.description:
        text = info.description
        unit_m = re.search(r"\[([^\]]+)\]", text)
        unit = unit_m.group(1) if unit_m else ""
        label = re.sub(r"\s*\[[^\]]+\]", "", text).strip()
        leaf = column.rsplit(".", 1)[-1]
        return Quantity(f"{leaf}: {label}" if label else leaf, unit)
    return Quantity(column, "")


def axis_label(column: str) -> str:
    return quantity(column).axis_label
