"""The simulated FRANK: fixed-rate control loop over the hybrid plant (pure, compiled).

Each control tick: sample the sensors (noise, quantisation, delay), run the shared controller
(estimate, then command), hold the currents while the plant is integrated with RK4 at
``substeps`` per tick, and locate touch-down, take-off and apex inside a substep by secant
iteration on the step length (re-integrating from the substep start, so the event state is as
accurate as the integrator and the event time converges below 1e-9 s). The loop returns to
Python when the controller sees a contact change (to re-plan), at each apex (to log the hop),
on a fall, or when the trace buffer is full.
"""
import math

import numpy as np
from numba import njit

from frankctl.control.controller import controller_command, controller_estimate
from frankctl.layout import (C_LAREF, C_LDD, C_LDDD, C_LDDDREF, C_LDDREF, C_LDREF, C_LEN,
                                     C_LREF, C_SAT, C_UHIP, C_ULEG, M_CONTACT, M_L, M_LA, M_T, M_TH, M_X, M_Y)
from frankctl.model.integrate import GUARD_APEX, GUARD_CONTACT, guard, locate_event, rk4_to
from frankctl.model.hybrid import FLIGHT, STANCE, stance_grf, stance_hip, takeoff_map, touchdown_map
from frankctl.params import P_L0
from frankctl.sim.terrain_contact import TERRAIN_GAP, flight_ground

# plant state ps
PS_PHASE, PS_T, PS_FOOTX, PS_FOOTY, PS_GROUND, PS_RING, PS_NEG_GRF, PS_PHASE_T0 = range(8)
PS_XS = 8            # 6 stance states
PS_XF = PS_XS + 6    # 8 flight states
PS_LEN = PS_XF + 8

# sensor configuration sc: per channel (theta, L, La, x, y, contact) noise std, resolution, delay;
# then the contact switch's debounce [ticks]
N_CH = 6
SC_NOISE, SC_RES, SC_DELAY = 0, N_CH, 2 * N_CH
SC_DEBOUNCE = 3 * N_CH
SC_LEN = 3 * N_CH + 1
RING = 32
# sensor channel c lands in meas[_M_OF_CH + c]: the channels are in the measurement's order
_M_OF_CH = M_TH
assert (M_TH, M_L, M_LA, M_X, M_Y, M_CONTACT) == tuple(range(M_TH, M_TH + N_CH))

# simulation settings sg
SG_DT, SG_SUBSTEPS, SG_Y_MIN, SG_TH_MAX, SG_STANCE_MAX, SG_FLIGHT_MAX, SG_GROUND_MU = range(7)
SG_LEN = 7
# a terrain (frankctl/terrain.py, segments_array's form) follows the settings when sg is longer
SG_TERRAIN = SG_LEN

# per-hop record hs (filled as the hop goes)
(HS_T_TD, HS_THETA_TD, HS_FOOT_X, HS_GROUND_Y, HS_T_TO, HS_LD_TO, HS_THETA_TO, HS_T_APEX,
 HS_Y_APEX, HS_XD_APEX, HS_U_PEAK, HS_N_STANCE, HS_N_SAT, HS_ERR2, HS_GRF_MIN, HS_SLIP,
 HS_FALL) = range(17)
HS_LEN = 17

EXIT_CONTACT, EXIT_APEX, EXIT_FELL, EXIT_BUFFER = 1, 2, 3, 4
FALL_NONE, FALL_HIP_LOW, FALL_ANGLE, FALL_UNLOADED, FALL_STANCE_TIMEOUT, FALL_FLIGHT_TIMEOUT = 0, 1, 2, 3, 4, 5
FALL_GAP, FALL_EDGE = 6, 7
FALL_REASONS = {
    FALL_HIP_LOW: "hip too low", FALL_ANGLE: "leg angle out of range", FALL_UNLOADED: "foot unloaded",
    FALL_STANCE_TIMEOUT: "stance did not end", FALL_FLIGHT_TIMEOUT: "flight did not end",
    FALL_GAP: "foot went down a gap between stones", FALL_EDGE: "foot struck the side of a stone",
}

# trace columns (docs/run-format.md)
TRACE_COLUMNS = ("t", "step", "phase", "x", "y", "theta", "L", "La", "xd", "yd", "thetad", "Ld", "Lad",
                 "u_leg", "u_hip", "L_ref", "Ld_ref", "Ldd_ref", "Lddd_ref", "La_ref", "Ldd", "Lddd",
                 "grf_n", "grf_t", "m_theta", "m_L", "m_La", "m_x", "m_y", "m_contact")
