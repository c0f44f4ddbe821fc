"""Layouts of the flat arrays the compiled controller works on.

``cg``: controller configuration (constant over a run). ``est``: estimator and controller state.
``meas``: one sensor sample. ``cout``: the controller's outputs and diagnostics for one tick.
"""
import numpy as np

# cg: controller configuration
(CG_KP, CG_KD, CG_KDD, CG_KDDD, CG_VARIANT, CG_UMAX, CG_HIP_KP, CG_HIP_KD, CG_SEA_KP, CG_SEA_KD,
 CG_LA_FLIGHT, CG_THETA0, CG_K_RAIBERT, CG_XDOT_R, CG_TH_MIN, CG_TH_MAX, CG_DT,
 CG_T_BLEND, CG_LA_SPEED, CG_ENERGY_MODE, CG_FF, CG_LA_MIN, CG_LA_MAX,
 CG_LA_ACCEL, CG_KIND) = range(25)
# per-channel estimator gains (theta, L, La, x, y): alpha at CG_EST_A + c, beta at CG_EST_B + c
CG_EST_A, CG_EST_B = 25, 30
# contact transient (estimator.touchdown_*, takeoff_*): a touch-down is accepted once the leg
# compresses at CG_TD_RATE of the hip's closing speed (or after CG_TD_MAX ticks of contact); a
# contact loss with the leg more than CG_TO_TOL [m] off its stop is a bounce, not a take-off
CG_TD_RATE, CG_TD_MAX, CG_TO_TOL = 35, 36, 37
# stance feedback ramp time [s] (controller.feedback_ramp_s; 0 = full feedback from touch-down)
CG_FB_RAMP = 38
# the settled-foot re-plan (planner.replan_settled_s; 0 = off): on a compliant ground the foot
# height read at the touch-down is mid-transient, so the thrust is re-solved this long after it
# with the foot height measured then
CG_SETTLE = 39
CG_LEN = 40
KIND_PFL, KIND_BASELINE = 0, 1
VARIANT_FULL, VARIANT_REDUCED = 0, 1
ENERGY_SYMMETRY, ENERGY_MODEL_EXACT, ENERGY_PAPER_EQ7, ENERGY_PAPER_EQ7_PLUS = 0, 1, 2, 3
VARIANT_REDUCED_PRINTED = 2

# est: estimator state (hip position/velocity in flight, joint states in stance)
(E_PHASE, E_T, E_TH, E_L, E_LA, E_X, E_Y, E_THD, E_LD, E_LAD, E_XD, E_YD, E_FOOTX, E_FOOTY,
 E_ULEG, E_UHIP, E_TTD, E_THTD_CMD, E_INIT, E_THRUST_A,
 # the estimate's last apex (peak of its parabola): time, height, forward speed
 E_APEX_T, E_APEX_Y, E_APEX_XD,
 # ticks the contact flag has said "stance" while the estimate is in flight; the last L sample
 E_TD_N, E_LMEAS,
 # the settled-foot re-plan: 0 before it in a stance, 1 when due (the robot returns for it),
 # 2 once done; the mean foot height [m] measured over its window and the samples in that mean
 E_SETTLED, E_FOOTY_SETTLED, E_FOOTY_N) = range(28)
E_LEN = 28

# meas: one sensor sample (SI units after encoder scaling)
M_T, M_TH, M_L, M_LA, M_X, M_Y, M_CONTACT = range(7)
M_LEN = 7

# cout: per-tick controller outputs
(C_ULEG, C_UHIP, C_LREF, C_LDREF, C_LDDREF, C_LDDDREF, C_LAREF, C_LDD, C_LDDD, C_SAT) = range(10)
C_LEN = 10


def new(n: int) -> np.ndarray:
    return np.zeros(n)
