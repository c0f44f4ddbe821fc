"""`frankctl emulate --fault`: the faults an emulated device injects, parsed and checked.

Faults (``--fault``, repeatable; times are seconds of run time, i.e. since the robot was
released): ``drop:P`` / ``corrupt:P`` / ``garbage:P`` share of device->host frames lost /
with one byte changed / preceded by random bytes; ``forge:P`` share with one payload byte
changed under a recomputed, valid CRC (what CRC-16 lets through once in 65536 random
corruptions: only the host's plausibility checks stand between it and the controller); ``drop-rx:P`` / ``corrupt-rx:P`` the same for
what the host sends; ``delay:MS`` every outgoing frame late by MS ms; ``stall:T,DUR`` the
firmware stops communicating for DUR s (its safety tick, the watchdog, keeps running);
``disconnect:T`` the cable is pulled (the link closes for good, the device keeps running);
``reset:T`` the device reboots.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .device import FaultConfig

class FaultSpecError(ValueError):
    pass


# The host gives up on a device silent for link.no_answer_s (0.25 s by default): a frame delayed
# past a second tests nothing a shorter one does not.
MAX_FAULT_DELAY_MS = 1000.0


@dataclass
class EmulatorFaults:
    """Parsed ``--fault`` options: per-frame rates for the device, scheduled events for us."""

    rates: FaultConfig = field(default_factory=FaultConfig)
    stall: list[tuple[float, float]] = field(default_factory=list)  # (run time s, duration s)
    disconnect_at: float | None = None
    reset_at: list[float] = field(default_factory=list)

    @classmethod
    def parse(cls, specs: list[str] | tuple[str, ...], seed: int = 0) -> "EmulatorFaults":
        out = cls(rates=FaultConfig(seed=seed))
        rate_fields = {"drop": "drop_tx", "corrupt": "corrupt_tx", "forge": "forge_tx", "garbage": "garbage_tx",
                       "drop-rx": "drop_rx", "corrupt-rx": "corrupt_rx"}
        for spec in specs:
            kind, _, arg = spec.partition(":")
            kind = kind.strip().lower()
            try:
                vals = [float(v) for v in arg.split(",")] if arg.strip() else []
            except ValueError:
                raise FaultSpecError(f"--fault {spec!r}: arguments must be numbers") from None
            if any(not math.isfinite(v) or v < 0 for v in vals):
                raise FaultSpecError(f"--fault {spec!r}: arguments must be finite and >= 0")

            def need(n: int) -> None:
                if len(vals) != n:
                    raise FaultSpecError(f"--fault {spec!r}: '{kind}' takes {n} argument(s)")

            if kind in rate_fields:
                need(1)
                if vals[0] > 1:
                    raise FaultSpecError(f"--fault {spec!r}: a rate is a share in [0, 1]")
                setattr(out.rates, rate_fields[kind], vals[0])
            elif kind == "delay":
                need(1)
                if vals[0] > MAX_FAULT_DELAY_MS:
                    raise FaultSpecError(f"--fault {spec!r}: a delay is at most {MAX_FAULT_DELAY_MS:g} ms (the "
                                         "host gives up on a device silent for link.no_answer_s, 0.25 s by default)")
                out.rates.delay_tx_us = int(round(vals[0] * 1000))
            elif kind == "stall":
                need(2)
                out.stall.append((vals[0], vals[1]))
            elif kind == "disconnect":
                need(1)
                out.disconnect_at = vals[0]
            elif kind == "reset":
                need(1)
                out.reset_at.append(vals[0])
            else:
                raise FaultSpecError(
                    f"--fault {spec!r}: unknown fault '{kind}' (drop, corrupt, forge, garbage, drop-rx, corrupt-rx, "
                    "delay, stall, disconnect, reset)")
        return out
