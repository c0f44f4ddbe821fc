"""The compiled noise fill draws what NumPy's Generator.standard_normal draws, from the same state.

The sweep's noisy points spent a third of their time drawing sensor noise with NumPy; numba's
port of the ziggurat is used instead, and every noisy run's results (tests/sim/test_golden.py's
realistic config) stay as they were only if these draws are the same numbers in the same order
and leave the generator where NumPy would.
"""
import numpy as np

from frankctl.sim.plant import fill_standard_normal


def test_compiled_fill_equals_numpy_and_shares_the_generator_state():
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    got, want = np.empty((300, 6)), np.empty((300, 6))
    for _ in range(3):  # consecutive blocks: the state carries over between the two paths
        fill_standard_normal(a, got)
        b.standard_normal(out=want)
        assert np.array_equal(got, want)
    # and NumPy continues from where the compiled fill left the shared state
    assert np.array_equal(a.standard_normal(1000), b.standard_normal(1000))
