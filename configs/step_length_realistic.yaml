# configs/step_length.yaml (Fig. 7) on the robot of configs/apex_height_realistic.yaml: encoder
# noise and quantisation, a plant several percent off the controller's model, uneven ground
# (+-2 cm) and a one-tick contact delay. frankctl's improvements on: Kalman-gain estimator and
# hop-by-hop adaptation of the step-length target (docs/robustness.md), and
# the 100 ms error-feedback ramp for a compliant ground (docs/mujoco.md).
kind: step_length
seed: 1
robot: frank.yaml               # the controller's model (Table I)
plant:
  scale: {k: 1.04, m_s: 0.97, m_e: 1.05, gamma: 0.96, b1: 1.3, f1: 1.3, b2: 0.8, f2: 1.25, b3: 1.1, J_l: 1.1}
controller:
  variant: full
  rate_hz: 1000
  poles: {omega_n: 40.0, zeta: 1.0, p3: 100.0, p4: 100.0}
  t_blend_s: 0.1
  La_flight: 0.02
  feedback_ramp_s: 0.1          # frankctl's (docs/mujoco.md, rule 3): 100 ms, not the 60 ms default: step
                                # runs touch down with the leg closing at 1.7-2.4 m/s (apex runs 1.2-1.5), the
                                # foot's transient error is about 1 mm per m/s, and 60 ms saturated 13-19 ms in
touchdown: {kind: raibert, theta0_deg: -3.0, K: 0.3, xdot_r: 0.4}
planner: {replan_at_touchdown: true}
adaptation: {kind: rls}
initial: {y_apex: 0.62, xdot: 0.4}
sensors:
  theta: {noise_std: 0.0002, resolution: 6.3e-5}
  L: {noise_std: 5.0e-5, resolution: 2.0e-5}
  La: {noise_std: 5.0e-5, resolution: 1.0e-5}
  x: {noise_std: 0.0003, resolution: 1.0e-4}
  y: {noise_std: 0.0003, resolution: 1.0e-4}
  contact_delay_ticks: 1
estimator: {kind: kalman}
ground: {kind: random, std: 0.01, max_abs: 0.02}
commands:
  hold_hops: 3
  step_length: [0.21, 0.23, 0.20, 0.24, 0.22, 0.19, 0.25, 0.21, 0.23, 0.20, 0.22]
