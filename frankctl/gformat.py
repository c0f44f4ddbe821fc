"""printf ``%.Pg`` of float64 blocks, compiled: the bytes Python's ``'%.9g' % v`` writes, faster.

trace.csv is 1.4 million numbers per 100 hops; Python's ``%`` formats them at about 200 ns
each, more than the simulation costs. :func:`format_block` writes a 2-D block as CSV rows
(``np.savetxt(fmt="%.Pg", delimiter=",")``'s bytes) in compiled code that releases the GIL.

Correct rounding without big integers: each number is scaled to P digits in double precision
(one to three roundings, relative error below 3.4e-16) and rounded to the nearest integer.
Where the scaled value lies within a safety band of 2^-49 (relative, 5x the error bound) of a
half, the double arithmetic cannot decide the digit, so that number alone goes to Python's
correctly rounded formatter: about 4 numbers in a million at P = 9 (exact ties such as
123456789.5 are always among them). The output is therefore byte-equal to Python's for every
double, and tests/runs/test_gformat.py checks that on millions of them.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# Fast path for P = 1..MAX_FAST_PRECISION: above it the band (10^P * 2^-49) stops being small
# against a half and most numbers would fall back.
MAX_FAST_PRECISION = 12
# Longest number written: "-1.23456789012e-308" at P = 12, plus its separator.
_MAX_NUMBER_BYTES = MAX_FAST_PRECISION + 9
_BAND = 2.0 ** -49  # relative half-width of the fall-back band around .5 (see module docstring)

# Correctly rounded powers of ten (Python's float("1e..") parses exactly); index k + 330.
_P10_OFFSET = 330
_P10 = np.array([float(f"1e{k}") for k in range(-_P10_OFFSET, 310)])
_TWO64 = 2.0 ** 64


@njit(cache=True, inline="always")
def _scale(a, k):
    """a * 10**k for a > 0 in at most three correctly rounded operations (exact powers up to
    10**22; a subnormal or tiny a is brought up by 1e100 first so the power stays finite)."""
    if 0 <= k <= 22:
        return a * _P10[k + _P10_OFFSET]
    if -22 <= k < 0:
        return a / _P10[-k + _P10_OFFSET]
    if k > 300:
        return (a * 1e100) * _P10[k - 100 + _P10_OFFSET]
    return a * _P10[k + _P10_OFFSET]


@njit(cache=True, inline="always")
def _decimal_exponent_estimate(a):
    """floor(log10(a)) or one less, from the binary exponent (a > 0, finite)."""
    bits = np.float64(a).view(np.int64)
    biased = (bits >> 52) & 0x7FF
    if biased == 0:  # subnormal: normalise exactly by 2**64
        bits = np.float64(a * _TWO64).view(np.int64)
        e2 = ((bits >> 52) & 0x7FF) - 1023 - 64
    else:
        e2 = biased - 1023
    # floor(e2 * log10(2)) for |e2| < 1100; true floor(log10 a) is this or one more
    return (e2 * 78913) >> 18


_PAIRS = np.frombuffer("".join(f"{i:02d}" for i in range(100)).encode(), np.uint8).copy()


@njit(cache=True, nogil=True)
def _format_into(x, prec, out, pos, k0):
    """Write numbers k0.. of the C-ordered 2-D block ``x`` (each followed by ',' or, after the
    last column, '\\n') into ``out`` from ``pos``. Returns (pos, k): k == x.size when done, else
    the index of a number the double arithmetic cannot round with certainty; the caller writes
    that one (and its separator) and calls again from k + 1."""
    flat = x.ravel()
    ncol = x.shape[1]
    n = flat.size
    top = _P10[prec + _P10_OFFSET]       # 10**P
    bottom = _P10[prec - 1 + _P10_OFFSET]  # 10**(P-1)
    itop = np.uint64(top)
    ten = np.uint64(10)
    hundred = np.uint64(100)
    k = k0
    col = k0 % ncol
    while k < n:
        v = flat[k]
        if v != v:
            out[pos] = 110; out[pos + 1] = 97; out[pos + 2] = 110  # nan (Python drops its sign)
            pos += 3
        elif v == 0.0:
            if math.copysign(1.0, v) < 0.0:
                out[pos] = 45
                pos += 1
            out[pos] = 48
            pos += 1
        else:
            neg = v < 0.0
            a = -v if neg else v
            if neg:
                out[pos] = 45
                pos += 1
            if a == np.inf:
                out[pos] = 105; out[pos + 1] = 110; out[pos + 2] = 102  # inf
                pos += 3
            else:
                e = _decimal_exponent_estimate(a)
                e += 1 if a >= _P10[e + 1 + _P10_OFFSET] else 0  # a compare, not a second scaling
                s = _scale(a, prec - 1 - e)
                if s >= top:  # the table's powers beyond 1e22 are rounded: a near-miss
                    e += 1
                    s = _scale(a, prec - 1 - e)
                elif s < bottom:
                    e -= 1
                    s = _scale(a, prec - 1 - e)
                fl = math.floor(s)
                if abs(s - fl - 0.5) <= s * _BAND:
                    # the digit is in doubt: hand this number back (its sign with it)
                    if neg:
                        pos -= 1
                    return pos, k
                d = np.uint64(fl) + np.uint64(1 if s - fl > 0.5 else 0)
                if d >= itop:  # 9.99999999x rounded up, or scaled down to exactly 10**P
                    d //= ten
                    e += 1
                nd = prec  # significant digits kept: trailing zeros go
                while nd > 1 and d % ten == 0:
                    d //= ten
                    nd -= 1
                # layout: nd digits of d ending at out[end - 1], a point after the first ip
                # of them (none when ip >= nd), zeros before or after in the fixed forms
                expo = not (-4 <= e < prec)
                if expo:
                    ip = 1
                elif e < 0:  # 0.000ddd
                    out[pos] = 48; out[pos + 1] = 46
                    for i in range(-e - 1):
                        out[pos + 2 + i] = 48
                    pos += 1 - e
                    ip = nd
                else:
                    ip = e + 1
                    for i in range(nd, ip):  # an integer's own zeros: 12300
                        out[pos + i] = 48
                frac = nd - ip
                end = pos + nd + (1 if frac > 0 else 0)
                p = end
                while frac >= 2:
                    r = d % hundred
                    d //= hundred
                    out[p - 1] = _PAIRS[2 * r + 1]
                    out[p - 2] = _PAIRS[2 * r]
                    p -= 2
                    frac -= 2
                if frac == 1:
                    out[p - 1] = 48 + d % ten
                    d //= ten
                    p -= 1
                if nd > ip:
                    out[p - 1] = 46
                    p -= 1
                m = min(ip, nd)
                while m >= 2:
                    r = d % hundred
                    d //= hundred
                    out[p - 1] = _PAIRS[2 * r + 1]
                    out[p - 2] = _PAIRS[2 * r]
                    p -= 2
                    m -= 2
                if m == 1:
                    out[p - 1] = 48 + d
                pos = max(end, pos + ip) if not expo else end
                if expo:
                    out[pos] = 101  # e
                    if e < 0:
                        out[pos + 1] = 45
                        e = -e
                    else:
                        out[pos + 1] = 43
                    pos += 2
                    if e >= 100:
                        out[pos] = 48 + e // 100
                        pos += 1
                    out[pos] = 48 + (e // 10) % 10
                    out[pos + 1] = 48 + e % 10
                    pos += 2
        col += 1
        if col == ncol:
            out[pos] = 10
            col = 0
        else:
            out[pos] = 44
        pos += 1
        k += 1
    return pos, k


def parse_g(fmt: str) -> int | None:
    """P of a '%.Pg' format the compiled path writes, else None (the caller formats in Python)."""
    if fmt.startswith("%.") and fmt.endswith("g") and fmt[2:-1].isdigit():
        p = int(fmt[2:-1])
        if 1 <= p <= MAX_FAST_PRECISION:
            return p
    return None


class BlockFormatter:
    """Formats blocks into one output buffer it keeps (grown as needed), so a stream of small
    blocks allocates nothing per block. The memoryview :meth:`format` returns is valid until
    the next call."""

    def __init__(self, prec: int = 9):
        if not 1 <= prec <= MAX_FAST_PRECISION:
            raise ValueError(f"prec must be 1..{MAX_FAST_PRECISION}, got {prec}")
        self.prec = prec
        self._out = np.empty(0, np.uint8)

    def format(self, rows: np.ndarray) -> memoryview:
        """CSV bytes of a 2-D block: each number as ``'%.{prec}g' % v`` writes it, ',' between
        columns and '\\n' after each row (np.savetxt(fmt=f"%.{prec}g", delimiter=",")'s bytes;
        a 1-D array is one column, as savetxt reads it). Releases the GIL while formatting."""
        x = np.ascontiguousarray(rows, dtype=np.float64)
        if x.ndim == 1:
            x = x[:, None]
        if x.size == 0:
            return memoryview(b"")
        need = x.size * _MAX_NUMBER_BYTES
        if len(self._out) < need:
            self._out = np.empty(max(need, 2 * len(self._out)), np.uint8)
        out = self._out
        pos, k = _format_into(x, self.prec, out, 0, 0)
        if k < x.size:  # numbers the double arithmetic could not round: Python's formatter
            flat, ncol, fmt = x.ravel(), x.shape[1], f"%.{self.prec}g"
            while k < x.size:
                b = (fmt % float(flat[k])).encode() + (b"\n" if (k + 1) % ncol == 0 else b",")
                out[pos:pos + len(b)] = np.frombuffer(b, np.uint8)
                pos, k = _format_into(x, self.prec, out, pos + len(b), k + 1)
        return memoryview(out)[:pos]


def format_block(rows: np.ndarray, prec: int = 9) -> bytes:
    """:meth:`BlockFormatter.format` of one block, as bytes."""
    return bytes(BlockFormatter(prec).format(rows))


def warm() -> None:
    """Compile (or load from numba's cache) the formatter before the first timed write."""
    format_block(np.array([[1.5, -0.0]]), 9)