N_TRACE = len(TRACE_COLUMNS)


@njit(cache=True, inline="always")  # once or more per tick: no call overhead
def plant_state(ps):
    """(phase, X) views of the plant state."""
    if int(ps[PS_PHASE]) == STANCE:
        return STANCE, ps[PS_XS:PS_XS + 6]
    return FLIGHT, ps[PS_XF:PS_XF + 8]


@njit(cache=True, inline="always")  # once or more per tick: no call overhead
def true_outputs(ps, p):
    """(theta, L, La, x, y, xd, yd, thetad, Ld, Lad) of the plant now."""
    if int(ps[PS_PHASE]) == STANCE:
        X = ps[PS_XS:PS_XS + 6]
        x, y, xd, yd = stance_hip(X, ps[PS_FOOTX], ps[PS_FOOTY], p)
        return X[0], X[1], X[2], x, y, xd, yd, X[3], X[4], X[5]
    X = ps[PS_XF:PS_XF + 8]
    return X[2], p[P_L0], X[3], X[0], X[1], X[4], X[5], X[6], 0.0, X[7]


@njit(cache=True, inline="always")  # once or more per tick: no call overhead
def sample_sensors(ps, sc, ring, noise_row, p, meas):
    """One sensor sample: truth into the delay ring, then delayed value + noise, quantised."""
    th, L, La, x, y, _, _, _, _, _ = true_outputs(ps, p)
    sample_sensors_at(ps, sc, ring, noise_row, meas, th, L, La, x, y)


@njit(cache=True, inline="always")  # once per tick: no call overhead
def sample_sensors_at(ps, sc, ring, noise_row, meas, th, L, La, x, y):
    """sample_sensors given the plant's true outputs now (the tick loop has them already).

    The contact switch (docs/model.md, Sensing): it closes at the plant's touch-down and opens at
    its take-off (threshold: the foot's first and last contact), is read ``delay`` ticks late,
    and its reported flag changes only once the read value has differed from it on
    ``debounce + 1`` consecutive samples. ``meas[M_CONTACT]`` carries the reported flag from
    one sample to the next.
    """
    k = int(ps[PS_RING])
    slot = k % RING
    ring[slot, 0], ring[slot, 1], ring[slot, 2] = th, L, La
    ring[slot, 3], ring[slot, 4] = x, y
    ring[slot, 5] = 1.0 if int(ps[PS_PHASE]) == STANCE else 0.0
    ps[PS_RING] = k + 1
    for c in range(5):
        d = min(int(sc[SC_DELAY + c]), k, RING - 1)
        v = ring[(k - d) % RING, c] + sc[SC_NOISE + c] * noise_row[c]
        res = sc[SC_RES + c]
        if res > 0.0:
            v = math.floor(v / res + 0.5) * res
        meas[_M_OF_CH + c] = v
    d = int(sc[SC_DELAY + 5])
    flag = meas[M_CONTACT]
    # before the first debounce + 1 samples there is no run long enough to change the flag
    if k >= int(sc[SC_DEBOUNCE]):
        change = True
        for j in range(int(sc[SC_DEBOUNCE]) + 1):
            if ring[(k - min(d + j, k, RING - 1)) % RING, 5] == flag:
                change = False
                break
        if change:
            flag = 1.0 - flag
    meas[M_CONTACT] = flag
    meas[M_T] = ps[PS_T]


