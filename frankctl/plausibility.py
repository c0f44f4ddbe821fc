"""Values a config accepts but the physics hardly allows: warnings, not errors, naming the likely
unit mistake (issue 26 item 3).

Validation (frankctl/config/schema.py) refuses what cannot run; these rules catch what runs and is
probably not what was meant, such as angle noise typed in degrees into a radians key (the run
goes ahead with an apex error of several percent and says nothing). A value can be deliberate
(a robustness study), so the run is not stopped: the warning says what was read and what the
other unit would mean. One table, :data:`RULES`; tests/test_plausibility.py checks each rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fnmatch import fnmatchcase
from typing import Any, Callable, Iterator

# Above these an encoder's noise or quantisation is implausible: FRANK's encoders resolve about
# 1e-4 rad and 1e-5 m (configs/frank.yaml); 0.01 rad is 0.57 deg of noise, 0.01 m a centimetre.
MAX_ANGLE_NOISE_RAD = 0.01
MAX_LENGTH_NOISE_M = 0.01
# A degrees key whose magnitude is below this (and not zero) reads as radians: 0.2 rad is 11.5
# deg, and the angles these keys hold (a touch-down angle of -4.2 deg, limits of 25 and 45 deg)
# are several degrees, which in radians are below 0.2.
MIN_DEG_MAGNITUDE = 0.2
# An angle *limit* in degrees (touch-down range, fall angle) is tens of degrees; below pi/2 in
# magnitude it reads as radians (0.785 for 45 deg), which the rule above would not catch.
MIN_DEG_LIMIT_MAGNITUDE = math.pi / 2


@dataclass(frozen=True)
class Rule:
    """Keys matching ``pattern`` (fnmatch over dotted keys) whose value makes ``implausible``
    true get ``advice(value)`` as a warning."""

    pattern: str
    implausible: Callable[[float], bool]
    advice: Callable[[float], str]


def _angle_noise(v: float) -> str:
    return (f"{v:g} rad is {math.degrees(v):.3g} deg, far above an encoder's (< {MAX_ANGLE_NOISE_RAD:g} rad); "
            f"degrees meant? {v:g} deg is {math.radians(v):.3g} rad")


def _length_noise(v: float) -> str:
    return (f"{v:g} m is {1e3 * v:.3g} mm, far above an encoder's (< {MAX_LENGTH_NOISE_M:g} m); "
            f"millimetres meant? {v:g} mm is {v / 1e3:.3g} m")


def _small_degrees(v: float) -> str:
    return (f"{v:g} deg is a very small angle; radians typed into a degrees key? "
            f"{v:g} rad is {math.degrees(v):.3g} deg")


RULES: tuple[Rule, ...] = (
    Rule("sensors.theta.noise_std", lambda v: v > MAX_ANGLE_NOISE_RAD, _angle_noise),
    Rule("sensors.theta.resolution", lambda v: v > MAX_ANGLE_NOISE_RAD, _angle_noise),
    Rule("estimator.meas_std.theta", lambda v: v > MAX_ANGLE_NOISE_RAD, _angle_noise),
    *(Rule(f"{section}.{ch}{leaf}", lambda v: v > MAX_LENGTH_NOISE_M, _length_noise)
      for section, leaves in (("sensors", (".noise_std", ".resolution")), ("estimator.meas_std", ("",)))
      for ch in ("L", "La", "x", "y") for leaf in leaves),
    # first matching rule wins: the limits before every other degrees key
    *(Rule(k, lambda v: v != 0 and abs(v) < MIN_DEG_LIMIT_MAGNITUDE, _small_degrees)
      for k in ("touchdown.theta_min_deg", "touchdown.theta_max_deg", "sim.theta_max_deg")),
    Rule("*_deg", lambda v: v != 0 and abs(v) < MIN_DEG_MAGNITUDE, _small_degrees),
)


def _leaves(obj: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, f"{prefix}{k}.")
    else:
        yield prefix[:-1], obj


def plausibility_warnings(cfg) -> list[str]:
    """One line per implausible value of a validated config (an ExperimentConfig or its dict):
    ``KEY = VALUE: what it means and the likely mistake``."""
    data = cfg if isinstance(cfg, dict) else cfg.model_dump(mode="json")
    out = []
    for key, value in _leaves(data):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        for rule in RULES:
            if fnmatchcase(key, rule.pattern) and rule.implausible(float(value)):
                out.append(f"{key} = {value:g}: {rule.advice(float(value))}")
                break
    return out
