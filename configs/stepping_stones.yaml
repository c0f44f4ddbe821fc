# The foothold task on stepping stones (issue 25): `frankctl simulate configs/stepping_stones.yaml`.
# A seeded course of 20 stones 6 cm wide, gaps 5-20 cm, heights uniform in +-5 cm (9 % of L0),
# after a start platform; the planner picks each stance's policy (paper Sec. V's step-length
# planner) for the step to the next foothold: the stone whose centre is nearest one nominal
# step of 0.22 m ahead (experiments/foothold.py). frankctl's: the terrain, the foothold rule,
# planner.terrain: sighted (the flight planned down to the target's height), planner.horizon.
# The paper's planner on the same course: --set planner.terrain=blind --set planner.horizon=1.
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
commands:
  foothold_step: 0.20
  foothold_step_range: [0.12, 0.30]
terrain:
  kind: random_stones
  n: 20
  start_m: 0.15
  width_m: 0.06
  gap_min_m: 0.05
  gap_max_m: 0.20
  height: 0.05
