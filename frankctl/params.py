"""Robot parameters: the one schema of Table I and the extras the paper leaves out.

Every command (simulate, run-hardware, emulate, sysid) loads robot parameters through
:class:`RobotParams`; the compiled core sees them as a flat float64 vector whose layout is
fixed by :data:`P_NAMES` (index constants ``P_<name>``), so generated equations and numba
kernels can index it without Python objects.
"""
from __future__ import annotations

import hashlib
import json
import types
import typing
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

if TYPE_CHECKING:
    import numpy as np

# Layout of the parameter vector handed to compiled code. M_h and W_h are derived (boom on/off)
# so the equations never branch on the boom flag.
P_NAMES = (
    "L0", "m_s", "m_l", "m_e", "J_l", "k", "c_main", "k_p", "c_tension", "K_t", "N", "gamma",
    "b1", "f1", "b2", "f2", "b3", "L_B", "m_B", "u_max", "g", "d_l", "mu", "M_h", "W_h",
    "La_min", "La_max", "La_speed_max",
)
P = {name: i for i, name in enumerate(P_NAMES)}
globals().update({f"P_{name}": i for name, i in P.items()})
N_PARAMS = len(P_NAMES)

if TYPE_CHECKING:
    # The P_* slots made above, as the type checker sees them (it cannot run globals().update);
    # never defined at run time, so a mistyped name is still an ImportError there.
    def __getattr__(name: str) -> int: ...

_pos = dict(gt=0, allow_inf_nan=False)
_nonneg = dict(ge=0, allow_inf_nan=False)


# Allowed ranges (docs/limits.md): two orders of magnitude either side of Table I (or of the
# documented default) for scales, 0 .. 100x for frictions and other non-negative terms, and
# +-1 m for the signed lengths. Generous on purpose: they only keep values that no robot of
# FRANK's kind has (k = 1e300) from reaching the linear algebra, where they would crash it.
_SIGNED_M = (-1.0, 1.0)
_UNITS = {
    "L0": "m", "m_s": "kg", "m_l": "kg", "m_e": "kg", "J_l": "kg m^2", "k": "N/m", "c_main": "m",
    "k_p": "N/m", "c_tension": "m", "K_t": "N m/A", "N": "", "gamma": "N/A", "b1": "N s/m", "f1": "N",
    "b2": "N s/m", "f2": "N", "b3": "N m s/rad", "L_B": "m", "m_B": "kg", "u_max": "A", "g": "m/s^2",
    "d_l": "m", "mu": "m/s", "La_min": "m", "La_max": "m", "La_speed_max": "m/s", "ground_mu": "",
    "y_pivot": "m",
}


def _numeric(annotation: Any) -> bool:
    """int or float (or Optional of one), not bool: the fields a YAML true/false must not fill."""
    if annotation in (int, float):
        return True
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    return typing.get_origin(annotation) in (typing.Union, types.UnionType) and bool(args) and \
        all(a in (int, float) for a in args)


def no_bool_for_number(cls, value: Any, info: ValidationInfo) -> Any:
    """A ``field_validator("*", mode="before")``: pydantic takes true as 1 for an int field, so
    ``commands.hops: true`` ran one hop (issue 28); a boolean where a number is expected is an
    error instead."""
    if isinstance(value, bool) and info.field_name is not None:
        field = cls.model_fields.get(info.field_name)
        if field is not None and _numeric(field.annotation):
            raise ValueError(f"{str(value).lower()} is a boolean; a number is expected")
    return value


