# Step-length control as shipped in step_length.yaml but for the feedback ramp (60 ms), on the MuJoCo plant, over the same physics
# as configs/sweep_mujoco_physics.yaml (ground contact stiffness and damping, friction 0.4-1.0,
# pivot height +-0.1 m, boom mass +-30 %, a current loop of finite bandwidth); docs/robustness.md.
name: sweep_mujoco_physics_step
base: step_length.yaml
set:
  - commands.hops=13
  - plant.engine=mujoco
  # made before the step configs' 100 ms feedback ramp (docs/mujoco.md); pinned at the 60 ms it ran
  # with so the committed points stay what this spec runs, until the sweep is re-run with it
  - controller.feedback_ramp_s=0.06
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
