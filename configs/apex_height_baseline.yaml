# frankctl's improved method for the Fig. 2 baseline; the paper's method as printed (a PID on the
# apex error alone): configs/paper/fig2_vertical.yaml, fig2_forward.yaml. Improvements enabled
# here: a feed-forward from the commanded apex (K_h) and gains tuned on this experiment.
# configs/apex_height.yaml with the paper's Fig. 2 baseline instead of PFL: a fixed SEA thrust
# profile whose amplitude is set step to step by PI on the apex error (docs/model.md).
kind: apex_height
seed: 0
robot: frank.yaml               # controller's model; the plant uses the same (no mismatch)
controller:
  kind: baseline                # everything else as in apex_height.yaml
  baseline: {A0: 2.0, h0: 0.63, K_h: 150.0, Kp: 30.0, Ki: 5.0}
  variant: full                 # full 2D PFL (eps with the theta terms); 'reduced' = paper Sec. IV
  rate_hz: 1000
  poles: {omega_n: 40.0, zeta: 1.0, p3: 100.0, p4: 100.0}
  t_blend_s: 0.1                # start blend absorbing the touch-down mismatch in Ldd, Lddd
  La_flight: 0.02               # SEA flight set-point [m]: room to retract in stance
# the baseline has no stance model, so the model-based touch-down law and the adaptation of
# apex_height.yaml are not for it: eq. 6 and its own step-to-step PI
touchdown: {kind: raibert, theta0_deg: -4.2, K: 0.3, xdot_r: 0.42}
adaptation: {kind: none}
planner:
  energy: model_exact           # frankctl's; symmetry: frankctl's derivation from eq. 7's assumptions;
                                # paper_eq7: the paper's printed formula
  replan_at_touchdown: true
initial: {y_apex: 0.62, xdot: 0.42}
commands:
  # apex commands that change from step to step, 0.60-0.66 m (hip height, ground at 0)
  h_apex: [0.62, 0.64, 0.61, 0.65, 0.63, 0.60, 0.66, 0.62, 0.64, 0.61,
           0.63, 0.65, 0.60, 0.62, 0.66, 0.61, 0.64, 0.63, 0.60, 0.65,
           0.62, 0.66, 0.61, 0.63, 0.64, 0.60, 0.65, 0.62, 0.61, 0.64,
           0.63, 0.62]