class RobotParams(BaseModel):
    """FRANK's physical parameters (Table I of the paper), SI units.

    Table I prints "c" twice; they are the two preloads ``c_main`` and ``c_tension``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    _no_bool = field_validator("*", mode="before")(classmethod(no_bool_for_number))

    L0: float = Field(0.543, description="natural leg length (hard stop) [m]", **_pos)
    m_s: float = Field(7.59, description="sprung (body) mass [kg]", **_pos)
    m_l: float = Field(0.548, description="unsprung (leg) mass [kg]", **_pos)
    m_e: float = Field(7.11, description="effective reflected actuator mass [kg]", **_pos)
    J_l: float = Field(0.015, description="leg inertia about its own centre of mass [kg m^2]", **_nonneg)
    k: float = Field(2389.0, description="main spring constant [N/m] (Table I 'K')", **_pos)
    c_main: float = Field(0.002, description="main spring preload [m]", allow_inf_nan=False)
    k_p: float = Field(245.18, description="tension spring constant [N/m]", **_nonneg)
    c_tension: float = Field(0.114, description="tension spring preload [m]", allow_inf_nan=False)
    K_t: float = Field(0.0369, description="motor torque constant [N m/A]", **_pos)
    N: float = Field(66.0, description="hip motor gear ratio [-]", **_pos)
    gamma: float = Field(59.1, description="SEA actuator constant [N/A]", **_pos)
    b1: float = Field(1.74, description="SEA viscous friction [N s/m]", **_nonneg)
    f1: float = Field(0.91, description="SEA Coulomb friction [N]", **_nonneg)
    b2: float = Field(1.08, description="leg viscous friction [N s/m]", **_nonneg)
    f2: float = Field(0.53, description="leg Coulomb friction [N]", **_nonneg)
    b3: float = Field(1.16, description="hip viscous friction [N m s/rad]", **_nonneg)
    L_B: float = Field(2.12, description="boom length [m]", **_pos)
    m_B: float = Field(1.15, description="boom mass [kg]", **_nonneg)
    u_max: float = Field(15.0, description="current limit, both motors [A]", **_pos)
    # Not in Table I: documented defaults (docs/model.md).
    g: float = Field(9.81, description="gravity [m/s^2]", **_pos)
    d_l: float | None = Field(None, description="leg centre of mass from the foot [m]; default L0/2", **_nonneg)
    mu: float = Field(0.01, description="Coulomb friction smoothing s(v)=(2/pi)atan(v/mu) [m/s]", **_pos)
    boom: bool = Field(True, description="boom adds m_B/3 inertia and m_B*g/2 weight at the hip")
    La_min: float = Field(-0.03, description="SEA lower travel limit [m]", allow_inf_nan=False)
    La_max: float = Field(0.12, description="SEA upper travel limit [m]", allow_inf_nan=False)
    La_speed_max: float = Field(0.5, description="SEA maximum speed used by the planners [m/s]", **_pos)
    ground_mu: float = Field(0.8, description="ground friction coefficient: the slip flag's limit, and the MuJoCo "
                             "plant's Coulomb friction", **_pos)
    y_pivot: float = Field(0.50, description="height of the boom's pitch axis above the floor [m] (hip height "
                           "y = y_pivot + L_B*sin(pitch)); used by the MuJoCo plant and the boom encoders",
                           allow_inf_nan=False)

    @field_validator(*_UNITS, mode="after")
    @classmethod
    def _in_range(cls, v: float | None, info: ValidationInfo) -> float | None:
        problem = range_problem(info.field_name, v)
        if problem:
            raise ValueError(problem)
        return v

    @model_validator(mode="after")
    def _check_geometry(self) -> "RobotParams":
        if self.d_l is not None and self.d_l > self.L0:
            raise ValueError(f"d_l={self.d_l} must lie on the leg (0 <= d_l <= L0={self.L0})")
        if self.La_min >= self.La_max:
            raise ValueError(f"La_min={self.La_min} must be below La_max={self.La_max}")
        return self

    @property
    def d_l_value(self) -> float:
        return self.L0 / 2 if self.d_l is None else self.d_l

    @property
    def M_h(self) -> float:
        """Effective mass at the hip [kg]: body plus a third of the boom."""
        return self.m_s + (self.m_B / 3 if self.boom else 0.0)

    @property
    def W_h(self) -> float:
        """Effective weight at the hip [N]: body plus half the boom's weight."""
        return (self.m_s + (self.m_B / 2 if self.boom else 0.0)) * self.g

    def to_array(self) -> np.ndarray:
        """The flat parameter vector of compiled code, laid out as :data:`P_NAMES`."""
        values = self.model_dump()
        values.update(d_l=self.d_l_value, M_h=self.M_h, W_h=self.W_h)
        import numpy as np  # here, not at the top: `frankctl config *` reads params without numpy

        return np.array([float(values[n]) for n in P_NAMES], dtype=np.float64)

    def scaled(self, factors: dict[str, float]) -> "RobotParams":
        """A copy with named parameters multiplied by factors (plant mismatch)."""
        data = self.model_dump()
        data["d_l"] = self.d_l_value
        for name, f in factors.items():
            if isinstance(data.get(name), bool) or not isinstance(data.get(name), (int, float)):
                raise KeyError(f"{name} is not a numeric robot parameter")
            data[name] = data[name] * f
        return RobotParams.model_validate(data)

    def params_hash(self) -> str:
        """Short stable hash of the parameter values, to tell one robot's logs from another's."""
        blob = json.dumps(self.model_dump(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:12]


def _bounds() -> dict[str, tuple[float, float]]:
    out = {}
    for name, f in RobotParams.model_fields.items():
        if name not in _UNITS:
            continue
        default = f.default if f.default is not None else RobotParams.model_fields["L0"].default / 2
        lower = next((m for m in f.metadata if hasattr(m, "gt") or hasattr(m, "ge")), None)
        if name in ("c_main", "c_tension", "La_min", "La_max", "y_pivot"):
            out[name] = _SIGNED_M
        elif lower is not None and getattr(lower, "gt", None) is not None:
            out[name] = (default / 100, default * 100)
        else:
            out[name] = (0.0, default * 100)
    out["mu"] = (1e-4, 1.0)
    return {n: (float(f"{lo:.6g}"), float(f"{hi:.6g}")) for n, (lo, hi) in out.items()}


PARAM_BOUNDS: dict[str, tuple[float, float]] = {}  # filled below, once the model exists


def range_problem(name: str, value: Any) -> str | None:
    """Why ``value`` is outside robot parameter ``name``'s allowed range, or None."""
    if value is None or name not in PARAM_BOUNDS or isinstance(value, bool):
        return None
    lo, hi = PARAM_BOUNDS[name]
    if not (lo <= float(value) <= hi):
        unit = f" {_UNITS[name]}" if _UNITS.get(name) else ""
        return (f"outside the allowed range [{lo:g}, {hi:g}]{unit} (two orders of magnitude around "
                "Table I; docs/limits.md)")
    return None


PARAM_BOUNDS.update(_bounds())


def load_params(path: str | Path) -> RobotParams:
    """Load a robot parameter YAML file (validated; unknown keys rejected)."""
    from frankctl.userfiles import read_yaml_mapping

    data: Any = read_yaml_mapping(path, what="robot parameter file")
    return RobotParams.model_validate(data)
