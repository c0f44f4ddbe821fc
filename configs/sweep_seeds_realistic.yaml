# How typical is the realistic config's shipped seed? The same robot, commands and noise levels
# under 16 noise and rough-ground realisations (experiment seeds 0-15; the config ships seed 1).
# Its precision goals (apex error from hop 3 < 0.8 %, apex speed error from hop 5 < 3 %) are
# judged over these, not over one draw (docs/robustness.md). 16 points of 40 hops, ~10 s.
name: sweep_seeds_realistic
base: apex_height_realistic.yaml
seeds: {count: 16, start: 0}
metrics: [apex_error_pct_mean_hop3on, xdot_error_pct_abs_max_hop5on, xdot_error_pct_abs_mean_hop5on,
          apex_error_pct_mean, apex_error_pct_max]
