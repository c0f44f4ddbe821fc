"""The command horizon: the controller's own currents for the next ticks, predicted without
measurements (protocol 1.1, docs/protocol.md §5a; pure, compiled).

From the current estimate the model is rolled forward one control period at a time under the
currents the controller would command, exactly the estimator's prediction step followed by
``controller_command``, as if every coming sample matched the prediction. A device plays these
entries when the host's next COMMAND is late, so a host stall costs the difference between
prediction and measurement instead of a watchdog trip.

Events are rolled through with the plan that stands when the prediction is made, because
that is where a late host hurts most: at a contact change the host leaves the compiled loop to
re-plan in Python, and a horizon that stopped there left the device 5 ms of watchdog (the
benchmark's watchdog trips under load were all at a touch-down or a take-off). A predicted
touch-down or take-off is located inside its period and mapped as the estimator maps a measured
one; past a touch-down the stance follows the reference planned at take-off, starting at the
predicted touch-down tick (what ``planner.replan_at_touchdown: false`` runs anyway); past a
take-off the flight servos keep the touch-down angle of the last plan. The host's re-plan
replaces all of it with its next COMMAND. The apex needs nothing: no planner's ``on_apex``
writes the estimate or the reference, so the flight goes on as predicted.
"""
import numpy as np
from numba import njit

from frankctl.control.controller import controller_command
from frankctl.layout import C_LEN, E_FOOTX, E_FOOTY, E_L, E_LD, E_PHASE, E_T, E_TTD, E_UHIP, E_ULEG
from frankctl.estimation import pack, unpack
from frankctl.model.hybrid import FLIGHT, STANCE, takeoff_map, touchdown_map
from frankctl.model.integrate import GUARD_CONTACT, guard, locate_event, rk4_step
from frankctl.params import P_L0


@njit(cache=True)
def _wire(u, u_lim):
    """The current as the link sends it: clamped to +-u_lim [A], then whole mA (ties to even)."""
    u = max(-u_lim, min(u_lim, u))
    return np.rint(u * 1000.0) / 1000.0


@njit(cache=True)
def predict_horizon(est, ref, cg, p, n, dt, u_lim, out):
    """``n`` predicted (u_leg, u_hip) [A] pairs into ``out[:, 0:2]``; returns how many (fewer
    only if the prediction turned non-finite).

    ``est`` must hold the currents just commanded (``est[E_ULEG]``, ``est[E_UHIP]``, as sent),
    ``dt`` is the control period [s] and ``u_lim`` the link's clamp [A]; entry j is for the
    period starting j ticks after the estimate. ``est`` and ``ref`` are not changed.
    """
    e = est.copy()
    r = ref.copy()  # stance evaluation applies pending re-plans to the reference in place
    cout = np.zeros(C_LEN)
    for j in range(n):
        phase = int(e[E_PHASE])
        X0 = pack(e, phase)
        u_leg, u_hip = e[E_ULEG], e[E_UHIP]
        X = rk4_step(phase, X0, u_leg, u_hip, dt, p)
        if phase == FLIGHT:
            foot_y = e[E_FOOTY]  # the ground of the last foothold: the planner's guess too
            g0 = guard(FLIGHT, X0, GUARD_CONTACT, foot_y, p)
            g1 = guard(FLIGHT, X, GUARD_CONTACT, foot_y, p)
            if g0 > 0.0 and g1 <= 0.0:
                m = locate_event(FLIGHT, X0, u_leg, u_hip, dt, g0, g1, GUARD_CONTACT, foot_y, p)
                Xs = np.empty(6)
                foot_x = touchdown_map(rk4_step(FLIGHT, X0, u_leg, u_hip, m, p), p, Xs)
                X = rk4_step(STANCE, Xs, u_leg, u_hip, dt - m, p)
                e[E_FOOTX], e[E_FOOTY] = foot_x, foot_y
                e[E_PHASE] = STANCE
                phase = STANCE
                e[E_TTD] = e[E_T] + dt  # the reference starts at the tick that sees the contact
        else:
            g0 = guard(STANCE, X0, GUARD_CONTACT, 0.0, p)
            g1 = guard(STANCE, X, GUARD_CONTACT, 0.0, p)
            if g0 < 0.0 and g1 >= 0.0:
                m = locate_event(STANCE, X0, u_leg, u_hip, dt, g0, g1, GUARD_CONTACT, 0.0, p)
                Xf = np.empty(8)
                takeoff_map(rk4_step(STANCE, X0, u_leg, u_hip, m, p), e[E_FOOTX], e[E_FOOTY], p, Xf)
                X = rk4_step(FLIGHT, Xf, u_leg, u_hip, dt - m, p)
                e[E_PHASE] = FLIGHT
                phase = FLIGHT
                e[E_L] = p[P_L0]
                e[E_LD] = 0.0
        unpack(e, phase, X, p)
        e[E_T] += dt
        controller_command(e, r, cg, p, cout)
        u_leg = _wire(e[E_ULEG], u_lim)
        u_hip = _wire(e[E_UHIP], u_lim)
        if not (np.isfinite(u_leg) and np.isfinite(u_hip)):
            return j  # a prediction that left the model's domain: send what came before it
        e[E_ULEG], e[E_UHIP] = u_leg, u_hip
        out[j, 0], out[j, 1] = u_leg, u_hip
    return n
