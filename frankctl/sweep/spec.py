"""Sweep files: a base experiment config and the axes to vary, expanded into validated points.

A point is an ordinary simulate run: the base config plus a list of ``dotted.key=value``
overrides. Expansion is deterministic (same file, same points, same order, same random draws),
and every point is validated with the experiment schema before anything runs, so a typo in an
axis key stops the sweep at once, naming the key. Format and examples: docs/sweep.md.
"""
from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import pickle
import re
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import yaml
from pydantic import (BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, field_validator,
                      model_validator)

from frankctl.userfiles import parse_yaml, read_text
from frankctl.config.load import apply_override, format_validation_error, load_experiment, parse_override, validate
from frankctl.config.schema import ExperimentConfig, KeyedError
from frankctl.userfiles import ConfigError
from frankctl.params import RobotParams

# Deterministic per-point metrics written to points.csv (summary.json keys, docs/run-format.md).
# Wall-clock timings are left out on purpose: they would make two runs of one sweep differ.
METRICS = ("apex_error_pct_mean", "apex_error_pct_std", "apex_error_pct_max", "apex_error_pct_mean_hop3on",
           "xdot_error_pct_abs_mean_hop5on", "xdot_error_pct_abs_max_hop5on", "clamped_commands", "L_rms_mm_mean",
           "u_peak_max", "sat_share", "slip_steps", "sim_time_s")
STEP_LENGTH_METRICS = ("step_length_error_mean", "step_length_error_std", "step_length_abs_error_mean",
                       "step_length_abs_error_max")  # step_length runs only
Metric = Literal["apex_error_pct_mean", "apex_error_pct_std", "apex_error_pct_max", "apex_error_pct_mean_hop3on",
                 "xdot_error_pct_abs_mean_hop5on", "xdot_error_pct_abs_max_hop5on", "clamped_commands", "L_rms_mm_mean",
                 "u_peak_max", "sat_share", "slip_steps", "sim_time_s",
                 "step_length_error_mean", "step_length_error_std", "step_length_abs_error_mean",
                 "step_length_abs_error_max"]

NUMERIC_PARAMS = tuple(n for n, f in RobotParams.model_fields.items() if f.annotation in (float, float | None))

# Draws are rounded so points.csv shows the exact value each point ran with, readably.
DRAW_DIGITS = 6
MAX_PROBLEMS = 12


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class UniformDraw(_Strict):
    uniform: tuple[float, float] = Field(description="[low, high)")

    @field_validator("uniform", mode="before")
    @classmethod
    def _pair(cls, v):
        return _two(v)

    @field_validator("uniform")
    @classmethod
    def _ordered(cls, v):
        if not (math.isfinite(v[0]) and math.isfinite(v[1]) and v[0] <= v[1]):
            raise ValueError(f"need finite low <= high, got {list(v)}")
        return v

    def sample(self, rng: np.random.Generator, n: int) -> list[float]:
        return [_round(x) for x in rng.uniform(self.uniform[0], self.uniform[1], n)]


class NormalArgs(_Strict):
    mean: float = Field(allow_inf_nan=False)
    std: float = Field(ge=0, allow_inf_nan=False)
    min: float | None = Field(None, description="clip below", allow_inf_nan=False)
    max: float | None = Field(None, description="clip above", allow_inf_nan=False)


class NormalDraw(_Strict):
    normal: NormalArgs

    @field_validator("normal", mode="before")
    @classmethod
    def _mapping(cls, v):
        if not isinstance(v, (dict, NormalArgs)):
            raise ValueError("needs a mapping {mean, std} (optionally min, max), not a list")
        return v

    def sample(self, rng: np.random.Generator, n: int) -> list[float]:
        a = self.normal
        x = rng.normal(a.mean, a.std, n)
        x = np.clip(x, -np.inf if a.min is None else a.min, np.inf if a.max is None else a.max)
        return [_round(v) for v in x]


class IntegersDraw(_Strict):
    integers: tuple[int, int] = Field(description="[low, high): e.g. a seed per sample")

    @field_validator("integers", mode="before")
    @classmethod
    def _pair(cls, v):
        return _two(v)

    @field_validator("integers")
    @classmethod
    def _ordered(cls, v):
        if v[0] >= v[1]:
            raise ValueError(f"need low < high, got {list(v)}")
        return v

    def sample(self, rng: np.random.Generator, n: int) -> list[int]:
        return [int(x) for x in rng.integers(self.integers[0], self.integers[1], n)]


