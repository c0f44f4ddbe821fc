"""PFL gains from pole placement (paper, Section III)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PFLGains:
    """Gains of v_L = Kp*e + Kd*e' + Kdd*e'' + Kddd*e''' (e = L_ref - L)."""

    Kp: float
    Kd: float
    Kdd: float
    Kddd: float


def pfl_gains(omega_n: float, zeta: float, p3: float, p4: float) -> PFLGains:
    """Gains placing the error poles at a pair (omega_n [rad/s], zeta) and two reals -p3, -p4 [1/s].

    These are the paper's formulas: the coefficients of (s^2 + 2 zeta omega_n s + omega_n^2)(s + p3)(s + p4).
    """
    w2 = omega_n * omega_n
    return PFLGains(
        Kp=p3 * p4 * w2,
        Kd=(p3 + p4) * w2 + 2 * p3 * p4 * zeta * omega_n,
        Kdd=w2 + 2 * zeta * (p3 + p4) * omega_n + p3 * p4,
        Kddd=p3 + p4 + 2 * zeta * omega_n,
    )
