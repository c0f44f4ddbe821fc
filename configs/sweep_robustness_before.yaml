# configs/sweep_robustness.yaml with the touch-down law, the estimator and the adaptation of
# docs/robustness.md off: the same 240 points as frankctl ran them before (eq. 6, alpha = beta = 1,
# the planner aiming at the command). `frankctl report` over both sweep directories compares them.
# 80 Monte Carlo samples x 3 ground profiles = 240 points of 12 hops each (a few minutes on 2
# cores). Each sample draws every variable once; the same 80 draws meet every ground profile,
# so the ground columns compare like with like.
name: sweep_robustness_before
base: apex_height.yaml
set:
  - commands.hops=12
  # the method before docs/robustness.md: eq. 6, no adaptation, dead-beat estimator gains (1, 1)
  - touchdown.kind=raibert
  - adaptation.kind=none
  - estimator.kind=alpha_beta
grounds:
  flat: {kind: flat}
  rough_5mm: {kind: random, std: 0.005, max_abs: 0.01}
  rough_10mm: {kind: random, std: 0.010, max_abs: 0.02}
random:
  samples: 80
  seed: 2024
  # Plant mismatch: each parameter's true value within +-10 % of the controller's model.
  perturb: {k: 10, m_s: 10, m_l: 10, m_e: 10, J_l: 10, gamma: 10, K_t: 10,
            b1: 10, f1: 10, b2: 10, f2: 10, b3: 10, k_p: 10}
  draws:
    # White noise on the sampled channels, up to roughly encoder-count level.
    sensors.theta.noise_std: {uniform: [0.0, 1.0e-4]}   # rad
    sensors.L.noise_std: {uniform: [0.0, 5.0e-5]}       # m
    sensors.La.noise_std: {uniform: [0.0, 1.0e-4]}      # m
    sensors.x.noise_std: {uniform: [0.0, 5.0e-5]}       # m
    sensors.y.noise_std: {uniform: [0.0, 5.0e-5]}       # m
    seed: {integers: [0, 1000000]}                       # noise and rough-ground realisation
metrics: [apex_error_pct_mean, apex_error_pct_mean_hop3on, apex_error_pct_max, xdot_error_pct_abs_max_hop5on,
          L_rms_mm_mean, sat_share]
