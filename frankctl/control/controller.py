"""One controller tick: estimate, then command (pure, compiled; shared by every robot).

The simulator calls these from its compiled loop, the hardware robot from its serial loop, so
both run the same control code. A contact change returns to the caller before any command is
computed, so the experiment can re-plan on the fresh estimate first.
"""
import math

import numpy as np
from numba import njit

from frankctl.control.baseline import baseline_current
from frankctl.layout import (C_LAREF, C_LDD, C_LDDD, C_LDDDREF, C_LDDREF, C_LDREF, C_LREF,
                                     C_SAT, C_UHIP, C_ULEG, CG_KIND, CG_LA_FLIGHT, CG_UMAX, E_L, E_LA,
                                     E_LAD, E_LD, E_PHASE, E_T, E_TH, E_THD, E_THRUST_A, E_THTD_CMD,
                                     E_TTD, E_UHIP, E_ULEG, KIND_BASELINE, CG_SETTLE, E_SETTLED,
                                     E_FOOTY_SETTLED, E_FOOTY_N, M_L, M_TH, M_Y)
from frankctl.control.pfl import feedback_share, pfl_current
from frankctl.control.servos import flight_currents
from frankctl.estimation import estimator_update
from frankctl.model.hybrid import STANCE
from frankctl.control.reference import ref_apply_pending, ref_eval, ref_La


@njit(cache=True, inline="always")
def controller_command(est, ref, cg, p, cout):
    """Currents for the coming tick from the current estimate; diagnostics into cout."""
    if int(est[E_PHASE]) == STANCE and int(cg[CG_KIND]) == KIND_BASELINE:
        u_leg = baseline_current(est[E_L], est[E_LA], est[E_LD], est[E_LAD], est[E_THRUST_A], cg, p)
        u_hip = 0.0
        for i in (C_LREF, C_LDREF, C_LDDREF, C_LDDDREF, C_LAREF, C_LDD, C_LDDD):
            cout[i] = np.nan
        cout[C_SAT] = 1.0 if abs(u_leg) >= cg[CG_UMAX] else 0.0
    elif int(est[E_PHASE]) == STANCE:
        tau = est[E_T] - est[E_TTD]
        ref_apply_pending(ref, tau)  # a touch-down re-plan that was still computing (latency)
        r0, r1, r2, r3, r4 = ref_eval(ref, tau)
        u_leg, Ldd, Lddd, sat = pfl_current(est[E_TH], est[E_L], est[E_LA], est[E_THD], est[E_LD],
                                            est[E_LAD], r0, r1, r2, r3, r4, cg, p, feedback_share(tau, cg))
        u_hip = 0.0  # the hip is passive in stance (paper Sec. II)
        cout[C_LREF], cout[C_LDREF], cout[C_LDDREF], cout[C_LDDDREF] = r0, r1, r2, r3
        cout[C_LAREF] = ref_La(ref, tau)
        cout[C_LDD], cout[C_LDDD], cout[C_SAT] = Ldd, Lddd, sat
    else:
        u_leg, u_hip = flight_currents(est[E_TH], est[E_THD], est[E_LA], est[E_LAD], est[E_THTD_CMD],
                                       cg[CG_LA_FLIGHT], cg, p)
        for i in (C_LREF, C_LDREF, C_LDDREF, C_LDDDREF, C_LAREF, C_LDD, C_LDDD):
            cout[i] = np.nan
        cout[C_SAT] = 0.0
    est[E_ULEG] = u_leg
    est[E_UHIP] = u_hip
    cout[C_ULEG] = u_leg
    cout[C_UHIP] = u_hip


@njit(cache=True, inline="always")
def controller_estimate(est, meas, cg, p):
    """Fold in a sensor sample; 1 if the contact state changed (caller re-plans), else 0.

    Also 1, once a stance, when the settled-foot re-plan is due (cg[CG_SETTLE] = T > 0 seconds
    after the touch-down, est[E_SETTLED] set to 1): the foot height measured from T/2 to T, once
    the foot has stopped sinking and rebounding, is averaged (the foot still rings a little on
    the ground, and the sensors are noisy) into est[E_FOOTY_SETTLED] for the planner.
    """
    if estimator_update(est, meas, cg, p) == 1:
        est[E_SETTLED] = 0.0
        est[E_FOOTY_N] = 0.0
        return 1
    T = cg[CG_SETTLE]
    if T > 0.0 and est[E_SETTLED] == 0.0 and int(est[E_PHASE]) == STANCE:
        tau = est[E_T] - est[E_TTD]
        if tau >= 0.5 * T - 1e-9:
            n = est[E_FOOTY_N]
            foot_y = meas[M_Y] - meas[M_L] * math.cos(meas[M_TH])
            est[E_FOOTY_SETTLED] = foot_y if n == 0.0 else est[E_FOOTY_SETTLED] + (foot_y - est[E_FOOTY_SETTLED]) / (n + 1.0)
            est[E_FOOTY_N] = n + 1.0
        if tau >= T - 1e-9:
            est[E_SETTLED] = 1.0
            return 1
    return 0
