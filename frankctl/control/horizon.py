"""The command horizon: the controller's own currents for the next ticks, predicted without
measurements (protocol 1.1, docs/protocol.md §5a; pure, compiled).

From the current estimate the model is rolled forward one control period at a time under the
currents the controller would command, exactly the estimator's prediction step followed by
``controller_command``, as if every coming sample matched the prediction. A device plays these
entries when the host's next COMMAND is late, so a host stall costs the difference between
prediction and measurement instead of a watchdog trip.

The roll stops before any tick at which the host would leave the compiled loop for Python: a
predicted touch-down or take-off (the experiment re-plans on a contact change) and the flight
apex (the apex planner sets the touch-down angle). Past such an event the prediction would use
a plan that does not exist yet, so the device holds the last entry before it instead.
"""
import numpy as np
from numba import njit

from frankctl.control.controller import controller_command
from frankctl.control.layout import C_LEN, E_FOOTY, E_PHASE, E_T, E_UHIP, E_ULEG
from frankctl.estimation import pack, unpack
from frankctl.model.hybrid import STANCE
from frankctl.model.integrate import GUARD_CONTACT, guard, rk4_step


@njit(cache=True)
def _wire(u, u_lim):
    """The current as the link sends it: clamped to +-u_lim [A], then whole mA (ties to even)."""
    u = max(-u_lim, min(u_lim, u))
    return np.rint(u * 1000.0) / 1000.0


@njit(cache=True)
def predict_horizon(est, ref, cg, p, n, dt, u_lim, out):
    """Up to ``n`` predicted (u_leg, u_hip) [A] pairs into ``out[:, 0:2]``; returns how many.

    ``est`` must hold the currents just commanded (``est[E_ULEG]``, ``est[E_UHIP]``, as sent),
    ``dt`` is the control period [s] and ``u_lim`` the link's clamp [A]; entry j is for the
    period starting j ticks after the estimate. ``est`` and ``ref`` are not changed.
    """
    e = est.copy()
    r = ref.copy()  # stance evaluation applies pending re-plans to the reference in place
    cout = np.zeros(C_LEN)
    m = 0
    for j in range(n):
        phase = int(e[E_PHASE])
        X0 = pack(e, phase)
        X = rk4_step(phase, X0, e[E_ULEG], e[E_UHIP], dt, p)
        if phase == STANCE:
            if guard(STANCE, X, GUARD_CONTACT, 0.0, p) >= 0.0:
                break  # take-off within this period
        else:
            if guard(phase, X, GUARD_CONTACT, e[E_FOOTY], p) <= 0.0:
                break  # touch-down on the ground of the last foothold
            if X0[5] > 0.0 >= X[5]:
                break  # apex: the touch-down angle is planned there
        unpack(e, phase, X)
        e[E_T] += dt
        controller_command(e, r, cg, p, cout)
        u_leg = _wire(e[E_ULEG], u_lim)
        u_hip = _wire(e[E_UHIP], u_lim)
        e[E_ULEG], e[E_UHIP] = u_leg, u_hip
        out[j, 0], out[j, 1] = u_leg, u_hip
        m = j + 1
    return m