class ChoiceDraw(_Strict):
    choice: list[Any] = Field(min_length=1)

    def sample(self, rng: np.random.Generator, n: int) -> list[Any]:
        return [copy.deepcopy(self.choice[i]) for i in rng.integers(0, len(self.choice), n)]


def _two(v: Any) -> Any:
    """[low, high] as written; a list of another length is said as such, not as pydantic's
    "uniform.1: required key is missing"."""
    if isinstance(v, (list, tuple)) and len(v) != 2:
        raise ValueError(f"needs two numbers [low, high], got {len(v)}")
    return v


_DRAW_KINDS = {"uniform": "UniformDraw", "normal": "NormalDraw", "integers": "IntegersDraw", "choice": "ChoiceDraw"}


def _draw_kind(v: Any) -> str | None:
    """The draw the user meant, from the one key it has: its errors alone are reported, not
    every member's of the union ("uniform: required key is missing" under a normal draw)."""
    if isinstance(v, BaseModel):
        return type(v).__name__
    kinds = [_DRAW_KINDS[k] for k in _DRAW_KINDS if isinstance(v, dict) and k in v]
    return kinds[0] if len(kinds) == 1 else None


# Tags are the class names: format_validation_error drops such loc parts (they are no keys).
Draw = Annotated[Union[Annotated[UniformDraw, Tag("UniformDraw")], Annotated[NormalDraw, Tag("NormalDraw")],
                       Annotated[IntegersDraw, Tag("IntegersDraw")], Annotated[ChoiceDraw, Tag("ChoiceDraw")]],
                 Discriminator(_draw_kind, custom_error_type="draw_kind",
                               custom_error_message="a draw is one mapping of uniform: [low, high], "
                                                    "normal: {mean, std}, integers: [low, high] or choice: [values]")]


class Perturb(_Strict):
    pct: float = Field(gt=0, lt=100, description="uniform: half-width; normal: std [% of the value]")
    dist: Literal["uniform", "normal"] = "uniform"

    @model_validator(mode="after")
    def _positive_factor(self) -> "Perturb":
        # Normal draws are clipped at 3 std; beyond 33 % that could reach a factor <= 0.
        if self.dist == "normal" and self.pct >= 100 / 3:
            raise ValueError(f"normal perturbation pct={self.pct} must be below 33.3 (clipped at 3 std)")
        return self

    def deltas(self, rng: np.random.Generator, n: int) -> np.ndarray:
        s = self.pct / 100
        if self.dist == "uniform":
            return rng.uniform(-s, s, n)
        return np.clip(rng.normal(0.0, s, n), -3 * s, 3 * s)


MAX_SWEEP_POINTS = 100_000  # points of one sweep, grid x grounds x seeds x samples (docs/limits.md)


class RandomAxis(_Strict):
    """Monte Carlo samples: each sample draws every variable once, the same across grid points."""

    samples: int = Field(ge=1, le=MAX_SWEEP_POINTS, description="number of samples")
    seed: int = Field(0, ge=0, description="seed of the draws (not the experiment's seed)")
    draws: dict[str, Draw] = Field(default_factory=dict, description="dotted key -> distribution")
    perturb: dict[str, Union[float, Perturb]] = Field(
        default_factory=dict, description="robot parameter -> percent (uniform) or {pct, dist}")

    @field_validator("perturb")
    @classmethod
    def _params(cls, v: dict) -> dict:
        out = {}
        for name, p in v.items():
            if name not in NUMERIC_PARAMS:
                raise ValueError(f"'{name}' is not a numeric robot parameter (one of {', '.join(NUMERIC_PARAMS)})")
            if isinstance(p, (int, float)) and not 0 < p < 100:
                # named as the user wrote it (random.perturb.k), not as the Perturb it becomes
                raise KeyedError(f"random.perturb.{name}", p, "a perturbation is a percentage of the value, "
                                 "in (0, 100)")
            out[name] = Perturb(pct=p) if isinstance(p, (int, float)) else p
        return out


class SeedRange(_Strict):
    count: int = Field(ge=1, le=MAX_SWEEP_POINTS)
    start: int = Field(0, ge=0)


