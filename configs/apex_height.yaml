# frankctl's improved method for Fig. 4/5; the paper's method as printed: configs/paper/fig4_fig5.yaml.
# Improvements enabled here: full PFL (eps with the theta terms) instead of the reduced one, the
# L''''_ref feed-forward in v_L, planner.energy model_exact instead of eq. 7, re-planning at the
# measured touch-down, a 0.1 s reference start blend, theta0 = -4.2 deg (spec); and for an
# imperfect robot (docs/robustness.md) the model-based touch-down law for the commanded speed,
# RLS adaptation of the planner's targets, and the Kalman-gain estimator (the default); and for a
# compliant ground (docs/mujoco.md) the settled-foot re-plan and the touch-down speed in the RLS fit.
# Fig. 5 of the paper in simulation: apex-height tracking during forward hopping at 0.42 m/s.
# configs/apex_height_baseline.yaml is this file with the Fig. 2 baseline controller.
kind: apex_height
seed: 0
robot: frank.yaml               # controller's model; the plant uses the same (no mismatch)
controller:
  variant: full                 # full 2D PFL (eps with the theta terms); 'reduced' = paper Sec. IV
  rate_hz: 1000
  poles: {omega_n: 40.0, zeta: 1.0, p3: 100.0, p4: 100.0}
  t_blend_s: 0.1                # start blend absorbing the touch-down mismatch in Ldd, Lddd
  La_flight: 0.02               # SEA flight set-point [m]: room to retract in stance
touchdown:
  kind: model                   # theta_TD for the commanded apex speed; 'raibert' = paper eq. 6
  theta0_deg: -4.2              # eq. 6's theta0 and K seed the model law's search
  K: 0.3
  xdot_r: 0.42
adaptation:
  kind: rls                     # learn the hop map's bias (docs/robustness.md); 'none' = the paper
  touchdown_speed: true         # frankctl's: the fit also on the touch-down's leg speed, which the apex miss
                                # follows on a compliant ground (docs/mujoco.md); false = the target alone
planner:
  energy: model_exact           # frankctl's; symmetry: frankctl's derivation from eq. 7's assumptions;
                                # paper_eq7: the paper's printed formula
  replan_at_touchdown: true
  replan_settled_s: 0.03        # frankctl's: re-solve the thrust 30 ms after touch-down on the foot
                                # height measured 15-30 ms (a compliant ground's foot sinks and
                                # rebounds first); nothing changes on a rigid ground; 0 = off
initial: {y_apex: 0.62, xdot: 0.42}
commands:
  # apex commands that change from step to step, 0.60-0.66 m (hip height, ground at 0)
  h_apex: [0.62, 0.64, 0.61, 0.65, 0.63, 0.60, 0.66, 0.62, 0.64, 0.61,
           0.63, 0.65, 0.60, 0.62, 0.66, 0.61, 0.64, 0.63, 0.60, 0.65,
           0.62, 0.66, 0.61, 0.63, 0.64, 0.60, 0.65, 0.62, 0.61, 0.64,
           0.63, 0.62]
