# The paper's method as printed: Fig. 2, left panel -- apex-height regulation in vertical hopping
# with a simplistic PID controller (Sec. III), the comparison that motivates PFL.
# frankctl's improved baseline: configs/apex_height_baseline.yaml (PI + command feed-forward).
# Left open by the text, and chosen here:
# - the baseline's structure: the text says only "simplistic PID methods" relying on "feedback of
#   apex state measurements only"; here a fixed SEA thrust profile (servo to the flight set-point
#   plus a constant thrust current while the leg extends) whose amplitude is a PID on the apex
#   error of the hops already made, A_i = A0 + Kp e_i-1 + Ki sum(e) + Kd (e_i-1 - e_i-2) with
#   e_i-1 = h_cmd,i-1 - h_apex,i-1 (the last hop's command minus its apex: the controller learns of
#   a command only after the hop, frankctl/experiments/planners.py BaselineTuner), no
#   feed-forward from the command;
# - its gains: tuned by a grid search on the vertical panel (docs/paper.md), the same in both panels;
# - the apex commands: those of configs/paper/fig4_fig5.yaml, so Fig. 2 and Fig. 5 compare directly.
# - vertical hopping: eq. 6 with theta0 = 0 and xdot_r = 0 (K keeps the hop in place).
# frankctl's contact-transient rules off (docs/mujoco.md): the first contact is the touch-down,
# every contact loss a take-off, full feedback from touch-down.
kind: apex_height
seed: 0
robot: ../frank.yaml
controller:
  kind: baseline
  baseline: {law: pid, A0: 2.5, Kp: 80.0, Ki: 10.0, Kd: 5.0}
  rate_hz: 1000
  La_flight: 0.02
touchdown: {kind: raibert, theta0_deg: 0.0, K: 0.3, xdot_r: 0.0}
planner: {replan_at_touchdown: false}
initial: {y_apex: 0.70, xdot: 0.0}
commands:
  h_apex: [0.70, 0.72, 0.69, 0.73, 0.71, 0.68, 0.74, 0.70, 0.72, 0.69,
           0.71, 0.73, 0.68, 0.70, 0.74, 0.69, 0.72, 0.71, 0.68, 0.73,
           0.70, 0.74, 0.69, 0.71, 0.72, 0.68, 0.73, 0.70, 0.69, 0.72,
           0.71, 0.70]
estimator: {touchdown_rate: 0.0, takeoff_tol_m: 0.1}   # no contact-transient rules (frankctl's)
