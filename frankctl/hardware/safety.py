"""The host's safety policy for run-hardware: bounds on the measured state and deadline misses,
checked on the host whatever the device says (docs/hardware.md, "Safety"). Pure: it decides,
the loop (frankctl.experiments.hardware) disarms."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .protocol import Fault, fault_names

if TYPE_CHECKING:
    from frankctl.params import RobotParams

    from .link import TelemetrySample


@dataclass(frozen=True)
class SafetyLimits:
    """Bounds the host enforces on the measured state, whatever the device reports."""

    L_min_m: float
    L_max_m: float
    La_min_m: float
    La_max_m: float
    theta_max_rad: float           # |theta| bound
    max_missed_deadlines: int = 10  # consecutive control ticks without a timely command

    @classmethod
    def from_params(cls, p: "RobotParams", *, L_min_frac: float = 0.55, L_margin_m: float = 0.01,
                    La_margin_m: float = 0.005, theta_max_rad: float = 0.7,
                    max_missed_deadlines: int = 10) -> "SafetyLimits":
        """Limits from :class:`frankctl.params.RobotParams`: the leg cannot extend past its
        hard stop L0 (plus encoder/structure slack) and is not meant to compress below
        ``L_min_frac * L0``; the SEA stays within its travel plus a margin."""
        return cls(L_min_frac * p.L0, p.L0 + L_margin_m, p.La_min - La_margin_m, p.La_max + La_margin_m,
                   theta_max_rad, max_missed_deadlines)


@dataclass(frozen=True)
class SafetyTrip:
    kind: str     # leg_length | sea | angle | missed_deadlines | device_fault | device_reset | device_disarmed
    message: str


@dataclass
class SafetyMonitor:
    """Pure checker for the run-hardware loop; the first trip is kept in :attr:`trip`."""

    limits: SafetyLimits
    missed_in_row: int = 0
    missed_total: int = 0
    trip: SafetyTrip | None = field(default=None)

    def _trip(self, kind: str, message: str) -> SafetyTrip:
        t = SafetyTrip(kind, message)
        if self.trip is None:
            self.trip = t
        return t

    def check_state(self, L: float, La: float, theta: float) -> SafetyTrip | None:
        lim = self.limits
        if not (math.isfinite(L) and lim.L_min_m <= L <= lim.L_max_m):
            return self._trip("leg_length", f"leg length L={L:.4f} m outside [{lim.L_min_m:.4f}, {lim.L_max_m:.4f}] m")
        if not (math.isfinite(La) and lim.La_min_m <= La <= lim.La_max_m):
            return self._trip("sea", f"SEA position La={La:.4f} m outside [{lim.La_min_m:.4f}, {lim.La_max_m:.4f}] m")
        if not (math.isfinite(theta) and abs(theta) <= lim.theta_max_rad):
            return self._trip("angle", f"hip angle theta={theta:.4f} rad beyond +-{lim.theta_max_rad:.4f} rad")
        return None

    def check_device(self, faults: int, armed: bool, expect_armed: bool) -> SafetyTrip | None:
        """Use once the run has started: before CLEAR_FAULT a fresh device still reports RESET."""
        if faults & Fault.RESET:
            return self._trip("device_reset", "device reset (RESET fault reported)")
        if faults:
            return self._trip("device_fault", f"device fault {'|'.join(fault_names(faults))}")
        if expect_armed and not armed:
            return self._trip("device_disarmed", "device disarmed itself")
        return None

    def check_telemetry(self, sample: TelemetrySample, expect_armed: bool) -> SafetyTrip | None:
        """Device faults and arm state first (they explain out-of-bounds readings), then bounds."""
        return (self.check_device(sample.faults, sample.armed, expect_armed)
                or self.check_state(sample.si.L, sample.si.La, sample.si.theta))

    def record_deadline(self, missed: bool) -> SafetyTrip | None:
        """``missed``: a tick the device ran on a stale setpoint. With a command horizon the
        caller passes only misses past the horizon's end (docs/protocol.md §11)."""
        if not missed:
            self.missed_in_row = 0
            return None
        self.missed_in_row += 1
        self.missed_total += 1
        if self.missed_in_row >= self.limits.max_missed_deadlines:
            return self._trip("missed_deadlines",
                              f"{self.missed_in_row} consecutive missed deadlines (limit {self.limits.max_missed_deadlines})")
        return None