class SweepSpec(_Strict):
    base: str = Field(description="experiment config, relative to the sweep file")
    name: str | None = Field(None, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$",
                             description="names the default sweep directory; default: the file's stem")
    description: str = ""
    fixed: list[str] = Field(default_factory=list, alias="set",
                             description="overrides applied to every point, dotted.key=value")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="dotted key -> values (cartesian product)")
    grounds: dict[str, dict[str, Any]] = Field(default_factory=dict, description="name -> ground mapping")
    seeds: Union[list[int], SeedRange, None] = Field(None, description="experiment seeds (noise, rough ground)")
    random: RandomAxis | None = None
    metrics: list[Metric] = Field(default_factory=lambda: ["apex_error_pct_mean"], min_length=1,
                                  description="metrics for the report and the final table; first is the headline")

    @field_validator("grid")
    @classmethod
    def _non_empty(cls, v: dict) -> dict:
        for key, values in v.items():
            if not values:
                raise ValueError(f"grid axis '{key}' has no values")
        return v

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_count(cls, v):
        count = v.get("count") if isinstance(v, dict) else None
        if isinstance(count, int) and count > MAX_SWEEP_POINTS:
            raise ValueError(f"count = {count}: at most {MAX_SWEEP_POINTS} seeds (docs/limits.md)")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if isinstance(v, list) and (not v or any(s < 0 for s in v) or len(set(v)) != len(v)):
            raise ValueError("seeds must be a non-empty list of distinct non-negative integers")
        return v

    def seed_list(self) -> list[int] | None:
        if self.seeds is None:
            return None
        if isinstance(self.seeds, SeedRange):
            return list(range(self.seeds.start, self.seeds.start + self.seeds.count))
        return list(self.seeds)


# --------------------------------------------------------------------------- expansion

@dataclass(frozen=True)
class Axis:
    column: str  # points.csv column
    kind: Literal["grid", "ground", "seed", "sample", "draw", "perturb"]
    key: str  # dotted experiment key it sets ('' for sample)


@dataclass(frozen=True)
class Point:
    index: int
    values: dict[str, Any]  # column -> value, as shown in points.csv
    overrides: tuple[tuple[str, Any], ...]  # (dotted key, value), applied in order to the base

    def override_strings(self) -> list[str]:
        return [f"{k}={yaml_value(v)}" for k, v in self.overrides]


@dataclass
class SweepPlan:
    spec: SweepSpec
    spec_path: Path
    spec_text: str
    base_path: Path
    base_config: ExperimentConfig
    axes: list[Axis]
    points: list[Point]
    configs: list[ExperimentConfig]
    fingerprint: str

    @property
    def name(self) -> str:
        return self.spec.name or self.spec_path.stem

    @property
    def columns(self) -> list[str]:
        return [a.column for a in self.axes]

    @property
    def metric_columns(self) -> list[str]:
        return plan_metrics(self.configs)


def plan_metrics(configs: list[ExperimentConfig]) -> list[str]:
    extra = STEP_LENGTH_METRICS if any(c.kind == "step_length" for c in configs) else ()
    return [*METRICS, *extra]


def _round(x: float) -> float:
    return float(f"{float(x):.{DRAW_DIGITS}g}")


def _plain(v: Any) -> bool:
    return isinstance(v, (bool, int)) or (isinstance(v, float) and math.isfinite(v))


def yaml_value(v: Any) -> str:
    """A value as override text that parse_override reads back to the same value (1e-05 included)."""
    # Numbers take the fast path (a sweep of 10k points has ~10^5 of them); YAML 1.1 reads
    # '1e-05' as a string, so an exponent without a dot gets one.
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float) and math.isfinite(v):
        text = repr(v)
        if "e" in text and "." not in text:
            mant, exp = text.split("e")
            text = f"{mant}.0e{exp}"
        return text
    memo = repr(v)
    text = _YAML_MEMO.get(memo)
    if text is None:
        text = yaml.safe_dump(v, default_flow_style=True, width=1 << 30).strip()
        if text.endswith("\n..."):
            text = text[: -len("\n...")].strip()
        elif text.endswith("..."):
            text = text[:-3].strip()
        if len(_YAML_MEMO) < 4096:  # ground profiles and choices: few distinct values, many points
            _YAML_MEMO[memo] = text
    return text


_YAML_MEMO: dict[str, str] = {}


def _key_rng(seed: int, key: str) -> np.random.Generator:
    # One stream per key: adding or removing a draw leaves every other draw unchanged.
    return np.random.default_rng([seed, zlib.crc32(key.encode())])


def _spec_error(path: Path, exc: ValidationError, data: dict) -> ConfigError:
    return ConfigError([f"{path}: {line}" for line in format_validation_error(exc, data)])


