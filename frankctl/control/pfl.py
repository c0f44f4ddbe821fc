"""4th-order partial feedback linearization on the leg length (paper eqs. 4-5)."""
from numba import njit

from frankctl.layout import (CG_FB_RAMP, CG_FF, CG_KD, CG_KDD, CG_KDDD, CG_KP, CG_UMAX, CG_VARIANT,
                                     VARIANT_FULL, VARIANT_REDUCED_PRINTED)
from frankctl.control.servos import clip
from frankctl.model import _equations as eq


@njit(cache=True, inline="always")
def pfl_terms(th, L, La, thd, Ld, Lad, cg, p):
    """(beta, eps, Ldd, Lddd) of the chosen variant on a (estimated) stance state."""
    if int(cg[CG_VARIANT]) == VARIANT_FULL:
        return eq.pfl_full(th, L, La, thd, Ld, Lad, 0.0, p)
    if int(cg[CG_VARIANT]) == VARIANT_REDUCED_PRINTED:
        return eq.pfl_reduced_printed(L, La, Ld, Lad, p)
    return eq.pfl_reduced(L, La, Ld, Lad, p)


@njit(cache=True, inline="always")
def feedback_share(tau, cg):
    """How much of the error feedback acts tau [s] after touch-down: a smoothstep from 0 to 1
    over cg[CG_FB_RAMP] seconds (1 at once when that is 0).

    The pinned-foot model behind PFL holds once the foot has stopped; on a compliant ground the
    foot rings on the ground for the first milliseconds, and L - L_ref then carries that mode,
    which the high derivative gains turn into saturated current (measured on the MuJoCo plant:
    most saturated ticks fall in the first 20 ms of stance). The feed-forward (eps and the
    reference's 4th derivative) acts in full from the start; only the correction waits.
    """
    T = cg[CG_FB_RAMP]
    if T <= 0.0 or tau >= T:
        return 1.0
    if tau <= 0.0:
        return 0.0
    s = tau / T
    return s * s * (3.0 - 2.0 * s)


@njit(cache=True, inline="always")
def pfl_current(th, L, La, thd, Ld, Lad, r0, r1, r2, r3, r4, cg, p, fb=1.0):
    """u_leg = (v_L - eps)/beta, saturated at u_max. Returns (u_leg, Ldd, Lddd, saturated).

    v_L adds the reference's 4th derivative to the paper's error feedback (5) so that a
    non-polynomial reference is tracked without a steady error; cg[CG_FF] = 0 gives (5) alone.
    ``fb`` scales the error feedback (:func:`feedback_share`).
    """
    beta, eps, Ldd, Lddd = pfl_terms(th, L, La, thd, Ld, Lad, cg, p)
    v = (cg[CG_FF] * r4 + fb * (cg[CG_KP] * (r0 - L) + cg[CG_KD] * (r1 - Ld)
                                + cg[CG_KDD] * (r2 - Ldd) + cg[CG_KDDD] * (r3 - Lddd)))
    u = (v - eps) / beta
    u_max = cg[CG_UMAX]
    sat = 1.0 if abs(u) >= u_max else 0.0
    return clip(u, u_max), Ldd, Lddd, sat
