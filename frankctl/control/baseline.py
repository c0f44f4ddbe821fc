"""The paper's Fig. 2 baseline: a fixed SEA thrust profile, its amplitude set step to step.

In stance the SEA is servoed to its flight set-point (with the spring force at the measured leg
length as feed-forward) and a constant thrust current is added while the leg extends (L' > 0).
The thrust amplitude for each stance comes from the commanded apex and a PI correction on the
previous apex errors, or (law ``pid``) from a PID on the step-to-step apex error alone
(frankctl.experiments.planners.BaselineTuner). No model of the stance is
used: this is what PFL is compared against.
"""
from numba import njit

from frankctl.layout import CG_LA_FLIGHT, CG_SEA_KD, CG_SEA_KP, CG_UMAX
from frankctl.control.servos import clip, sea_spring_ff
from frankctl.params import P_L0


@njit(cache=True)
def baseline_current(L, La, Ld, Lad, thrust_A, cg, p):
    """u_leg [A] in stance: hold the SEA, plus thrust_A while the leg extends."""
    La_f = cg[CG_LA_FLIGHT]
    ff = sea_spring_ff(La_f - L + p[P_L0], La_f, p)
    u = ff + cg[CG_SEA_KP] * (La_f - La) - cg[CG_SEA_KD] * Lad
    if Ld > 0.0:
        u += thrust_A
    return clip(u, cg[CG_UMAX])
