"""The simulated encoders: a delay of d ticks shifts the signal by exactly d; quantisation rounds
to the resolution; the contact switch's debounce holds its flag until the switch has read the
other state on debounce + 1 consecutive samples. Driven through the plant's own sample_sensors
with a scripted plant state."""
import numpy as np
import pytest

from frankctl.layout import M_CONTACT, M_L, M_LA, M_LEN, M_TH, M_X, M_Y
from frankctl.model.hybrid import FLIGHT, STANCE
from frankctl.params import RobotParams
from frankctl.sim import plant as pl

P = RobotParams().to_array()
CHANNELS = (M_TH, M_L, M_LA, M_X, M_Y, M_CONTACT)  # the order of the sensor config's channels


def _truth(k):
    """A stance state that differs at every tick k (foot at the origin)."""
    th, L, La = 0.01 * np.sin(0.3 * k), 0.5 - 1e-4 * k, 0.02 + 3e-5 * k
    return np.array([th, L, La, 0.0, 0.0, 0.0])


def _sample_sequence(delays, resolution=0.0, n=40, contact_flip=None, debounce=0, stance_at=None):
    sc = np.zeros(pl.SC_LEN)
    sc[pl.SC_DEBOUNCE] = debounce
    for c, d in enumerate(delays):
        sc[pl.SC_DELAY + c] = d
        if c < 5:
            sc[pl.SC_RES + c] = resolution
    ps = np.zeros(pl.PS_LEN)
    ring = np.zeros((pl.RING, pl.N_CH))
    noise = np.zeros(pl.N_CH)
    truth, meas = [], []
    m = np.zeros(M_LEN)  # carried from sample to sample, as every robot does
    m[M_CONTACT] = 1.0 if stance_at is None or stance_at(0) else 0.0
    for k in range(n):
        stance = stance_at(k) if stance_at else (contact_flip is None or k < contact_flip)
        X = _truth(k)
        ps[pl.PS_PHASE] = STANCE if stance else FLIGHT
        if stance:
            ps[pl.PS_XS:pl.PS_XS + 6] = X
        else:
            x, y = X[1] * np.sin(X[0]), X[1] * np.cos(X[0])
            ps[pl.PS_XF:pl.PS_XF + 8] = [x, y, X[0], X[2], 0, 0, 0, 0]
        th, L, La, x, y, *_ = pl.true_outputs(ps, P)
        truth.append((th, L, La, x, y, 1.0 if stance else 0.0))
        pl.sample_sensors(ps, sc, ring, noise, P, m)
        meas.append([m[i] for i in CHANNELS])
    return np.array(truth), np.array(meas)


@pytest.mark.parametrize("delays", [(0, 0, 0, 0, 0, 0), (1, 2, 3, 4, 5, 6), (7, 0, 31, 1, 2, 3)])
def test_a_delay_of_d_ticks_shifts_each_channel_by_exactly_d(delays):
    truth, meas = _sample_sequence(delays, n=60)
    for c, d in enumerate(delays):
        # before d samples exist, the oldest one is held
        want = np.concatenate([np.full(d, truth[0, c]), truth[:len(truth) - d, c]])
        np.testing.assert_array_equal(meas[:, c], want, err_msg=f"channel {c}, delay {d}")


def test_contact_channel_is_delayed_like_the_encoders():
    truth, meas = _sample_sequence((0, 0, 0, 0, 0, 3), n=30, contact_flip=12)
    assert list(np.flatnonzero(np.diff(truth[:, 5]))) == [11]
    assert list(np.flatnonzero(np.diff(meas[:, 5]))) == [14]


@pytest.mark.parametrize("res", [1e-5, 2.5e-4, 1e-3])
def test_quantisation_rounds_to_the_nearest_step(res):
    truth, meas = _sample_sequence((0,) * 6, resolution=res, n=40)
    for c in range(5):
        q = meas[:, c] / res
        np.testing.assert_allclose(q, np.round(q), atol=1e-6)       # multiples of the resolution
        assert np.max(np.abs(meas[:, c] - truth[:, c])) <= 0.5 * res * (1 + 1e-9)  # the nearest one
    # the signals vary by less than a step over a few ticks, so quantisation must show
    assert np.any(meas[:, :5] != truth[:, :5])
    np.testing.assert_array_equal(meas[:, 5], truth[:, 5])  # contact is a bit, never quantised


def test_zero_resolution_means_no_quantisation():
    truth, meas = _sample_sequence((0,) * 6, resolution=0.0, n=20)
    np.testing.assert_array_equal(meas, truth)


@pytest.mark.parametrize("delay, debounce", [(0, 0), (0, 2), (3, 4), (1, 30)])
def test_a_clean_contact_edge_is_late_by_delay_plus_debounce(delay, debounce):
    truth, meas = _sample_sequence((0,) * 5 + (delay,), n=60, contact_flip=12, debounce=debounce)
    assert list(np.flatnonzero(np.diff(meas[:, 5]))) == [11 + delay + debounce]


def test_the_debounce_ignores_chatter_shorter_than_it():
    # flight, then a 2-sample bounce, flight again, then a real touch-down at 20
    def stance_at(k):
        return k in (8, 9) or k >= 20
    _, meas = _sample_sequence((0,) * 6, n=40, debounce=2, stance_at=stance_at)
    assert list(np.flatnonzero(np.diff(meas[:, 5]))) == [21]  # the bounce never shows
    _, meas = _sample_sequence((0,) * 6, n=40, debounce=1, stance_at=stance_at)
    assert list(np.flatnonzero(np.diff(meas[:, 5]))) == [8, 10, 20]  # a 1-tick debounce passes it
