# The paper's method as printed: Fig. 4 (stance tracking) and Fig. 5 (apex tracking during forward
# hopping at 0.42 m/s), Sec. IV. frankctl's improved method for the same figures:
# configs/apex_height.yaml. `frankctl replicate` runs both and compares them (docs/paper.md).
#
# As printed: the reduced PFL as printed in Sec. IV (its L-equation with the body mass m_s and
# weight m_s*g, not the boom model's M_h, W_h), eq. 4 with eq. 5 (no L''''_ref feed-forward), the
# take-off speed from eq. 7 as printed (the paper's energy-offset formula with the symmetry
# approximation, its sign as printed), all planning in the preceding flight ("all calculations
# must be accomplished in the preceding flight phase", Fig. 3), no re-planning at touch-down,
# eq. 6 for the touch-down angle, 1 kHz.
# Read, not printed: the reduced PFL's friction term divided by m_s (printed outside the 1/m_s,
# which a force cannot be; frankctl/model/derive.py PRINTED_REDUCED).
# Left open by the text, and chosen here:
# - the apex commands: the paper gives none; chosen so that flights last 0.30-0.40 s as the
#   Fig. 3 caption says (measured: see docs/paper.md), changing step to step as in Fig. 5;
# - theta0 = -3 deg (the only theta0 the paper states, Fig. 7) and K = 0.3 rad per m/s (not given);
# - the PFL poles (not given) and the 1D stance trajectory (its equations are omitted in the paper):
#   frankctl's closed-form reference with one actuator move at the compression bottom;
# - no reference start blend (t_blend_s: 0): the paper describes none.
# frankctl's contact-transient rules off (docs/mujoco.md): the first contact is the touch-down,
# every contact loss a take-off, full feedback from touch-down.
kind: apex_height
seed: 0
robot: ../frank.yaml
controller:
  feedback_ramp_s: 0.0          # full error feedback from touch-down (the ramp is frankctl's)
  variant: reduced_printed      # Sec. IV: "it is sufficient to use a reduced PFL construction", m_s and g
  feedforward: false            # eq. 5 as printed: v_L has no L''''_ref term
  rate_hz: 1000                 # "maximum sampling rate of 1 KHz"
  poles: {omega_n: 40.0, zeta: 1.0, p3: 100.0, p4: 100.0}
  t_blend_s: 0.0
  La_flight: 0.02
touchdown: {kind: raibert, theta0_deg: -3.0, K: 0.3, xdot_r: 0.42}
planner:
  energy: paper_eq7             # m_s/(m_l+m_s) Ld_TO = sqrt(2g(h_des-L0)) - L0 thd_TO m_l/(2(m_l+m_s)), eq. 7
  replan_at_touchdown: false    # plan in flight only
initial: {y_apex: 0.70, xdot: 0.42}
commands:
  h_apex: [0.70, 0.72, 0.69, 0.73, 0.71, 0.68, 0.74, 0.70, 0.72, 0.69,
           0.71, 0.73, 0.68, 0.70, 0.74, 0.69, 0.72, 0.71, 0.68, 0.73,
           0.70, 0.74, 0.69, 0.71, 0.72, 0.68, 0.73, 0.70, 0.69, 0.72,
           0.71, 0.70]
estimator: {touchdown_rate: 0.0, takeoff_tol_m: 0.1}   # no contact-transient rules (frankctl's)
