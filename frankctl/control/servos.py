"""Flight-phase servos: hip to the commanded touch-down angle, SEA back to its flight set-point."""

from numba import njit

from frankctl.layout import CG_HIP_KD, CG_HIP_KP, CG_SEA_KD, CG_SEA_KP, CG_UMAX
from frankctl.params import P_c_main, P_c_tension, P_gamma, P_k, P_k_p


@njit(cache=True, inline="always")  # hot and small: no call overhead
def clip(u, u_max):
    if u != u:  # NaN never reaches a motor
        return 0.0
    return min(max(u, -u_max), u_max)


@njit(cache=True, inline="always")  # hot and small: no call overhead
def sea_spring_ff(x_main, La, p):
    """Current [A] whose motor torque holds the SEA's two springs: the main one stretched by
    x_main + c_main [m] (x_main = La in flight, La - L + L0 in stance), the tension one by
    La + c_tension [m]. The flight servos and the Fig. 2 baseline's stance hold share it."""
    return (p[P_k] * (x_main + p[P_c_main]) + p[P_k_p] * (La + p[P_c_tension])) / p[P_gamma]


@njit(cache=True, inline="always")  # hot and small: no call overhead
def flight_currents(th, thd, La, Lad, theta_td, La_flight, cg, p):
    """(u_leg, u_hip) [A] in flight: PD servos, the SEA with a static spring-force feed-forward."""
    u_max = cg[CG_UMAX]
    u_hip = clip(cg[CG_HIP_KP] * (theta_td - th) - cg[CG_HIP_KD] * thd, u_max)
    ff = sea_spring_ff(La_flight, La_flight, p)
    u_leg = clip(ff + cg[CG_SEA_KP] * (La_flight - La) - cg[CG_SEA_KD] * Lad, u_max)
    return u_leg, u_hip
