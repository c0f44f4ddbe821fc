# Step-length control as shipped in step_length.yaml, on the MuJoCo plant, over the same physics
# as configs/sweep_mujoco_physics.yaml (ground contact stiffness and damping, friction 0.4-1.0,
# pivot height +-0.1 m, boom mass +-30 %, a current loop of finite bandwidth); docs/robustness.md.
name: sweep_mujoco_physics_step
base: step_length.yaml
set:
  - commands.hops=13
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
metrics: [step_length_abs_error_mean, step_length_abs_error_max, sat_share]