def _check_overlaps(axes: list[Axis], path: Path) -> None:
    keys = [(a.key, a.column) for a in axes if a.key]
    problems = []
    for (k1, c1), (k2, c2) in itertools.combinations(keys, 2):
        if k1 == k2 or k2.startswith(k1 + ".") or k1.startswith(k2 + "."):
            problems.append(f"{path}: axes '{c1}' and '{c2}' both set {min(k1, k2, key=len)}")
    if problems:
        raise ConfigError(problems)


def n_points(spec: SweepSpec) -> int:
    """How many points the sweep expands to, counted without expanding it."""
    n = math.prod(len(v) for v in spec.grid.values())
    n *= max(1, len(spec.grounds))
    if isinstance(spec.seeds, list):
        n *= len(spec.seeds)
    elif spec.seeds is not None:
        n *= spec.seeds.count
    if spec.random is not None:
        n *= spec.random.samples
    return n


def expand(spec: SweepSpec, base_data: dict, path: Path = Path("sweep")) -> tuple[list[Axis], list[Point]]:
    """The points of a sweep, in a fixed order: grid (first key slowest), ground, seed, sample."""
    n = n_points(spec)
    if n > MAX_SWEEP_POINTS:
        sizes = [f"{k}: {len(v)}" for k, v in spec.grid.items()] + (
            [f"grounds: {len(spec.grounds)}"] if spec.grounds else []) + (
            [f"seeds: {n_points(spec.model_copy(update={'grid': {}, 'grounds': {}, 'random': None}))}"]
            if spec.seeds is not None else []) + ([f"samples: {spec.random.samples}"] if spec.random else [])
        raise ConfigError([f"{path}: the sweep has {n} points ({' x '.join(sizes)}); at most "
                           f"{MAX_SWEEP_POINTS} points per sweep (docs/limits.md)"])
    grid_axes = [Axis(k, "grid", k) for k in spec.grid]
    ground_axis = [Axis("ground", "ground", "ground")] if spec.grounds else []
    seeds = spec.seed_list()
    seed_axis = [Axis("seed", "seed", "seed")] if seeds is not None else []
    rnd = spec.random
    sample_axis, draw_axes, perturb_axes = [], [], []
    draws: dict[str, list[Any]] = {}
    if rnd is not None:
        sample_axis = [Axis("sample", "sample", "")]
        for key, dist in rnd.draws.items():
            draw_axes.append(Axis(key, "draw", key))
            draws[key] = dist.sample(_key_rng(rnd.seed, key), rnd.samples)
        base_scale = (base_data.get("plant") or {}).get("scale") or {}
        for name, pert in rnd.perturb.items():
            key = f"plant.scale.{name}"
            perturb_axes.append(Axis(key, "perturb", key))
            # On top of any mismatch the base config already has, not instead of it.
            f0 = float(base_scale.get(name, 1.0)) if isinstance(base_scale, dict) else 1.0
            draws[key] = [_round(f0 * (1.0 + d)) for d in pert.deltas(_key_rng(rnd.seed, key), rnd.samples)]
    axes = grid_axes + ground_axis + seed_axis + sample_axis + draw_axes + perturb_axes
    _check_overlaps(axes, path)

    levels: list[list[tuple[dict, list]]] = []
    for key, values in spec.grid.items():
        levels.append([({key: v}, [(key, v)]) for v in values])
    if spec.grounds:
        levels.append([({"ground": name}, [("ground", copy.deepcopy(g))]) for name, g in spec.grounds.items()])
    if seeds is not None:
        levels.append([({"seed": s}, [("seed", s)]) for s in seeds])
    if rnd is not None:
        keys = list(draws)
        levels.append([({"sample": i, **{k: draws[k][i] for k in keys}}, [(k, draws[k][i]) for k in keys])
                       for i in range(rnd.samples)])
    points = []
    for i, combo in enumerate(itertools.product(*levels)):
        values: dict[str, Any] = {}
        overrides: list[tuple[str, Any]] = []
        for vals, ovs in combo:
            values.update(vals)
            overrides.extend(ovs)
        points.append(Point(i, {a.column: values[a.column] for a in axes}, tuple(overrides)))
    return axes, points


def point_data(base_data: dict, point: Point) -> dict:
    # pickle round trip: a deep copy of plain YAML data, several times faster than deepcopy,
    # which dominated validating sweeps of 10^4 points.
    data = pickle.loads(pickle.dumps(base_data, protocol=pickle.HIGHEST_PROTOCOL))
    for key, value in point.overrides:
        apply_override(data, key.split("."), value if _plain(value) else copy.deepcopy(value))
    return data


