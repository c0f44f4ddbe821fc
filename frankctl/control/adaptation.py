"""Learning the model error hop by hop (pure; docs/robustness.md).

A planner that uses a model a few percent off the robot lands every hop a few percent off its
target, and mostly by the same amount: the error is a bias of the hop map, smooth in the target.
Each channel here (apex height, apex speed, step length) keeps a correction so that the planner
aims at a target the hop map sends to the command. Two ways to learn it:

- ``IntegralChannel``: target = command + c, c += gain * (command - achieved) each hop. Removes
  a constant bias; a bias that changes with the command is followed one hop late.
- ``RLSChannel``: achieved = a + b * target, fitted by recursive least squares with forgetting
  over the hops; target = (command - a) / b. Follows a bias proportional to the command too,
  at the price of two parameters to excite (the commands must vary, which apex runs do).

Every channel clips its correction to ``max_correction`` (a wrong map must not throw the robot):
a correction at the clip is logged like any other and shows in steps.csv.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class IntegralChannel:
    gain: float
    max_correction: float          # [unit of the channel]
    correction: float = 0.0

    def target(self, command: float) -> float:
        return command + self.correction

    def record(self, command: float, achieved: float, target: float) -> None:
        if math.isfinite(command) and math.isfinite(achieved):
            c = self.correction + self.gain * (command - achieved)
            self.correction = min(max(c, -self.max_correction), self.max_correction)


# in units of the noise variance of one hop (about (1 mm)^2): a prior std of 0.1 on a and b
P_PRIOR = np.diag([1e4, 1e4])
P_PRIOR_TRACE = float(np.trace(P_PRIOR))


@dataclass
class RLSChannel:
    """achieved ~ a + b*target around the first target seen (for conditioning)."""

    forgetting: float
    max_correction: float
    theta: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0]))   # (a, b)
    P: np.ndarray = field(default_factory=lambda: P_PRIOR.copy())
    origin: float = math.nan

    def target(self, command: float) -> float:
        if not math.isfinite(command):
            return command
        if not math.isfinite(self.origin):
            self.origin = command
        a, b = self.theta
        b = max(b, 0.5)  # the hop map increases with its target; a fit that says otherwise is noise
        t = self.origin + (command - self.origin - a) / b
        return min(max(t, command - self.max_correction), command + self.max_correction)

    def record(self, command: float, achieved: float, target: float) -> None:
        if not (math.isfinite(achieved) and math.isfinite(target)):
            return
        if not math.isfinite(self.origin):
            self.origin = target
        # the 2x2 update written out on floats: numpy's small-array calls cost ~25 us a hop
        x = target - self.origin          # phi = (1, x)
        y = achieved - self.origin
        lam = self.forgetting
        (p00, p01), (p10, p11) = self.P.tolist()
        a, b = self.theta.tolist()
        Pphi0, Pphi1 = p00 + p01 * x, p10 + p11 * x
        den = lam + (Pphi0 + x * Pphi1)
        k0, k1 = Pphi0 / den, Pphi1 / den
        e = y - (a + x * b)
        self.theta = np.array([a + k0 * e, b + k1 * e])
        P = [(p00 - k0 * Pphi0) / lam, (p01 - k0 * Pphi1) / lam, (p10 - k1 * Pphi0) / lam, (p11 - k1 * Pphi1) / lam]
        # Forgetting inflates P along directions the commands do not excite (a constant command
        # leaves b unobserved); capped at the prior, a later change of command cannot kick the fit.
        trace = P[0] + P[3]
        if trace > P_PRIOR_TRACE:
            P = [v * (P_PRIOR_TRACE / trace) for v in P]
        self.P = np.array(P).reshape(2, 2)


# RLSChannel's prior with c's the same (a prior std of 0.1 m per m/s; the MuJoCo plant's c is
# about -1 mm per m/s): a tighter one (1e3, 1e2) learnt it too slowly there (apex error 0.115 %,
# 0.119 % against 0.093 %, docs/mujoco.md)
P_PRIOR3 = np.diag([1e4, 1e4, 1e4])
P_PRIOR3_TRACE = float(np.trace(P_PRIOR3))


@dataclass
class RLSTouchdownChannel:
    """achieved ~ a + b*target + c*z, z the leg's speed at the touch-down the plan is made at [m/s]
    (adaptation.touchdown_speed; frankctl's). Both around their first values, for conditioning.

    On a compliant ground the touch-down transient is not in the model, and what it costs a hop
    grows with the landing: on the MuJoCo plant the apex miss h_apex - h_plan (apex_height.yaml,
    hops 3+ of 32) correlates -0.76 with the leg's touch-down speed, and a fit on it and the target
    leaves 0.085 mm of its 0.18 mm scatter (docs/mujoco.md). The step length's miss does the same
    (step_length.yaml: the step's shortfall against its plan correlates 0.93 with the foot's sink in
    the stance that made it, a measure of that landing). A plan made at the touch-down knows z,
    so its target answers its own landing; one made in flight (the touch-down angle) uses the last.
    """
    forgetting: float
    max_correction: float
    theta: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))   # (a, b, c)
    P: np.ndarray = field(default_factory=lambda: P_PRIOR3.copy())
    origin: float = math.nan
    z_origin: float = math.nan
    z_last: float = math.nan

    def _z(self, z: float) -> float:
        if math.isfinite(z):
            self.z_last = z
            if not math.isfinite(self.z_origin):
                self.z_origin = z
        elif math.isfinite(self.z_last):
            z = self.z_last
        return z - self.z_origin if math.isfinite(z) and math.isfinite(self.z_origin) else 0.0

    def target(self, command: float, z: float = math.nan) -> float:
        if not math.isfinite(command):
            return command
        if not math.isfinite(self.origin):
            self.origin = command
        a, b, c = self.theta
        b = max(b, 0.5)  # as RLSChannel: the hop map increases with its target
        t = self.origin + (command - self.origin - a - c * self._z(z)) / b
        return min(max(t, command - self.max_correction), command + self.max_correction)

    def record(self, command: float, achieved: float, target: float, z: float = math.nan) -> None:
        if not (math.isfinite(achieved) and math.isfinite(target)):
            return
        if not math.isfinite(self.origin):
            self.origin = target
        phi = np.array([1.0, target - self.origin, self._z(z)])
        lam = self.forgetting
        Pphi = self.P @ phi
        k = Pphi / (lam + phi @ Pphi)
        self.theta = self.theta + k * (achieved - self.origin - phi @ self.theta)
        P = (self.P - np.outer(k, Pphi)) / lam
        trace = float(np.trace(P))  # capped at the prior's, as RLSChannel's
        if trace > P_PRIOR3_TRACE:
            P *= P_PRIOR3_TRACE / trace
        self.P = P


class Adaptation:
    """The corrections of one run, one channel per adapted quantity (names as in steps.csv)."""

    def __init__(self, kind: str, gain: float, forgetting: float, max_correction: dict[str, float],
                 touchdown_speed: tuple[str, ...] = ()):
        """``touchdown_speed``: the rls channels that also fit the touch-down's leg speed."""
        self.kind = kind
        self.channels: dict[str, IntegralChannel | RLSChannel | RLSTouchdownChannel] = {}
        for name, cmax in max_correction.items():
            if kind == "integral":
                self.channels[name] = IntegralChannel(gain, cmax)
            elif kind == "rls" and name in touchdown_speed:
                self.channels[name] = RLSTouchdownChannel(forgetting, cmax)
            elif kind == "rls":
                self.channels[name] = RLSChannel(forgetting, cmax)

    def target(self, name: str, command: float, z: float = math.nan) -> float:
        """The planner's target for ``command`` on channel ``name`` (the command if not adapted);
        ``z`` the touch-down's leg speed [m/s] where the channel fits it (NaN: not known yet)."""
        ch = self.channels.get(name)
        if isinstance(ch, RLSTouchdownChannel):
            return ch.target(command, z)
        return ch.target(command) if ch else command

    def record(self, name: str, command: float, achieved: float, target: float, z: float = math.nan) -> None:
        ch = self.channels.get(name)
        if isinstance(ch, RLSTouchdownChannel):
            ch.record(command, achieved, target, z)
        elif ch:
            ch.record(command, achieved, target)
