"""Bounds, with their reasons, on the numbers of a run config that reach the controller, the
currents or the device (docs/limits.md, "Numbers that reach the currents").

A schema range says what a key can hold; these say what a controller running at ``rate_hz`` on
the robot of ``robot:`` can be asked to do. Each bound is one row of :data:`BOUNDS` (the table
docs/limits.md prints and tests/test_limits.py walks) and is checked once, after the whole config
is parsed, because several depend on other keys (the poles on ``controller.rate_hz``, the SEA set
point on the robot's travel). Plausible-but-odd values get warnings instead
(:mod:`frankctl.plausibility`); these are errors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

# A discrete controller's closed loop should stay below a tenth of its sampling rate (in rad/s),
# the usual rule for a loop whose plant is integrated between ticks: faster poles turn the 1 ms
# tick into the dominant dynamics, and PFL's gains into currents at the limit every tick.
POLE_SHARE_OF_SAMPLING = 0.1
MIN_RATE_HZ = 200.0         # a stance (~0.1 s) must span at least ~20 controller ticks
MAX_TD_ANGLE_DEG = 60.0     # beyond it the leg lands nearly flat: outside the stance model's range
MAX_NOISE = 1.0             # m or rad: a hundred times the plausibility warning, the robot's own size
MAX_BLEND_S = 0.2           # longer than a stance: the blend would never finish
MAX_RAIBERT_K = 5.0         # rad per m/s: 5 x 0.42 m/s already exceeds the angle limit
# A servo gain that reaches the current limit on an error of 10 um / 10 urad (below the encoders'
# resolution) is a bang-bang switch on encoder noise, not a servo.
SERVO_ERR_M = 1e-5
SERVO_ERR_RAD = 1e-5


def _rate(cfg: Any) -> float:
    return float(cfg.controller.rate_hz)


def _pole_limit(cfg: Any) -> float:
    return POLE_SHARE_OF_SAMPLING * 2 * math.pi * _rate(cfg)


def fastest_pair_pole(omega_n: float, zeta: float) -> float:
    """Magnitude of the faster pole of s^2 + 2 zeta omega_n s + omega_n^2 [1/s]."""
    if zeta <= 1.0:
        return omega_n
    return omega_n * (zeta + math.sqrt(zeta * zeta - 1.0))


@dataclass(frozen=True)
class Bound:
    """``key`` (dotted) within [lo(cfg), hi(cfg)]; ``value`` computes the checked figure when it
    is not the key's own value (a pole pair's faster pole). ``why`` is the message's reason."""

    key: str
    lo: Callable[[Any], float] | None
    hi: Callable[[Any], float] | None
    unit: str
    why: str
    doc: str = ""            # the bound as docs/limits.md prints it
    value: Callable[[Any], float] | None = None
    absolute: bool = False   # bound |value|
    shown: Callable[[Any], tuple[str, Any]] | None = None  # (key, value) the message names, if not key's own


def _get(cfg: Any, key: str) -> Any:
    obj = cfg
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def _const(v: float) -> Callable[[Any], float]:
    return lambda cfg: v


_POLE_WHY = (f"closed-loop poles at most {POLE_SHARE_OF_SAMPLING:g} x 2 pi x controller.rate_hz "
             "(a tenth of the sampling rate), or the tick becomes the loop's dynamics")