@njit(cache=True)
def fill_standard_normal(rng, out):
    """out[:] = rng.standard_normal(out.shape), the same draws in the same order as NumPy's,
    2.6 times as fast (numba's port of NumPy's ziggurat on the generator's own state)."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = rng.standard_normal()


@njit(cache=True)
def integrate_tick(ps, u_leg, u_hip, sg, p, hs):
    """Advance the plant one control period under held currents; returns 1 if an apex was passed."""
    return integrate_tick_ws(ps, u_leg, u_hip, sg, p, hs, np.empty(8))


@njit(cache=True, inline="always")
def integrate_tick_ws(ps, u_leg, u_hip, sg, p, hs, wk):
    """``integrate_tick`` with a caller-owned buffer of 8 for the stepped state: the tick loop's,
    allocated once."""
    dt = sg[SG_DT]
    n_sub = int(sg[SG_SUBSTEPS])
    apex = 0
    remaining = dt
    h_nom = dt / n_sub
    while remaining > 1e-15:
        h = min(h_nom, remaining)
        phase, X = plant_state(ps)
        n = X.shape[0]
        Xn = wk[:n]
        rk4_to(phase, X, u_leg, u_hip, h, p, Xn)
        if phase == FLIGHT and sg.shape[0] > SG_TERRAIN:
            ground, verdict, fx = flight_ground(X, Xn, sg, SG_TERRAIN, p[P_L0])
            ps[PS_GROUND] = ground
            if verdict != 0 and hs[HS_FALL] == 0.0:
                hs[HS_FALL] = FALL_GAP if verdict == TERRAIN_GAP else FALL_EDGE
                hs[HS_FOOT_X] = fx
        g0 = guard(phase, X, GUARD_CONTACT, ps[PS_GROUND], p)
        g1 = guard(phase, Xn, GUARD_CONTACT, ps[PS_GROUND], p)
        contact = False
        if phase == STANCE:
            contact = g0 < 0.0 and g1 >= 0.0 and Xn[4] > 0.0
        else:
            contact = g0 > 0.0 and g1 <= 0.0
        apex_here = phase == FLIGHT and X[5] > 0.0 and Xn[5] <= 0.0
        m_apex = h
        if apex_here:
            m_apex = locate_event(phase, X, u_leg, u_hip, h, X[5], Xn[5], GUARD_APEX, ps[PS_GROUND], p)
        if contact:
            m = locate_event(phase, X, u_leg, u_hip, h, g0, g1, GUARD_CONTACT, ps[PS_GROUND], p)
            if apex_here and m_apex < m:
                contact = False  # the apex comes first; the contact is found on the next substep
                m = m_apex
        else:
            m = m_apex if apex_here else h
        if m < h:
            rk4_to(phase, X, u_leg, u_hip, m, p, Xn)
        t_ev = ps[PS_T] + (dt - remaining) + m
        if apex_here and m == m_apex:
            apex = 1
            hs[HS_T_APEX] = t_ev
            hs[HS_Y_APEX] = Xn[1]
            hs[HS_XD_APEX] = Xn[4]
            Xn[5] = 0.0 if Xn[5] > 0.0 else Xn[5]  # the apex is passed: do not find it again
        if contact and phase == STANCE:
            hs[HS_T_TO] = t_ev
            hs[HS_LD_TO] = Xn[4]
            hs[HS_THETA_TO] = Xn[0]
            Xf = np.empty(8)
            takeoff_map(Xn, ps[PS_FOOTX], ps[PS_FOOTY], p, Xf)
            ps[PS_XF:PS_XF + 8] = Xf
            ps[PS_PHASE] = FLIGHT
            ps[PS_PHASE_T0] = t_ev
        elif contact:
            Xs = np.empty(6)
            foot_x = touchdown_map(Xn, p, Xs)
            ps[PS_XS:PS_XS + 6] = Xs
            ps[PS_FOOTX] = foot_x
            ps[PS_FOOTY] = ps[PS_GROUND]
            ps[PS_PHASE] = STANCE
            ps[PS_PHASE_T0] = t_ev
            hs[HS_T_TD] = t_ev
            hs[HS_THETA_TD] = Xs[0]
            hs[HS_FOOT_X] = foot_x
            hs[HS_GROUND_Y] = ps[PS_GROUND]
        else:
            if phase == STANCE:
                ps[PS_XS:PS_XS + 6] = Xn
            else:
                ps[PS_XF:PS_XF + 8] = Xn
        remaining -= m
    ps[PS_T] += dt
    return apex


@njit(cache=True, inline="always")  # once or more per tick: no call overhead
def fall_check(ps, sg, p):
    th, L, La, x, y, _, _, _, _, _ = true_outputs(ps, p)
    return fall_check_at(ps, sg, th, y)


@njit(cache=True, inline="always")  # once per tick: no call overhead
def fall_check_at(ps, sg, th, y):
    """fall_check given the plant's true leg angle th [rad] and hip height y [m] now."""
    # on a terrain the hip's height counts from the last foothold, so stairs down are no fall
    ground = ps[PS_FOOTY] if sg.shape[0] > SG_TERRAIN else 0.0
    if y - ground < sg[SG_Y_MIN]:
        return FALL_HIP_LOW
    if abs(th) > sg[SG_TH_MAX]:
        return FALL_ANGLE
    in_phase = ps[PS_T] - ps[PS_PHASE_T0]
    if int(ps[PS_PHASE]) == STANCE:
        if ps[PS_NEG_GRF] >= 3:
            return FALL_UNLOADED
        if in_phase > sg[SG_STANCE_MAX]:
            return FALL_STANCE_TIMEOUT
    elif in_phase > sg[SG_FLIGHT_MAX]:
        return FALL_FLIGHT_TIMEOUT
    return FALL_NONE


