"""Flight prediction for the planners: the controller's model under its own flight servos."""
import math

import numpy as np
from numba import njit

from frankctl.control.servos import flight_currents
from frankctl.model.hybrid import FLIGHT
from frankctl.model.integrate import GUARD_APEX, GUARD_CONTACT, locate_event, rk4_flight, rk4_step
from frankctl.params import P_L0

STOP_APEX, STOP_TOUCHDOWN = 0, 1


@njit(cache=True)
def predict_flight(Xf0, theta_td, La_flight, ground_y, stop, h, t_max, cg, p):
    """Integrate flight from Xf0 until apex (ydot = 0) or touch-down; (Xf_event, t_event, ok).

    The servo currents are held over each step of h seconds, like the controller's own hold but
    coarser: at h = 2.5 ms against the controller's 1 ms the predicted apex moves by about
    0.4 um (0.0005 % of the apex clearance), for 2.5 times fewer steps.
    """
    # the state on scalars (numba keeps them in registers; array views cost a reference-count
    # update each): the same steps, the same numbers as on arrays, an array only at the event
    x0, x1, x2, x3, x4, x5, x6, x7 = Xf0[0], Xf0[1], Xf0[2], Xf0[3], Xf0[4], Xf0[5], Xf0[6], Xf0[7]
    apex = stop == STOP_APEX
    which = GUARD_APEX if apex else GUARD_CONTACT
    L0 = p[P_L0]
    t = 0.0
    while t < t_max:
        u_leg, u_hip = flight_currents(x2, x6, x3, x7, theta_td, La_flight, cg, p)
        n0, n1, n2, n3, n4, n5, n6, n7 = rk4_flight(x0, x1, x2, x3, x4, x5, x6, x7, u_leg, u_hip, h, p)
        # guard(FLIGHT, ., which, ground_y, p) written out
        if apex:
            g0, g1 = x5, n5
        else:
            g0 = x1 - L0 * math.cos(x2) - ground_y
            g1 = n1 - L0 * math.cos(n2) - ground_y
        if g0 > 0.0 and g1 <= 0.0 and (apex or n5 < 0.0):
            X = np.array([x0, x1, x2, x3, x4, x5, x6, x7])
            m = locate_event(FLIGHT, X, u_leg, u_hip, h, g0, g1, which, ground_y, p)
            return rk4_step(FLIGHT, X, u_leg, u_hip, m, p), t + m, True
        x0, x1, x2, x3, x4, x5, x6, x7 = n0, n1, n2, n3, n4, n5, n6, n7
        t += h
    return np.array([x0, x1, x2, x3, x4, x5, x6, x7]), t, False
