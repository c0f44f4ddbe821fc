# The viable set of FRANK's hop map (issue 25): `frankctl viability configs/viability.yaml --out DIR`.
# model frank_template: FRANK's boom-reduced hip mass M_h and weight W_h, spring k and leg L0
# (configs/frank.yaml) on a massless leg, thrust idealised as an energy dE put into the spring at
# the deepest compression (frankctl's template, not the full plant: no leg mass, servo, friction).
# Steps: flat, a step up and a step down of 5 cm (9 % of L0) at every hop.
robot: frank.yaml
viability:
  model: frank_template
  h_apex: {lo: 0.56, hi: 0.75, n: 20}
  xdot: {lo: 0.05, hi: 1.0, n: 20}
  theta_td_deg: {lo: -30.0, hi: 5.0, n: 36}
  dE_J: {lo: -6.0, hi: 6.0, n: 7}
  steps: [0.0, 0.05, -0.05]
