# The paper's method as printed: Fig. 7, step-length control with the closed-form SLIP planner of
# Sec. V (steps i-v: eq. 6 at take-off, a ~500-point (L_a0, t_s) grid, the grid point nearest
# xdot_r, Nelder-Mead on eq. 9, then the 4th-order PFL (4)-(5)), on the full plant (SEA,
# friction, unsprung leg, boom). frankctl's improved method: configs/step_length.yaml.
#
# As printed: theta0 = -3 deg and xdot_r = 0.4 m/s (Fig. 7 caption); the reference changes every
# 3 hops and is chosen from feasible step lengths; the plan is made at take-off only ("At each
# take-off we use a minimization algorithm", Sec. V-B), no re-planning at touch-down; the PFL is
# "(4)-(5)", i.e. the full construction of Sec. III (the reduced one of Sec. IV is introduced "for
# the case of apex height regulation" only), with eq. 5 as printed: no L''''_ref feed-forward.
# (With --set controller.variant=reduced_printed the step errors grow: docs/paper.md.)
# Left open by the text, and chosen here:
# - K = 0.3 rad per m/s (not given), the poles (not given), no reference start blend;
# - the step-length commands: those of configs/step_length.yaml, inside the reachable range.
# frankctl's extensions of the Sec. V planner, which no config turns off (docs/slip.md):
# - the SLIP template keeps hip friction b3, the leg's inertia J_leg and the leg's weight
#   m_l*g*d_l (the paper's SLIP has none of them), and the boom's M_h, W_h (docs/slip.md 1);
# - the perturbation series' constants fitted by weighted least squares per interval of at most
#   40 ms, not the paper's expansion (docs/slip.md 4);
# - the grid and the optimiser in (L_a0, sigma), sigma in [-1, 1] folding t_s and the thrust's
#   direction into one continuous axis, not (L_a0, t_s) (docs/slip.md 2);
# - actuator corners rounded at planner.La_accel (20 m/s^2), not the paper's sharp corners.
# frankctl's contact-transient rules off (docs/mujoco.md): the first contact is the touch-down,
# every contact loss a take-off, full feedback from touch-down.
kind: step_length
seed: 0
robot: ../frank.yaml
controller:
  feedback_ramp_s: 0.0          # full error feedback from touch-down (the ramp is frankctl's)
  variant: full                 # Sec. V step v: the 4-th order PFL (4)-(5)
  feedforward: false            # eq. 5 as printed
  rate_hz: 1000
  poles: {omega_n: 40.0, zeta: 1.0, p3: 100.0, p4: 100.0}
  t_blend_s: 0.0
  La_flight: 0.02
touchdown: {kind: raibert, theta0_deg: -3.0, K: 0.3, xdot_r: 0.4}
planner: {replan_at_touchdown: false}
initial: {y_apex: 0.62, xdot: 0.4}
commands:
  hold_hops: 3
  step_length: [0.21, 0.23, 0.20, 0.24, 0.22, 0.19, 0.25, 0.21, 0.23, 0.20, 0.22]
estimator: {touchdown_rate: 0.0, takeoff_tol_m: 0.1}   # no contact-transient rules (frankctl's)
