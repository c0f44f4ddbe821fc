# The foothold task on rough ground (issue 25): `frankctl simulate configs/rough_ground.yaml`.
# After a start platform to x = 0.15 m, 10 touching treads 0.20 m long at heights uniform in
# +-terrain.height (a fraction of L0: units L0; 0.10 = +-5.4 cm), then a level end platform; the
# footholds are the treads' centres. A foot that meets a higher tread below its top strikes its
# riser and falls. The roughness sweep (benchmarks/roughness_sweep.py, docs/terrain.md) sets
# terrain.height from 0 to 0.15 (15 % of L0) and the seed draws the ground. frankctl's: the
# terrain, planner.terrain: sighted, planner.horizon 2 (the look-ahead); the paper's planner on
# the same ground: --set planner.terrain=blind --set planner.horizon=1.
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
planner: {replan_at_touchdown: true, terrain: sighted, horizon: 2}
initial: {y_apex: 0.62, xdot: 0.4}
commands: {}
terrain:
  kind: random_heights
  units: L0
  n: 10
  start_m: 0.15
  width_m: 0.20
  height: 0.10
