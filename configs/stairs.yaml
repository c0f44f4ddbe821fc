# The foothold task up stairs (issue 25): `frankctl simulate configs/stairs.yaml --no-trace`.
# After a start platform to x = 0.15 m, 10 treads 0.22 m long, each 2 cm (3.7 % of L0) above the
# last; the footholds are the treads' centres (every stone shorter than 1 m; the top tread goes
# on and is not one). frankctl's: the terrain and planner.terrain: sighted (each flight planned
# down to the next tread's height); the paper's planner: --set planner.terrain=blind.
kind: foothold
seed: 0
robot: frank.yaml
controller:
  variant: full
  rate_hz: 1000
  poles: {omega_n: 40.0, zeta: 1.0, p3: 100.0, p4: 100.0}
  t_blend_s: 0.1
  La_flight: 0.02
touchdown: {theta0_deg: -3.0, K: 0.3, xdot_r: 0.4}
planner: {replan_at_touchdown: true, terrain: sighted, horizon: 1}
initial: {y_apex: 0.62, xdot: 0.4}
commands: {}
terrain:
  kind: stairs
  n: 11
  start_m: 0.15
  width_m: 0.22
  height: 0.02
