# System-identification excitation for FRANK: `frankctl sysid excite configs/sysid_excite.yaml`,
# then `frankctl sysid fit <run dir> --params configs/frank.yaml`. See docs/sysid.md.
# ~15 s of data: a bench chirp (gamma, k, b1, f1) and eight drops onto the leg (k, b2, f2, b3).
kind: sysid_excite
seed: 0
robot: frank.yaml            # the model the excitation servos use (feed-forward currents)
plant:
  scale: {}                  # simulation only: the simulated robot is robot x scale (e.g. k: 1.1)
rate_hz: 1000
velocity_cutoff_hz: 60       # the servos' rate estimate from encoder differences
sensors:
  # The encoders of docs/protocol.md (L 5 um, La 1 um, theta 17 bit) with some jitter on top.
  theta: {noise_std: 5.0e-5, resolution: 4.8e-5}
  L: {noise_std: 1.0e-5, resolution: 5.0e-6}
  La: {noise_std: 2.0e-6, resolution: 1.0e-6}
  x: {noise_std: 1.0e-4, resolution: 1.0e-5}
  y: {noise_std: 1.0e-4, resolution: 1.0e-5}
sim:
  substeps: 4
  y_min: 0.3                 # an episode ends early (robot caught) below this hip height [m]
  theta_max_deg: 25.0        # ... or beyond this leg angle
  gap_s: 1.0                 # time between episodes in the log
episodes:
  # Body clamped, leg hanging on its stop; SEA current chirp around a soft position servo.
  # La stays above -c_main, so the main spring never goes slack.
  - kind: bench
    duration_s: 3.0
    La_set: 0.05
    sea: {kp: 60.0, kd: 1.5}           # [A/m], [A s/m]
    sea_chirp: {amplitude_A: 2.0, f0_hz: 0.3, f1_hz: 12.0}
  # Released from rest (leg vertical) at a random hip height in the range, falls onto the leg,
  # bounces; SEA and hip chirps in flight and stance. The hip servo keeps the leg upright in
  # stance; the flight hip chirp stops before the predicted touch-down.
  - kind: drop
    repeat: 8
    duration_s: 1.5
    height: [0.60, 0.68]
    La_set: 0.05
    sea: {kp: 60.0, kd: 1.5}
    hip: {kp: 60.0, kd: 4.0}           # [A/rad], [A s/rad]
    sea_chirp_flight: {amplitude_A: 0.9, f0_hz: 2.0, f1_hz: 15.0}
    sea_chirp_stance: {amplitude_A: 1.5, f0_hz: 0.5, f1_hz: 12.0}
    hip_chirp_flight: {amplitude_A: 0.5, f0_hz: 2.0, f1_hz: 10.0}
    hip_chirp_stance: {amplitude_A: 1.0, f0_hz: 0.5, f1_hz: 8.0}
    hip_quiet_s: 0.08
