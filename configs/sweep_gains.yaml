# PFL pole placement study on the Fig. 5 apex-height experiment (32 hops, 9 points).
# The dominant pair (omega_n, zeta) sets how fast L tracks L_ref in stance; the fast reals stay.
# A 5 % spring and body-mass mismatch is set on every point so that the gains have something to
# reject: with the exact model every choice tracks to a few hundredths of a percent.
name: sweep_gains
base: apex_height.yaml
set:
  - "plant.scale={k: 1.05, m_s: 0.95}"
  # made before adaptation.touchdown_speed (docs/mujoco.md); pinned off so the committed points stay
  # what this spec runs, until the sweep is re-run with it
  - adaptation.touchdown_speed=false
grid:
  controller.poles.omega_n: [25.0, 40.0, 60.0]
  controller.poles.zeta: [0.7, 1.0, 1.4]
metrics: [apex_error_pct_mean, L_rms_mm_mean, u_peak_max, sat_share]
