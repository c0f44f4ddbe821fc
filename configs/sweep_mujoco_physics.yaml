# Physics frankctl's model does not have (docs/robustness.md, "On the MuJoCo plant"): apex-height
# control as shipped in apex_height.yaml, on the MuJoCo plant (plant.engine: mujoco, docs/mujoco.md),
# over ground contact stiffness and damping, ground friction 0.4-1.0, the boom's pivot height
# +-0.1 m, the boom's mass +-30 % and a current loop of finite bandwidth. The controller's model
# stays Table I's throughout: only the plant changes. 40 samples of 12 hops (about two minutes).
name: sweep_mujoco_physics
base: apex_height.yaml
set:
  - commands.hops=12
  - plant.engine=mujoco
random:
  samples: 40
  seed: 22
  draws:
    ground.stiffness_N_per_m: {uniform: [2.0e4, 2.0e5]}     # N/m (default 5e4)
    ground.damping_Ns_per_m: {uniform: [100.0, 400.0]}      # N s/m (default 200)
    plant.scale.ground_mu: {uniform: [0.5, 1.25]}           # x 0.8: friction 0.4-1.0
    plant.scale.y_pivot: {uniform: [0.8, 1.2]}              # x 0.50 m: pivot 0.40-0.60 m
    plant.scale.m_B: {uniform: [0.7, 1.3]}                  # boom mass +-30 %
    plant.current_bandwidth_hz: {uniform: [300.0, 3000.0]}  # first-order current loop [Hz]
metrics: [apex_error_pct_mean_hop3on, apex_error_pct_max, xdot_error_pct_abs_max_hop5on, sat_share]
