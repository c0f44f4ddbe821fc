# frankctl's improved method for Fig. 7; the paper's method as printed: configs/paper/fig7.yaml.
# Improvements enabled here: the L''''_ref feed-forward in v_L, re-planning at the measured
# touch-down, a 0.1 s reference start blend, the 100 ms error-feedback ramp
# for a compliant ground (docs/mujoco.md), RLS adaptation of the step-length target, fitted also
# on the touch-down's leg speed (adaptation.touchdown_speed, rule 5 of docs/mujoco.md: on the
# MuJoCo plant it takes the mean step error from 1.62 to 0.84 mm; on frankctl's own plant it
# changes nothing measurable).
# Fig. 7 of the paper in simulation: step-length control with the closed-form SLIP planner
# (Sec. V) on the full plant (SEA, friction, unsprung leg, boom). Touch-down angles by eq. 6
# with theta0 = -3 deg and xdot_r = 0.4 m/s; the step-length reference changes every 3 hops and
# is drawn from step lengths the planner found reachable with this touch-down law (0.19-0.25 m).
kind: step_length
seed: 0
robot: frank.yaml
controller:
  variant: full
  rate_hz: 1000
  poles: {omega_n: 40.0, zeta: 1.0, p3: 100.0, p4: 100.0}
  t_blend_s: 0.1
  La_flight: 0.02
  feedback_ramp_s: 0.1          # frankctl's (docs/mujoco.md, rule 3): 100 ms, not the 60 ms default: step
                                # runs touch down with the leg closing at 1.7-2.4 m/s (apex runs 1.2-1.5), the
                                # foot's transient error is about 1 mm per m/s, and 60 ms saturated 13-19 ms in
touchdown: {theta0_deg: -3.0, K: 0.3, xdot_r: 0.4}
planner: {replan_at_touchdown: true}
adaptation: {kind: rls, touchdown_speed: true}
initial: {y_apex: 0.62, xdot: 0.4}
commands:
  hold_hops: 3
  step_length: [0.21, 0.23, 0.20, 0.24, 0.22, 0.19, 0.25, 0.21, 0.23, 0.20, 0.22]
