# How robust is apex-height control to model error, sensor noise and rough ground? frankctl's
# method as shipped in apex_height.yaml but for adaptation.touchdown_speed (model-based touch-down law, Kalman-gain estimator, RLS
# adaptation); configs/sweep_robustness_before.yaml is the same sweep with all three off.
# 80 Monte Carlo samples x 3 ground profiles = 240 points of 12 hops each (a few minutes on 2
# cores). Each sample draws every variable once; the same 80 draws meet every ground profile,
# so the ground columns compare like with like.
name: sweep_robustness
base: apex_height.yaml
set:
  - commands.hops=12
  # made before adaptation.touchdown_speed (docs/mujoco.md); pinned off so the committed points stay
  # what this spec runs, until the sweep is re-run with it
  - adaptation.touchdown_speed=false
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
    # White noise on the sampled channels, up to roughly encoder-count level: the plant's only.
    # The estimator keeps its own noise model (estimator.meas_std, FRANK's datasheet figures by
    # default) at every point, as a robot that knows its encoders only from the datasheet.
    sensors.theta.noise_std: {uniform: [0.0, 1.0e-4]}   # rad
    sensors.L.noise_std: {uniform: [0.0, 5.0e-5]}       # m
    sensors.La.noise_std: {uniform: [0.0, 1.0e-4]}      # m
    sensors.x.noise_std: {uniform: [0.0, 5.0e-5]}       # m
    sensors.y.noise_std: {uniform: [0.0, 5.0e-5]}       # m
    seed: {integers: [0, 1000000]}                       # noise and rough-ground realisation
metrics: [apex_error_pct_mean, apex_error_pct_mean_hop3on, apex_error_pct_max, xdot_error_pct_abs_max_hop5on,
          L_rms_mm_mean, sat_share]