BOUNDS: tuple[Bound, ...] = (
    Bound("controller.rate_hz", _const(MIN_RATE_HZ), None, "Hz",
          "a stance (about 0.1 s) must span 20 controller ticks or more", doc=">= 200 Hz"),
    Bound("controller.poles.omega_n", None, _pole_limit, "1/s", _POLE_WHY,
          doc="the pair's faster pole, omega_n (zeta <= 1) or omega_n (zeta + sqrt(zeta^2 - 1)), <= 0.1 x 2 pi x "
              "rate_hz (628 1/s at 1 kHz)",
          value=lambda c: fastest_pair_pole(c.controller.poles.omega_n, c.controller.poles.zeta),
          shown=lambda c: ("controller.poles", f"{{omega_n: {c.controller.poles.omega_n:g}, "
                                               f"zeta: {c.controller.poles.zeta:g}}}")),
    Bound("controller.poles.p3", None, _pole_limit, "1/s", _POLE_WHY, doc="<= 0.1 x 2 pi x rate_hz (628 1/s at 1 kHz)"),
    Bound("controller.poles.p4", None, _pole_limit, "1/s", _POLE_WHY, doc="<= 0.1 x 2 pi x rate_hz (628 1/s at 1 kHz)"),
    Bound("controller.t_blend_s", None, _const(MAX_BLEND_S), "s",
          f"a reference blend longer than {MAX_BLEND_S:g} s outlasts the stance it blends", doc="<= 0.2 s"),
    Bound("controller.La_flight", lambda c: c.robot.La_min, lambda c: c.robot.La_max, "m",
          "the SEA flight set point must lie within the actuator's travel [robot.La_min, robot.La_max]", doc="within [robot.La_min, robot.La_max] ([-0.03, 0.12] m on FRANK)"),
    Bound("controller.hip_kp", None, lambda c: c.robot.u_max / SERVO_ERR_RAD, "A/rad",
          f"a larger gain reaches robot.u_max on a {SERVO_ERR_RAD:g} rad error, below the encoder's resolution: a switch on encoder noise, not a servo", doc="<= robot.u_max / 1e-5 rad (1.5e6 A/rad on FRANK)"),
    Bound("controller.hip_kd", None, lambda c: c.robot.u_max / SERVO_ERR_RAD / _rate(c) * 10, "A s/rad",
          "a larger damping reaches robot.u_max on one encoder count over 10 ticks: a switch on encoder noise", doc="<= 10 ticks x hip_kp's bound (1.5e4 A s/rad at 1 kHz)"),
    Bound("controller.sea_kp", None, lambda c: c.robot.u_max / SERVO_ERR_M, "A/m",
          f"a larger gain reaches robot.u_max on a {SERVO_ERR_M:g} m error, below the encoder's resolution: a switch on encoder noise, not a servo", doc="<= robot.u_max / 1e-5 m (1.5e6 A/m on FRANK)"),
    Bound("controller.sea_kd", None, lambda c: c.robot.u_max / SERVO_ERR_M / _rate(c) * 10, "A s/m",
          "a larger damping reaches robot.u_max on one encoder count over 10 ticks: a switch on encoder noise", doc="<= 10 ticks x sea_kp's bound (1.5e4 A s/m at 1 kHz)"),
    *(Bound(f"touchdown.{key}", None, _const(MAX_TD_ANGLE_DEG), "deg",
            f"a touch-down angle beyond {MAX_TD_ANGLE_DEG:g} deg from vertical lands the leg nearly flat",
            absolute=True, doc=f"abs(value) <= {MAX_TD_ANGLE_DEG:g} deg")
      for key in ("theta0_deg", "theta_min_deg", "theta_max_deg")),
    Bound("touchdown.K", None, _const(MAX_RAIBERT_K), "rad per m/s",
          f"eq. 6's gain beyond {MAX_RAIBERT_K:g} rad per m/s turns a 0.1 m/s speed error into 30 deg",
          absolute=True, doc="abs(value) <= 5 rad per m/s"),
    *(Bound(f"sensors.{ch}.noise_std", None, _const(MAX_NOISE), "m or rad",
            f"a noise std above {MAX_NOISE:g} m (rad) is larger than the robot (L0 = 0.54 m; 1 rad = 57 deg): the channel measures nothing", doc="<= 1 m or rad")
      for ch in ("theta", "L", "La", "x", "y")),
    *(Bound(f"sensors.{ch}.resolution", None, _const(MAX_NOISE), "m or rad",
            f"a quantisation step above {MAX_NOISE:g} m (rad) is larger than the robot (L0 = 0.54 m; 1 rad = 57 deg)", doc="<= 1 m or rad")
      for ch in ("theta", "L", "La", "x", "y")),
)


def problem(cfg: Any) -> tuple[str, Any, str] | None:
    """(key, value, rule) of the first bound ``cfg`` breaks, or None."""
    for b in BOUNDS:
        raw = _get(cfg, b.key)
        if raw is None:
            continue
        v = float(b.value(cfg) if b.value is not None else raw)
        checked = abs(v) if b.absolute else v
        lo = b.lo(cfg) if b.lo is not None else -math.inf
        hi = b.hi(cfg) if b.hi is not None else math.inf
        if lo <= checked <= hi:
            continue
        unit = f" {b.unit}" if b.unit else ""
        what = "its magnitude" if b.absolute else "it"
        side = f"at most {hi:.6g}{unit}" if checked > hi else f"at least {lo:.6g}{unit}"
        if b.shown is not None:
            key, val = b.shown(cfg)
            return key, val, f"the pair's faster pole is {v:.6g}{unit}; it must be {side}: {b.why} (docs/limits.md)"
        return b.key, raw, f"{what} must be {side}: {b.why} (docs/limits.md)"
    return None


def markdown_table() -> str:
    """docs/limits.md's table of these bounds (tests/test_limits.py keeps the doc in step)."""
    rows = ["| key | bound | why |", "|---|---|---|"]
    for b in BOUNDS:
        rows.append(f"| `{b.key}` | {b.doc} | {b.why} |")
    return "\n".join(rows)
