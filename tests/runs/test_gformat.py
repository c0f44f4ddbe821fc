"""frankctl/gformat.py writes exactly what Python's '%.9g' % v writes, for every double.

The reference is Python's own correctly rounded formatter (CPython's dtoa), which shares no
code with the compiled one. The adversarial values sit where double arithmetic cannot decide
the 9th digit (ties, near-ties, neighbours of powers of ten): a formatter that trusted its
double arithmetic there would print a wrong digit, and these tests would show which."""
from __future__ import annotations

import numpy as np
import pytest

from frankctl import gformat
from frankctl.gformat import BlockFormatter, format_block, parse_g


def python_rows(x: np.ndarray, prec: int = 9) -> bytes:
    f = f"%.{prec}g"
    return "".join(",".join(f % v for v in row) + "\n" for row in x.tolist()).encode()


def assert_same(values, prec: int = 9, ncol: int = 1) -> None:
    x = np.asarray(values, dtype=np.float64).reshape(-1, ncol)
    got, want = format_block(x, prec), python_rows(x, prec)
    if got != want:  # name the first number that differs
        for v in x.ravel():
            g, w = format_block(np.array([[v]]), prec), (f"%.{prec}g" % v + "\n").encode()
            assert g == w, f"{v!r}: compiled {g!r}, Python {w!r}"
        assert got == want


def random_doubles(rng, n: int) -> np.ndarray:
    """Every bit pattern equally likely: all exponents, subnormals, nan and inf included."""
    return rng.integers(np.iinfo(np.int64).min, np.iinfo(np.int64).max, n, dtype=np.int64,
                        endpoint=True).view(np.float64)


def test_two_million_random_doubles_of_every_magnitude():
    rng = np.random.default_rng(20261216)
    assert_same(random_doubles(rng, 1_000_000), ncol=25)
    # magnitudes a trace holds: log-uniform over 1e-30..1e30, both signs
    mags = 10.0 ** rng.uniform(-30, 30, 1_000_000) * rng.choice([-1.0, 1.0], 1_000_000)
    assert_same(mags, ncol=20)


@pytest.mark.parametrize("prec", [1, 2, 6, 10, 12])
def test_other_precisions(prec):
    rng = np.random.default_rng(prec)
    assert_same(random_doubles(rng, 100_000), prec, ncol=10)
    assert_same(10.0 ** rng.uniform(-12, 15, 100_000), prec, ncol=10)
    assert_same(adversarial(prec), prec)


def adversarial(prec: int = 9) -> np.ndarray:
    rng = np.random.default_rng(7)
    vals = [0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
            2.225073858507201e-308, 1.7976931348623157e308, -1.7976931348623157e308,
            123456789.5, 123456788.5, 999999999.5, 99999999.95, 9.9999999995e-5, 9.99999999949e-5,
            9.9999999995e-5 * (1 + 2e-16), 0.0001, 0.00001, 1e9, 1e8, 1e-4, 1e-5, 0.5, 1.5, 2.5,
            1e21, 1e22, 1e23, 123456789012.0, 2.0 ** 53, 2.0 ** 53 + 2, 0.1, 0.2, 0.3]
    # exact decimal ties at the (prec+1)th digit, and the doubles either side of them
    for e in range(-320, 300, 3):
        for m in rng.integers(10 ** prec, 10 ** (prec + 1), 3):
            m = int(m) // 10 * 10 + 5
            v = float(f"{m}e{e - prec}")
            vals += [v, np.nextafter(v, np.inf), np.nextafter(v, -np.inf)]
    # every power of ten and its neighbours; and 9.99..95 x 10^e, where the decade is in doubt
    for e in range(-323, 309):
        for v in (float(f"1e{e}"), float(f"{'9' * prec}5e{e - prec}")):
            vals += [v, np.nextafter(v, np.inf), np.nextafter(v, -np.inf)]
    # doubles that are exact ties in binary: k + 0.5 with prec digits before the point
    vals += [k + 0.5 for k in rng.integers(10 ** (prec - 1), 10 ** prec, 200)]
    # random subnormals
    vals += list(rng.integers(1, 2 ** 52, 500, dtype=np.int64).view(np.float64))
    vals = np.array(vals, dtype=np.float64)
    return np.concatenate([vals, -vals])


def test_adversarial_values_round_like_python():
    assert_same(adversarial(9))


def test_ties_take_the_correctly_rounded_path():
    """The compiled loop hands ties back rather than rounding them itself; the band catches
    both an exact tie and the doubles next to one."""
    x = np.array([[123456789.5, 1.0, np.nextafter(123456789.5, 0.0), 2.0]])
    out = np.empty(200, np.uint8)
    pos, k = gformat._format_into(x, 9, out, 0, 0)
    assert k == 0 and pos == 0
    assert format_block(x) == b"123456790,1,123456789,2\n"


def test_blocks_reuse_one_buffer_and_match_savetxt():
    import io

    rng = np.random.default_rng(1)
    f = BlockFormatter(9)
    for n in (1, 7, 300, 2, 5000):
        rows = rng.standard_normal((n, 30)) * 10.0 ** rng.integers(-12, 12, (n, 30))
        rows[0, :4] = np.nan, -0.0, np.inf, 123456789.5
        want = io.StringIO()
        np.savetxt(want, rows, fmt="%.9g", delimiter=",")
        assert bytes(f.format(rows)) == want.getvalue().encode()
    assert bytes(f.format(np.array([1.0, 2.5]))) == b"1\n2.5\n"  # 1-D: one column, as savetxt
    assert bytes(f.format(np.zeros((0, 3)))) == b""


def test_parse_g_takes_only_what_the_compiled_path_writes():
    assert parse_g("%.9g") == 9 and parse_g("%.12g") == 12
    assert parse_g("%.13g") is None and parse_g("%.9e") is None and parse_g("%9g") is None
    with pytest.raises(ValueError, match="prec must be 1..12"):
        BlockFormatter(13)


def fallbacks(x: np.ndarray, prec: int = 9) -> int:
    """How many numbers of x the compiled loop hands back to Python's formatter."""
    x = x.reshape(-1, 1)
    out, pos, k, n = np.empty(x.size * 21, np.uint8), 0, 0, 0
    while True:
        pos, k = gformat._format_into(x, prec, out, pos, k)
        if k >= x.size:
            return n
        n, k = n + 1, k + 1


def test_python_formats_about_two_numbers_in_a_million():
    """docs/run-format.md: ~2 in a million random numbers fall back (measured 1.5 and 2.0 per
    million on 4e6 log-uniform and random-bit doubles); the bound is 3x that."""
    rng = np.random.default_rng(11)
    x = 10.0 ** rng.uniform(-30, 30, 2_000_000)
    assert fallbacks(x) <= 3 * 2.0 * 2
