"""Units of the precision work: Kalman gains against the Riccati equation, the adaptation channels."""
import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from frankctl.control.adaptation import Adaptation, IntegralChannel, RLSChannel, RLSTouchdownChannel
from frankctl.estimation import kalman_gains


@pytest.mark.parametrize("meas_std, accel_std", [(5e-5, 3.0), (2e-4, 2.0), (3e-4, 1.0), (1e-5, 10.0)])
def test_kalman_gains_are_the_riccati_steady_state(meas_std, accel_std):
    # independent reference: the filter Riccati equation of a position/velocity pair driven by
    # piecewise-constant white acceleration, measured in position (Bar-Shalom's model)
    dt = 1e-3
    F = np.array([[1.0, dt], [0.0, 1.0]])
    G = np.array([[0.5 * dt * dt], [dt]])
    Q = accel_std ** 2 * G @ G.T
    H = np.array([[1.0, 0.0]])
    R = np.array([[meas_std ** 2]])
    P = solve_discrete_are(F.T, H.T, Q, R)  # predicted covariance
    K = P @ H.T / (H @ P @ H.T + R)
    alpha, beta = kalman_gains(meas_std, accel_std, dt)
    assert alpha == pytest.approx(K[0, 0], rel=1e-6)
    assert beta == pytest.approx(K[1, 0] * dt, rel=1e-6)


def test_an_exact_sensor_gets_the_dead_beat_gains():
    assert kalman_gains(0.0, 3.0, 1e-3) == (1.0, 1.0)


def _hop_map(target):
    return 0.004 + 0.93 * target  # a robot that lands 7 % short of a plan, plus 4 mm


@pytest.mark.parametrize("channel", [IntegralChannel(gain=0.6, max_correction=0.1),
                                     RLSChannel(forgetting=0.9, max_correction=0.1)])
def test_channels_learn_an_affine_hop_map(channel):
    rng = np.random.default_rng(0)
    cmds = rng.uniform(0.60, 0.66, 40)
    errs = []
    for c in cmds:
        t = channel.target(c)
        achieved = _hop_map(t)
        channel.record(c, achieved, t)
        errs.append(abs(achieved - c))
    # measured: integral 2.0 mm (it lags a bias that moves with the command), rls 2e-6 m
    tol = 5e-3 if isinstance(channel, IntegralChannel) else 1e-5
    assert max(errs[-10:]) < tol
    assert errs[0] > 0.03  # the map really was off


def test_touchdown_speed_channel_learns_a_map_that_follows_the_landing():
    # a robot whose apex also follows the leg's touch-down speed z, by -1 mm per m/s (the size
    # measured on the MuJoCo plant); z scatters by 0.15 m/s from hop to hop, as there
    rng = np.random.default_rng(1)
    rls, rls3 = RLSChannel(forgetting=0.9, max_correction=0.1), RLSTouchdownChannel(forgetting=0.9, max_correction=0.1)
    errs = {"rls": [], "rls3": []}
    for c, z in zip(rng.uniform(0.60, 0.66, 60), rng.normal(-1.34, 0.15, 60)):
        for name, ch in (("rls", rls), ("rls3", rls3)):
            t = ch.target(c) if name == "rls" else ch.target(c, z)
            achieved = _hop_map(t) - 1e-3 * z
            ch.record(c, achieved, t) if name == "rls" else ch.record(c, achieved, t, z)
            errs[name].append(abs(achieved - c))
    # measured over the last 20 hops: the two-parameter fit keeps 0.12 mm (mean) of the landing's
    # scatter, this one 1.0e-6 m at most
    assert np.mean(errs["rls"][-20:]) > 4e-5
    assert max(errs["rls3"][-20:]) < 3e-6
    assert rls3.theta[2] == pytest.approx(-1e-3, rel=1e-3)


def test_touchdown_speed_channel_without_a_landing_uses_the_last_one():
    ch = RLSTouchdownChannel(forgetting=0.9, max_correction=0.1, theta=np.array([0.0, 1.0, -1e-3]))
    ch.target(0.62, -1.2)   # the origins: z = -1.2 m/s is no correction
    assert ch.target(0.63, -1.4) == pytest.approx(0.63 - 2e-4)
    assert ch.target(0.63) == pytest.approx(0.63 - 2e-4)  # a flight plan, before its touch-down


def test_corrections_are_clipped():
    ch = IntegralChannel(gain=1.0, max_correction=0.01)
    for _ in range(5):
        ch.record(0.63, 0.53, ch.target(0.63))
    assert ch.correction == pytest.approx(0.01)
    r = RLSChannel(forgetting=0.9, max_correction=0.01)
    for c in (0.60, 0.66, 0.62, 0.64):
        r.record(c, 0.5 * r.target(c), r.target(c))
    assert abs(r.target(0.63) - 0.63) <= 0.01 + 1e-15


def test_none_is_the_identity_and_nan_is_not_learnt():
    a = Adaptation("none", 0.6, 0.9, {"h": 0.03})
    assert a.target("h", 0.63) == 0.63
    b = Adaptation("integral", 0.6, 0.9, {"h": 0.03})
    b.record("h", 0.63, math.nan, 0.63)
    assert b.target("h", 0.63) == 0.63


def test_estimator_gains_come_from_the_datasheet_never_from_the_plants_noise():
    from frankctl.config.schema import DATASHEET_MEAS_STD
    from frankctl.build import estimator_gains
    from tests.conftest import load

    # the plant's noise doubled and zeroed: the estimator's gains do not move
    quiet = load("apex_height_realistic.yaml", "sensors.theta.noise_std=0", "sensors.L.noise_std=0")
    loud = load("apex_height_realistic.yaml", "sensors.theta.noise_std=4e-4", "sensors.L.noise_std=1e-4")
    assert estimator_gains(quiet) == estimator_gains(loud)
    alphas, betas = estimator_gains(loud)
    assert (alphas[0], betas[0]) == pytest.approx(kalman_gains(DATASHEET_MEAS_STD["theta"], 2.0, 1e-3))
    # set by hand per channel
    cfg = load("apex_height_realistic.yaml", "estimator.meas_std.L=1e-3")
    alphas, betas = estimator_gains(cfg)
    assert (alphas[1], betas[1]) == pytest.approx(kalman_gains(1e-3, 3.0, 1e-3))
    # null: told the simulated sensor's noise and quantisation step^2/12
    told = load("apex_height_realistic.yaml", "estimator.meas_std.theta=null")
    s = told.sensors
    want_theta = kalman_gains(math.hypot(s.theta.noise_std, s.theta.resolution / math.sqrt(12)), 2.0, 1e-3)
    assert estimator_gains(told)[0][0] == pytest.approx(want_theta[0])
    # hand-set gains everywhere with alpha_beta; refused with kalman
    ab = load("apex_height_realistic.yaml", "estimator={kind: alpha_beta, alpha: 0.5, beta: 0.08}")
    assert estimator_gains(ab) == ([0.5] * 5, [0.08] * 5)
    from frankctl.userfiles import ConfigError
    with pytest.raises(ConfigError, match="estimator.alpha"):
        load("apex_height_realistic.yaml", "estimator.alpha=0.5")
