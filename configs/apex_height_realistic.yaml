# frankctl's improved method (as configs/apex_height.yaml: full PFL, L''''_ref feed-forward,
# model_exact energy, touch-down re-planning, start blend, model-based touch-down law, RLS
# adaptation, Kalman-gain estimator) on a realistic robot.
# configs/apex_height.yaml with what a real FRANK adds: encoder noise and quantisation, a plant whose parameters are several percent off the controller's, and uneven ground.
kind: apex_height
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
touchdown: {kind: model, theta0_deg: -4.2, K: 0.3, xdot_r: 0.42}
adaptation: {kind: rls}         # learn the model error hop by hop (docs/robustness.md)
planner: {energy: model_exact, replan_at_touchdown: true}
initial: {y_apex: 0.62, xdot: 0.42}
sensors:
  # 4096-count encoders on the leg pulley and motor, 10^5 counts/rev hip, boom encoders at the pivot
  theta: {noise_std: 0.0002, resolution: 6.3e-5}
  L: {noise_std: 5.0e-5, resolution: 2.0e-5}
  La: {noise_std: 5.0e-5, resolution: 1.0e-5}
  x: {noise_std: 0.0003, resolution: 1.0e-4}
  y: {noise_std: 0.0003, resolution: 1.0e-4}
  contact_delay_ticks: 1
estimator: {kind: kalman}   # steady-state Kalman gains from the sensor noise (alpha_beta: gains by hand)
ground: {kind: random, std: 0.01, max_abs: 0.02}
commands:
  h_apex: [0.62, 0.64, 0.61, 0.65, 0.63, 0.60, 0.66, 0.62, 0.64, 0.61,
           0.63, 0.65, 0.60, 0.62, 0.66, 0.61, 0.64, 0.63, 0.60, 0.65,
           0.62, 0.66, 0.61, 0.63, 0.64, 0.60, 0.65, 0.62, 0.61, 0.64,
           0.63, 0.62]
