"""Flight prediction for the planners: the controller's model under its own flight servos."""
from numba import njit

from frankctl.control.servos import flight_currents
from frankctl.model.hybrid import FLIGHT
import numpy as np

from frankctl.model.integrate import GUARD_APEX, GUARD_CONTACT, guard, locate_event, rk4_into, rk4_step

STOP_APEX, STOP_TOUCHDOWN = 0, 1


@njit(cache=True)
def predict_flight(Xf0, theta_td, La_flight, ground_y, stop, h, t_max, cg, p):
    """Integrate flight from Xf0 until apex (ydot = 0) or touch-down; (Xf_event, t_event, ok).

    The servo currents are held over each step of h seconds, like the controller's own hold but
    coarser: at h = 2.5 ms against the controller's 1 ms the predicted apex moves by about
    0.4 um (0.0005 % of the apex clearance), for 2.5 times fewer steps.
    """
    # two state buffers swapped each step and one RK4 workspace: no allocation per step
    buf = np.empty((7, 8))
    X, Xn = buf[0], buf[1]
    X[:] = Xf0
    which = GUARD_APEX if stop == STOP_APEX else GUARD_CONTACT
    t = 0.0
    while t < t_max:
        u_leg, u_hip = flight_currents(X[2], X[6], X[3], X[7], theta_td, La_flight, cg, p)
        rk4_into(FLIGHT, X, u_leg, u_hip, h, p, buf[2], buf[3], buf[4], buf[5], buf[6], Xn)
        g0, g1 = guard(FLIGHT, X, which, ground_y, p), guard(FLIGHT, Xn, which, ground_y, p)
        if g0 > 0.0 and g1 <= 0.0 and (stop == STOP_APEX or Xn[5] < 0.0):
            m = locate_event(FLIGHT, X, u_leg, u_hip, h, g0, g1, which, ground_y, p)
            return rk4_step(FLIGHT, X, u_leg, u_hip, m, p), t + m, True
        X, Xn = Xn, X
        t += h
    return X.copy(), t, False