# nogil: the trace writer thread (runs.BackgroundCsvStream) formats while the ticks run, instead
# of waiting for each return to Python to get the GIL
@njit(cache=True, nogil=True)
def run_ticks(ps, p_plant, sc, ring, noise, sg, est, ref, cg, p_ctrl, hs, trace, step, resume, meas):
    """Run control ticks until an exit condition; returns (exit_code, rows_written, resume_next).

    ``resume`` = 1 means the last call stopped after estimating (at a contact change, the
    controller's settled-foot re-plan, or a change of the contact switch the estimate did not
    take, the last one as EXIT_BUFFER): this tick's command is computed with the (re-planned)
    reference without sampling again. ``meas`` holds the latest sensor sample across calls.
    """
    cout = np.empty(C_LEN)
    wk = np.empty(8)
    n_rows = trace.shape[0]
    row = 0
    # the plant's outputs at the tick's start: sampled, traced, and (after the step) fall-checked
    outs = true_outputs(ps, p_plant)
    while row < n_rows:
        th, L, La, x, y, xd, yd, thd, Ld, Lad = outs
        if resume == 0:
            flag = meas[M_CONTACT]
            sample_sensors_at(ps, sc, ring, noise[row], meas, th, L, La, x, y)
            if controller_estimate(est, meas, cg, p_ctrl) == 1:
                return EXIT_CONTACT, row, 1
            if meas[M_CONTACT] != flag:
                # The switch changed and the estimate has not taken it (yet: touch-down accepted
                # once the leg compresses, a bounce): the noise block still ends at this sample, as
                # at any change of the switch (SimRobot.advance), since that is all a device sees.
                return EXIT_BUFFER, row, 1
        resume = 0
        controller_command(est, ref, cg, p_ctrl, cout)
        u_leg, u_hip = cout[C_ULEG], cout[C_UHIP]
        grf_t, grf_n = 0.0, 0.0
        if int(ps[PS_PHASE]) == STANCE:
            grf_t, grf_n = stance_grf(ps[PS_XS:PS_XS + 6], u_leg, u_hip, p_plant)
            hs[HS_U_PEAK] = max(hs[HS_U_PEAK], abs(u_leg))
            hs[HS_N_STANCE] += 1
            hs[HS_N_SAT] += cout[C_SAT]
            if cout[C_LREF] == cout[C_LREF]:
                hs[HS_ERR2] += (L - cout[C_LREF]) ** 2
            hs[HS_GRF_MIN] = min(hs[HS_GRF_MIN], grf_n)
            if grf_n < 0.0 or abs(grf_t) > sg[SG_GROUND_MU] * grf_n:
                hs[HS_SLIP] = 1.0
            ps[PS_NEG_GRF] = ps[PS_NEG_GRF] + 1 if grf_n < 0.0 else 0.0
        tr = trace[row]
        tr[0], tr[1], tr[2] = ps[PS_T], step, ps[PS_PHASE]
        tr[3], tr[4], tr[5], tr[6], tr[7] = x, y, th, L, La
        tr[8], tr[9], tr[10], tr[11], tr[12] = xd, yd, thd, Ld, Lad
        tr[13], tr[14] = u_leg, u_hip
        tr[15], tr[16], tr[17], tr[18] = cout[C_LREF], cout[C_LDREF], cout[C_LDDREF], cout[C_LDDDREF]
        tr[19], tr[20], tr[21] = cout[C_LAREF], cout[C_LDD], cout[C_LDDD]
        tr[22], tr[23] = grf_n, grf_t
        tr[24], tr[25], tr[26] = meas[M_TH], meas[M_L], meas[M_LA]
        tr[27], tr[28], tr[29] = meas[M_X], meas[M_Y], meas[M_CONTACT]
        row += 1
        apex = integrate_tick_ws(ps, u_leg, u_hip, sg, p_plant, hs, wk)
        outs = true_outputs(ps, p_plant)
        fall = fall_check_at(ps, sg, outs[0], outs[4])
        if fall == FALL_NONE:
            fall = int(hs[HS_FALL])  # the terrain's verdict (a gap, a stone's side), if any
        if fall != FALL_NONE:
            hs[HS_FALL] = fall
            return EXIT_FELL, row, 0
        if apex == 1 and hs[HS_T_TO] == hs[HS_T_TO]:
            return EXIT_APEX, row, 0
    return EXIT_BUFFER, row, 0
