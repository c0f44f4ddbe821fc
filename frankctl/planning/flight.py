"""Flight prediction for the planners: the controller's model under its own flight servos."""
import math

import numpy as np
from numba import njit

from frankctl.control.servos import flight_currents
from frankctl.estimation import rk4_step
from frankctl.model.hybrid import FLIGHT, td_guard

STOP_APEX, STOP_TOUCHDOWN = 0, 1


@njit(cache=True)
def predict_flight(Xf0, theta_td, La_flight, ground_y, stop, h, t_max, cg, p):
    """Integrate flight from Xf0 until apex (ydot = 0) or touch-down; (Xf_event, t_event, ok).

    The servo currents are held over each step of h seconds, like the controller's own hold but
    coarser: at h = 2.5 ms against the controller's 1 ms the predicted apex moves by about
    0.4 um (0.0005 % of the apex clearance), for 2.5 times fewer steps.
    """
    X = Xf0.copy()
    t = 0.0
    while t < t_max:
        u_leg, u_hip = flight_currents(X[2], X[6], X[3], X[7], theta_td, La_flight, cg, p)
        Xn = rk4_step(FLIGHT, X, u_leg, u_hip, h, p)
        if stop == STOP_APEX:
            g0, g1 = X[5], Xn[5]
            crossed = g0 > 0.0 and g1 <= 0.0
        else:
            g0, g1 = td_guard(X, ground_y, p), td_guard(Xn, ground_y, p)
            crossed = g0 > 0.0 and g1 <= 0.0 and Xn[5] < 0.0
        if crossed:
            # secant on the step length, re-integrating from the step start
            a, b, ga, gb = 0.0, h, g0, g1
            Xe = Xn
            for _ in range(30):
                m = a - ga * (b - a) / (gb - ga)
                if not (a < m < b):
                    m = 0.5 * (a + b)
                Xe = rk4_step(FLIGHT, X, u_leg, u_hip, m, p)
                gm = Xe[5] if stop == STOP_APEX else td_guard(Xe, ground_y, p)
                if abs(gm) < 1e-13 or b - a < 1e-12:
                    break
                if gm > 0.0:
                    a, ga = m, gm
                else:
                    b, gb = m, gm
            return Xe, t + m, True
        X = Xn
        t += h
    return X, t, False