def _describe(point: Point) -> str:
    shown = ", ".join(f"{k}={yaml_value(v)}" for k, v in point.values.items() if k != "sample")
    return f"point {point.index}" + (f" ({shown})" if shown else "")


def validate_points(base_data: dict, points: list[Point]) -> list[ExperimentConfig]:
    """Every point through the experiment schema (and the plant it implies); all problems at once."""
    configs: list[ExperimentConfig] = []
    seen: dict[Any, list[Point]] = {}
    first_line: dict[Any, str] = {}
    # Overrides are recorded as text (run dirs, docs); each distinct non-number is read back once.
    checked: set[str] = set()
    for point in points:
        try:
            cfg = validate(point_data(base_data, point))
            try:
                cfg.plant_params()
            except (ValidationError, KeyError, ValueError) as exc:
                msg = exc.errors()[0]["msg"] if isinstance(exc, ValidationError) else str(exc)
                raise ConfigError([f"plant.scale: scaled plant parameters are invalid: {msg}"]) from None
            for key, value in point.overrides:
                if _plain(value):
                    continue  # numbers round-trip by construction (yaml_value)
                text = f"{key}={yaml_value(value)}"
                if text not in checked:
                    if parse_override(text)[1] != value:
                        raise ConfigError([f"{key}: value {value!r} does not survive the YAML round trip"])
                    checked.add(text)
            configs.append(cfg)
        except ConfigError as exc:
            for line in exc.problems:
                # A misspelt axis key fails every point with each of its values: say it once.
                m = re.match(r"^(\S+) = .*: unknown key(; did you mean '[^']*'\?)?$", line)
                if m:
                    line = f"{m.group(1)}: unknown key (not in the experiment schema){m.group(2) or ''}"
                # Drawn values break one rule with a different value each: one problem, its first value shown.
                v = re.match(r"^(\S+) = .+?: (.+)$", line)
                first_line.setdefault(v.groups() if v else line, line)
                seen.setdefault(v.groups() if v else line, []).append(point)
    if seen:
        # One line (docs/limits.md), as every bad input: the first problem with its points,
        # then the keys of the others.
        (what, pts), *rest = seen.items()
        where = _describe(pts[0]) if len(pts) == 1 else f"{len(pts)} of {len(points)} points, first {_describe(pts[0])}"
        line = f"{first_line[what]}  [{where}]"
        if rest:
            keys = list(dict.fromkeys(k[0] if isinstance(k, tuple) else k.split(" ")[0].rstrip(":")
                                      for k, _ in rest))
            shown = ", ".join(keys[:MAX_PROBLEMS]) + (", ..." if len(keys) > MAX_PROBLEMS else "")
            line += f" (and {len(rest)} more distinct problem{'s' if len(rest) > 1 else ''}: {shown})"
        raise ConfigError([line])
    return configs


def fingerprint(base_data: dict, points: list[Point]) -> str:
    """Identifies what a sweep directory holds: resume refuses a different base or points."""
    blob = json.dumps({"base": base_data, "points": [p.override_strings() for p in points]},
                      sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def parse_spec(data: Any, path: Path) -> SweepSpec:
    if not isinstance(data, dict):
        raise ConfigError([f"{path}: top level must be a mapping, got {type(data).__name__}"])
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise _spec_error(path, exc, data) from None


def load_sweep(path: str | Path, overrides: list[str] | None = None) -> SweepPlan:
    """Read a sweep file, expand it and validate every point; raises ConfigError, runs nothing.

    ``overrides`` (`--set`) are appended to the file's ``set:`` list, so they hold for every
    point and are recorded in sweep.json's ``fixed_overrides``."""
    path = Path(path)
    text = read_text(path, what="sweep file")
    data = parse_yaml(text, path)
    spec = parse_spec(data, path)
    if overrides:
        spec = spec.model_copy(update={"fixed": [*spec.fixed, *overrides]})
    base_path = (path.parent / spec.base).resolve()
    try:
        base_cfg, base_data = load_experiment(base_path, spec.fixed)
    except ConfigError as exc:
        raise ConfigError([f"base {spec.base}: {line}" for line in exc.problems]) from None
    axes, points = expand(spec, base_data, path)
    configs = validate_points(base_data, points)
    missing = [m for m in spec.metrics if m not in plan_metrics(configs)]
    if missing:
        raise ConfigError([f"{path}: metrics = {missing}: only step_length experiments have these"])
    return SweepPlan(spec, path, text, base_path, base_cfg, axes, points, configs,
                     fingerprint(base_data, points))
