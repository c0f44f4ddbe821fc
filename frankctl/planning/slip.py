"""Closed-form stance of the SLIP template driven by 4th-order PFL (paper Sec. V.A), compiled.

The template is the stance the planner assumes PFL produces:

- leg length: the SLIP's radial equation with the actuator profile L_a = L_lin + L_nl, where
  k*L_nl = -M_h*L*thetad^2 - W_h*(1 - cos theta) cancels its non-linear terms, so
  M_h*L'' = -W_h + k*(L_lin - L + L0 + c_main) holds exactly and L has the closed form of
  ``reference.py``: on each segment of L_lin, L = r + a*cos(w*s + beta) + v*s (+ the s^2 term of
  an acceleration-limited corner), w = sqrt(k/M_h). PFL makes the robot's L follow exactly this;
- leg angle: the robot's own stance theta equation along that L(t), with u_hip = 0,
  (M_h*L^2 + J_leg)*theta'' = -(2*M_h*L*L' + b3)*theta' + (W_h*L + m_l*g*d_l)*sin(theta).
  J_leg = b3 = m_l = 0 is the classical SLIP; FRANK's hip friction b3 alone takes 0.4-0.6 deg
  off the take-off angle (a step-length error of several mm), so the template keeps it.

L_lin is the paper's piecewise-linear profile: move at the maximum speed to L_a0, hold, and from
t_s move at the maximum speed towards the upper or the lower travel limit. Its corners are
rounded by constant accelerations (the same moves as the apex planner's ``add_move``) because a
sharp corner is a step in the reference's jerk, which PFL can only follow by saturating the
current.

The leg angle is theta = exp(-kappa*s)*(u0 + u1 + u2 + ...)/L on short intervals of each segment,
with u0'' - lam^2*u0 = 0 and u_i'' - lam^2*u_i = -delta*cos(w*s + beta)*u_(i-1) (zero initial
values for i >= 1), i.e. the paper's series with epsilon = 1. The constants of an interval come
from the exact coefficients of the theta equation along the closed-form L by a least-squares fit
over the interval; u_i are sums of s^k*exp((+-lam + i*n*w)*s) found by undetermined
coefficients. Derivation, error budget and the measured choice of order: docs/slip.md.
"""
import math

import numpy as np
from numba import njit

from frankctl.model import _equations as eq
from frankctl.params import (P_J_l, P_L0, P_M_h, P_W_h, P_b3, P_c_main, P_d_l, P_g, P_k, P_m_l)
from frankctl.control.reference import (R_C, R_LEN, R_NSEG, R_OMEGA, R_SEG0, SEG_W, _seg_eval,
                                         _set_segment, ref_add_move, ref_init, ref_La)

# Chosen by measurement (docs/slip.md, "Choosing the order"): order 2 is where the take-off
# angle error stops falling (order 3 changes it by < 10 %, order 1 is 4-25x worse); 40 ms
# intervals and 3 nodes keep its worst case under 0.004 deg within the grid's time budget.
SLIP_ORDER = 2
SLIP_T_SUB = 0.04       # [s] longest interval one set of series constants covers
SLIP_NODES = 3          # Gauss-Legendre nodes of the per-interval fit
MAX_ORDER = 6
MAX_NODES = 8

STANCE_OK, STANCE_NO_TAKEOFF, STANCE_NO_ROOM = 0, 1, 2

# The grid's per-policy functions compile without numba's reference counting: each array
# argument of a call otherwise costs an atomic incref/decref pair, which measured about 12 % of
# the grid's time (issue 15; benchmarks/bench_planner.py). They allocate nothing, and the
# numbers are the same. A function compiled while such a caller compiles inherits the setting,
# so those that call into other modules (reference.py, hybrid.py) keep it explicitly: code
# outside planning/ is compiled as it would be otherwise, whichever caller compiles it first.
# ``_nrt`` is a private numba option: where a numba release no longer has it, the same functions
# compile with reference counting (slower, the same numbers) instead of failing at import.
try:
    from numba.core.cpu import CPUTargetOptions as _CPUOptions
    _HAS_NRT_OPTION = hasattr(_CPUOptions, "_nrt")
except ImportError:  # pragma: no cover - a numba that moved its target options
    _HAS_NRT_OPTION = False
NO_REFCOUNT = dict(cache=True, _nrt=False) if _HAS_NRT_OPTION else dict(cache=True)
REFCOUNT = dict(cache=True, _nrt=True) if _HAS_NRT_OPTION else dict(cache=True)
# The first segment as an int64, not the literal 0: numba would compile a second copy of the
# functions that start from a segment index for the literal.
J_TD = np.int64(0)

TO_SCAN_STEP = 0.01     # [s] take-off scan: rising through L0 and back within it is a graze
                        # of the stop with no lift, not a take-off worth planning
LAM2_MIN = 1e-6         # [1/s^2] keeps the exp(+-lam*s) basis well conditioned
RES_MIN = 1e-9          # relative: a near-resonant divisor is nudged off zero

_NX = np.zeros((MAX_NODES + 1, MAX_NODES))
_NW = np.zeros((MAX_NODES + 1, MAX_NODES))
for _n in range(1, MAX_NODES + 1):
    _x, _w = np.polynomial.legendre.leggauss(_n)
    _NX[_n, :_n] = _x
    _NW[_n, :_n] = _w


# float scratch of one evaluation thread: node rotations, then room for the caller's states
WK_ROT = 0
WK_USER = 2 * MAX_NODES
WK_LEN = WK_USER + 16


@njit(cache=True)
def new_workspace():
    """Scratch for one thread of closed-form evaluations (no allocation in the hot loop)."""
    return np.zeros(WK_LEN)


@njit(cache=True)
def slip_profile(ref, L_td, Ld_td, La_td, L_a0, t_s, v_max, a_max, La_top, p):
    """Fill ``ref`` with L_lin from touch-down: to L_a0 at v_max, hold, from t_s towards La_top.

    La_top [m] is the travel limit the thrust heads for, above L_a0 (adds energy) or below it
    (takes energy out); La_top = L_a0 is no thrust.
    The actuator starts at rest at La_td [m]; the thrust cannot start before the first move ends,
    so t_s [s] is clipped to that. Returns (t_s used [s], start time [s] of the first segment the
    reference had no room for, inf if none): a stance taking off after that time is not in the
    family this reference can hold.
    """
    t_end1, full = slip_profile_first(ref, L_td, Ld_td, La_td, L_a0, v_max, a_max, p)
    return slip_profile_thrust(ref, t_end1, full, L_a0, t_s, v_max, a_max, La_top)


@njit(cache=True)
def slip_profile_first(ref, L_td, Ld_td, La_td, L_a0, v_max, a_max, p):
    """``slip_profile`` up to the end of the first move (to L_a0, then hold).

    Returns (t_end1 [s], start time [s] of the first segment that did not fit, inf if none).
    """
    ref_init(ref, p)
    _set_segment(ref, 0, 0.0, L_td, Ld_td, La_td, 0.0, 0.0)
    ref[R_NSEG] = 1
    return ref_add_move(ref, 0.0, L_a0 - La_td, v_max, a_max)


@njit(**REFCOUNT)  # calls reference.ref_add_move
def slip_profile_thrust(ref, t_end1, full, L_a0, t_s, v_max, a_max, La_top):
    """The rest of ``slip_profile`` on a ``slip_profile_first`` reference: the thrust from t_s."""
    ts = max(t_s, t_end1)
    if full == np.inf and La_top != L_a0:
        _, full = ref_add_move(ref, ts, La_top - L_a0, v_max, a_max)
    return ts, full


# --------------------------------------------------------------------------- take-off

@njit(**NO_REFCOUNT)
def _seg_end(ref, j, tau_max):
    n = int(ref[R_NSEG])
    t1 = ref[R_SEG0 + SEG_W * (j + 1)] if j + 1 < n else tau_max
    return min(t1, tau_max)


@njit(cache=True)
def slip_takeoff(ref, L0, tau_max):
    """First time [s] after touch-down the closed-form L rises through L0; NaN if none by tau_max."""
    return _takeoff_scan(ref, J_TD, int(ref[R_NSEG]), _takeoff_scan_start(ref, L0), L0, tau_max)[0]


@njit(cache=True)
def _takeoff_scan_start(ref, L0):
    """L - L0 [m] at touch-down, where the take-off scan starts."""
    w = ref[R_OMEGA]
    return ref[R_SEG0 + 1] + ref[R_C] + ref[R_SEG0 + 4] - 2.0 * ref[R_SEG0 + 3] / (w * w) - L0


@njit(**NO_REFCOUNT)
def _takeoff_scan(ref, j0, j1, fa, L0, tau_max):
    """``slip_takeoff``'s scan over segments j0..j1-1 from fa, L - L0 [m] at segment j0's start.

    Returns (take-off time [s] or NaN if none in these segments, L - L0 [m] where the scan ended).
    """
    w = ref[R_OMEGA]
    C = ref[R_C]
    for j in range(j0, j1):
        b = R_SEG0 + SEG_W * j
        t0 = ref[b]
        t1 = _seg_end(ref, j, tau_max)
        if t1 <= t0:
            continue
        La0, La1, La2, A, B = ref[b + 1], ref[b + 2], ref[b + 3], ref[b + 4], ref[b + 5]
        off = La0 + C - 2.0 * La2 / (w * w)
        m = int(math.ceil((t1 - t0) / TO_SCAN_STEP))
        h = (t1 - t0) / m
        ch, sh = math.cos(w * h), math.sin(w * h)
        c, sn = 1.0, 0.0
        # fa carries over from the previous segment's end: a take-off exactly at a segment
        # boundary (a thrust starting at the passive take-off) must not fall between the two
        sa = 0.0
        for i in range(1, m + 1):
            c, sn = c * ch - sn * sh, sn * ch + c * sh
            sb = i * h
            fb = off + (La1 + La2 * sb) * sb + A * c + B * sn - L0
            if fa < 0.0 <= fb:
                # safeguarded Newton on the bracket [sa, sb]
                lo, hi = sa, sb
                x = sb - fb * (sb - sa) / (fb - fa)
                for _ in range(40):
                    Lx, Ldx, _, _, _ = _seg_eval(ref, j, x)
                    fx = Lx - L0
                    if fx < 0.0:
                        lo = x
                    else:
                        hi = x
                    xn = x - fx / Ldx if Ldx > 0.0 else 0.5 * (lo + hi)
                    if not (lo < xn < hi):
                        xn = 0.5 * (lo + hi)
                    if abs(xn - x) < 1e-14 or hi - lo < 1e-14:
                        x = xn
                        break
                    x = xn
                return t0 + x, fa
            sa, fa = sb, fb
    return np.nan, fa


# --------------------------------------------------------------------------- leg angle series

@njit(**REFCOUNT)  # allocates its work array
def _series(lam2, Dr, Di, U0, U0d, T, w, order):
    """(U(T), U'(T)) of U = u0 + ... + u_order with u_i'' - lam2*u_i = -h(s)*u_(i-1)*delta'.

    The forcing oscillation is delta'*h(s) = Re(D*exp(i*w*s)), D = Dr + i*Di (the paper's
    delta*exp(i*beta)). Terms are stored as coefficients of s^k*exp((sig*lam + i*n*w)*s) in
    wk[slot, sig, n + MAX_ORDER + 1, k]; lam may be imaginary (lam2 < 0). Any order up to
    MAX_ORDER: the reference for ``_series_low`` and for the study of the order.
    """
    wk = np.zeros((3, 2, 2 * MAX_ORDER + 3, MAX_ORDER // 2 + 3), dtype=np.complex128)
    if abs(lam2) < LAM2_MIN:
        lam2 = LAM2_MIN if lam2 >= 0.0 else -LAM2_MIN
    lam = np.sqrt(complex(lam2, 0.0))
    D = complex(Dr, Di)
    Dc = complex(Dr, -Di)
    N0 = MAX_ORDER + 1
    E = (np.exp(lam * T), np.exp(-lam * T))
    W = complex(math.cos(w * T), math.sin(w * T))
    Wc = W.conjugate()
    cur, frc, nxt = wk[0], wk[1], wk[2]
    kdim = cur.shape[2]
    a0 = 0.5 * (U0 + U0d / lam)
    b0 = 0.5 * (U0 - U0d / lam)
    U = a0 * E[0] + b0 * E[1]
    Ud = lam * (a0 * E[0] - b0 * E[1])
    if order == 0:
        return U.real, Ud.real
    for sg in range(2):
        for n in range(-order - 1, order + 2):
            for k in range(kdim):
                cur[sg, N0 + n, k] = 0.0
    cur[0, N0, 0] = a0
    cur[1, N0, 0] = b0
    rw = RES_MIN * w * w
    for i in range(1, order + 1):
        kf = (i - 1) // 2          # highest power of s in the forcing
        for sg in range(2):
            for n in range(-i, i + 1):
                for k in range(kdim):
                    frc[sg, N0 + n, k] = -0.5 * (D * cur[sg, N0 + n - 1, k] + Dc * cur[sg, N0 + n + 1, k])
                    nxt[sg, N0 + n, k] = 0.0
        P0 = 0.0 + 0.0j
        P1 = 0.0 + 0.0j
        for sg in range(2):
            sl = lam if sg == 0 else -lam
            for n in range(-i, i + 1):
                mu = sl + complex(0.0, n * w)
                if n == 0:
                    # resonant with the homogeneous solution: the polynomial gains a degree
                    for m in range(kf, -1, -1):
                        nxt[sg, N0, m + 1] = (frc[sg, N0, m] - (m + 2) * (m + 1) * nxt[sg, N0, m + 2]) \
                            / (2.0 * mu * (m + 1))
                else:
                    Dm = complex(-n * n * w * w, 0.0) + 2.0 * sl * complex(0.0, n * w)
                    if abs(Dm) < rw:
                        Dm = complex(rw, 0.0)
                    for m in range(kf, -1, -1):
                        nxt[sg, N0 + n, m] = (frc[sg, N0 + n, m] - 2.0 * mu * (m + 1) * nxt[sg, N0 + n, m + 1]
                                              - (m + 2) * (m + 1) * nxt[sg, N0 + n, m + 2]) / Dm
                P0 += nxt[sg, N0 + n, 0]
                P1 += nxt[sg, N0 + n, 1] + mu * nxt[sg, N0 + n, 0]
        # zero initial value and rate: the touch-down state is carried by u0 alone
        nxt[0, N0, 0] -= 0.5 * (P0 + P1 / lam)
        nxt[1, N0, 0] -= 0.5 * (P0 - P1 / lam)
        for sg in range(2):
            sl = lam if sg == 0 else -lam
            Wn = 1.0 + 0.0j
            for _ in range(i):
                Wn *= Wc
            for n in range(-i, i + 1):
                e = E[sg] * Wn
                mu = sl + complex(0.0, n * w)
                v = 0.0 + 0.0j
                vd = 0.0 + 0.0j
                Tk = 1.0
                for k in range(kf + 2):
                    c = nxt[sg, N0 + n, k]
                    v += c * Tk
                    if k > 0:
                        vd += k * c * Tk / T
                    vd += mu * c * Tk
                    Tk *= T
                U += v * e
                Ud += vd * e
                Wn *= W
        for sg in range(2):
            for n in range(-i, i + 1):
                for k in range(kdim):
                    cur[sg, N0 + n, k] = nxt[sg, N0 + n, k]
    return U.real, Ud.real


@njit(**NO_REFCOUNT)
def _series_low(lam2, Dr, Di, U0, U0d, T, w, cwT, swT, order):
    """``_series`` for order <= 2 written out (docs/slip.md, "The closed forms"): the hot path.

    cwT, swT = cos(w*T), sin(w*T), shared by the intervals of a segment.
    """
    if abs(lam2) < LAM2_MIN:
        lam2 = LAM2_MIN if lam2 >= 0.0 else -LAM2_MIN
    if lam2 > 0.0:
        lr = math.sqrt(lam2)
        lam = complex(lr, 0.0)
        ep = math.exp(lr * T)
        Ep = complex(ep, 0.0)
        Em = complex(1.0 / ep, 0.0)
    else:  # the fitted coefficient may dip below zero in a corner: oscillatory basis
        nu = math.sqrt(-lam2)
        lam = complex(0.0, nu)
        Ep = complex(math.cos(nu * T), math.sin(nu * T))
        Em = Ep.conjugate()
    a = 0.5 * (U0 + U0d / lam)
    b = 0.5 * (U0 - U0d / lam)
    U = a * Ep + b * Em
    Ud = lam * (a * Ep - b * Em)
    if order == 0:
        return U.real, Ud.real
    D = complex(Dr, Di)
    Dc = complex(Dr, -Di)
    iw = complex(0.0, w)
    W = complex(cwT, swT)
    Wc = complex(cwT, -swT)
    # divisors mu^2 - lam^2 of the harmonics mu = +-lam + i*n*w
    dA = -w * w + 2.0 * iw * lam      # (+lam, n=+1) and (-lam, n=-1)
    dB = -w * w - 2.0 * iw * lam      # (+lam, n=-1) and (-lam, n=+1)
    mpp, mpm, mmp, mmm = lam + iw, lam - iw, -lam + iw, -lam - iw
    # u1 = p1 e^{mpp s} + p2 e^{mpm s} + p3 e^{mmp s} + p4 e^{mmm s} + al1 e^{lam s} + be1 e^{-lam s}
    p1 = -0.5 * a * D / dA
    p2 = -0.5 * a * Dc / dB
    p3 = -0.5 * b * D / dB
    p4 = -0.5 * b * Dc / dA
    P0 = p1 + p2 + p3 + p4
    P1 = p1 * mpp + p2 * mpm + p3 * mmp + p4 * mmm
    al1 = -0.5 * (P0 + P1 / lam)
    be1 = -0.5 * (P0 - P1 / lam)
    t1, t2, t3, t4 = p1 * Ep * W, p2 * Ep * Wc, p3 * Em * W, p4 * Em * Wc
    U += t1 + t2 + t3 + t4 + al1 * Ep + be1 * Em
    Ud += t1 * mpp + t2 * mpm + t3 * mmp + t4 * mmm + lam * (al1 * Ep - be1 * Em)
    if order == 1:
        return U.real, Ud.real
    # u2: second harmonics from p1..p4, first harmonics from al1, be1, and the resonant
    # (secular) s*e^{+-lam s} terms from the products that fall back on n = 0
    d2A = -4.0 * w * w + 4.0 * iw * lam
    d2B = -4.0 * w * w - 4.0 * iw * lam
    q1 = -0.5 * p1 * D / d2A          # e^{(lam + 2iw) s}
    q2 = -0.5 * p2 * Dc / d2B         # e^{(lam - 2iw) s}
    q3 = -0.5 * p3 * D / d2B          # e^{(-lam + 2iw) s}
    q4 = -0.5 * p4 * Dc / d2A         # e^{(-lam - 2iw) s}
    q5 = -0.5 * al1 * D / dA          # e^{mpp s}
    q6 = -0.5 * al1 * Dc / dB         # e^{mpm s}
    q7 = -0.5 * be1 * D / dB          # e^{mmp s}
    q8 = -0.5 * be1 * Dc / dA         # e^{mmm s}
    rp = -0.5 * (p1 * Dc + p2 * D) / (2.0 * lam)     # s e^{lam s}
    rm = 0.5 * (p3 * Dc + p4 * D) / (2.0 * lam)      # s e^{-lam s}
    m1, m2, m3, m4 = lam + 2.0 * iw, lam - 2.0 * iw, -lam + 2.0 * iw, -lam - 2.0 * iw
    P0 = q1 + q2 + q3 + q4 + q5 + q6 + q7 + q8
    P1 = q1 * m1 + q2 * m2 + q3 * m3 + q4 * m4 + q5 * mpp + q6 * mpm + q7 * mmp + q8 * mmm + rp + rm
    al2 = -0.5 * (P0 + P1 / lam)
    be2 = -0.5 * (P0 - P1 / lam)
    W2, Wc2 = W * W, Wc * Wc
    e1, e2, e3, e4 = q1 * Ep * W2, q2 * Ep * Wc2, q3 * Em * W2, q4 * Em * Wc2
    e5, e6, e7, e8 = q5 * Ep * W, q6 * Ep * Wc, q7 * Em * W, q8 * Em * Wc
    U += e1 + e2 + e3 + e4 + e5 + e6 + e7 + e8 + (rp * T + al2) * Ep + (rm * T + be2) * Em
    Ud += (e1 * m1 + e2 * m2 + e3 * m3 + e4 * m4 + e5 * mpp + e6 * mpm + e7 * mmp + e8 * mmm
           + rp * (1.0 + lam * T) * Ep + rm * (1.0 - lam * T) * Em + lam * (al2 * Ep - be2 * Em))
    return U.real, Ud.real


@njit(**NO_REFCOUNT)
def _coeffs(L, Ld, Ldd, jj, b3m, gW, qm):
    """(c0, c1) of y'' + c1*y' - c0*y = 0, y = L*theta: the linearised theta equation along L(t)."""
    den = L * (jj + L * L)
    c0 = (jj * L * Ldd - 2.0 * jj * Ld * Ld + L ** 3 * (Ldd + gW) + qm * L * L + b3m * L * Ld) / (L * den)
    c1 = (b3m * L - 2.0 * jj * Ld) / den
    return c0, c1


@njit(cache=True)
def slip_theta(ref, th0, thd0, tau_end, order, t_sub, n_nodes, p, wk):
    """Closed-form (theta [rad], thetad [rad/s]) at tau_end [s] from (th0, thd0) at touch-down.

    ``order`` is the last series term kept; orders above 2 use the general recursion (slow,
    for the accuracy study). ``wk`` is the scratch of ``new_workspace``; the leg angle is
    linearised (sin theta ~ theta), which is most of the error left at order 2.
    """
    return slip_theta_from(ref, J_TD, th0, thd0, tau_end, order, t_sub, n_nodes, p, wk)


@njit(**NO_REFCOUNT)
def slip_theta_from(ref, j0, th0, thd0, tau_end, order, t_sub, n_nodes, p, wk):
    """``slip_theta`` from (th0 [rad], thd0 [rad/s]) at the start of segment j0 of ``ref``."""
    M = p[P_M_h]
    jj = (p[P_J_l] + p[P_m_l] * p[P_d_l] ** 2) / M
    b3m = p[P_b3] / M
    gW = p[P_W_h] / M
    qm = p[P_m_l] * p[P_g] * p[P_d_l] / M
    w = ref[R_OMEGA]
    C = ref[R_C]
    nseg = int(ref[R_NSEG])
    nx = _NX[n_nodes]
    nw = _NW[n_nodes]
    rc = wk[WK_ROT:WK_ROT + MAX_NODES]
    rs = wk[WK_ROT + MAX_NODES:WK_ROT + 2 * MAX_NODES]
    th, thd = th0, thd0
    for j in range(j0, nseg):
        b = R_SEG0 + SEG_W * j
        t0 = ref[b]
        if t0 >= tau_end:
            break
        t1 = _seg_end(ref, j, tau_end)
        if t1 <= t0:
            continue
        La0, La1, La2, A, B = ref[b + 1], ref[b + 2], ref[b + 3], ref[b + 4], ref[b + 5]
        off = La0 + C - 2.0 * La2 / (w * w)
        m = int(math.ceil((t1 - t0) / t_sub - 1e-9))
        if m < 1:
            m = 1
        hT = (t1 - t0) / m
        # equal intervals: node and end phases are fixed rotations of the interval start's
        for r in range(n_nodes):
            rc[r] = math.cos(0.5 * w * hT * (nx[r] + 1.0))
            rs[r] = math.sin(0.5 * w * hT * (nx[r] + 1.0))
        cT, sT = math.cos(w * hT), math.sin(w * hT)
        cs, sn = 1.0, 0.0                      # cos, sin(w*s) at the interval start
        s0 = 0.0
        L = off + A
        Ld = La1 + w * B
        for q in range(m):
            s1 = s0 + hT
            # exact coefficients at the nodes; h = a*cos(w*s + beta) is the L oscillation
            sw = 0.0
            sh = 0.0
            shh = 0.0
            sc = 0.0
            sch = 0.0
            sc1 = 0.0
            for r in range(n_nodes):
                s = s0 + 0.5 * hT * (nx[r] + 1.0)
                c = cs * rc[r] - sn * rs[r]
                sS = sn * rc[r] + cs * rs[r]
                h = A * c + B * sS
                Ln = off + (La1 + La2 * s) * s + h
                Ldn = La1 + 2.0 * La2 * s + w * (B * c - A * sS)
                Lddn = 2.0 * La2 - w * w * h
                c0, c1 = _coeffs(Ln, Ldn, Lddn, jj, b3m, gW, qm)
                wr = nw[r]
                sw += wr
                sh += wr * h
                shh += wr * h * h
                sc1 += wr * c1
                sc += wr * c0
                sch += wr * c0 * h
            kap = 0.5 * sc1 / sw
            # c_eff = c0 + kap*c1 - kap^2 fitted as lam2 - dp*h; c1 only enters through its mean
            # (its oscillating part is what the exp(-kappa*s) factor leaves out)
            ce_mean = sc / sw + kap * sc1 / sw - kap * kap
            var_h = shh / sw - (sh / sw) ** 2
            if var_h > 1e-14:
                dp = -(sch / sw - (sc / sw) * (sh / sw)) / var_h
                lam2 = ce_mean + dp * sh / sw
            else:
                dp = 0.0
                lam2 = ce_mean
            # forcing dp*h(s0 + s') = Re(Dx * exp(i*w*s')), Dx = dp*(A - iB)*exp(i*w*s0)
            Dr = dp * (A * cs + B * sn)
            Di = dp * (A * sn - B * cs)
            y = L * th
            yd = L * thd + Ld * th
            if order <= 2:
                U, Ud = _series_low(lam2, Dr, Di, y, yd + kap * y, hT, w, cT, sT, order)
            else:
                U, Ud = _series(lam2, Dr, Di, y, yd + kap * y, hT, w, order)
            e = math.exp(-kap * hT)
            y = e * U
            yd = e * (Ud - kap * U)
            cs, sn = cs * cT - sn * sT, sn * cT + cs * sT
            h = A * cs + B * sn
            L = off + (La1 + La2 * s1) * s1 + h
            Ld = La1 + 2.0 * La2 * s1 + w * (B * cs - A * sn)
            th = y / L
            thd = (yd - Ld * th) / L
            s0 = s1
    return th, thd


@njit(cache=True)
def slip_stance(ref, L_td, Ld_td, La_td, th_td, thd_td, L_a0, t_s, v_max, a_max, La_top, tau_max,
                order, t_sub, n_nodes, p, wk):
    """Profile, take-off and leg angle of one policy (L_a0 [m], t_s [s]) in closed form.

    Returns (tau_TO [s], theta_TO [rad], thetad_TO [rad/s], Ld_TO [m/s], La_TO [m], t_s used [s],
    status): STANCE_OK, STANCE_NO_TAKEOFF (L never reaches L0 by tau_max) or STANCE_NO_ROOM
    (the stance outlasts the segments the reference holds). ``ref`` is left holding the profile.
    """
    ts, full = slip_profile(ref, L_td, Ld_td, La_td, L_a0, t_s, v_max, a_max, La_top, p)
    tau = slip_takeoff(ref, p[P_L0], tau_max)
    if tau != tau:
        return np.nan, np.nan, np.nan, np.nan, np.nan, ts, STANCE_NO_TAKEOFF
    if tau > full:
        return np.nan, np.nan, np.nan, np.nan, np.nan, ts, STANCE_NO_ROOM
    th, thd = slip_theta(ref, th_td, thd_td, tau, order, t_sub, n_nodes, p, wk)
    return _stance_end(ref, tau, th, thd, ts)


@njit(**NO_REFCOUNT)
def _stance_end(ref, tau, th, thd, ts):
    """``slip_stance``'s return from the take-off time and leg angle: adds Ld_TO and La_TO."""
    j = 0
    n = int(ref[R_NSEG])
    for i in range(1, n):
        if tau >= ref[R_SEG0 + SEG_W * i]:
            j = i
    _, Ld, _, _, _ = _seg_eval(ref, j, tau - ref[R_SEG0 + SEG_W * j])
    return tau, th, thd, Ld, ref_La(ref, tau), ts, STANCE_OK


# A stance prefix: every thrust of one L_a0 starts from the same first move, so the grid
# evaluates the stance up to that move's end once per L_a0 (``slip_prefix``) and each policy
# from there (``slip_stance_prefixed``). Nothing is approximated: the prefix holds the very
# numbers ``slip_stance`` would compute over those segments, so the results are the same bits.
PF_NSEG = 0     # segments of the first move before its final hold (the thrust starts on that hold)
PF_T = 1        # [s] start of that hold: the prefix's end
PF_TH = 2       # [rad] theta at PF_T
PF_THD = 3      # [rad/s] thetad at PF_T
PF_TAU = 4      # [s] take-off within the prefix (NaN: none)
PF_FA = 5       # [m] L - L0 at PF_T, where the take-off scan goes on
PF_TEND1 = 6    # [s] end of the first move
PF_FULL = 7     # [s] start of the first segment with no room (inf: none)
PF_TAU_MAX = 8  # [s] take-off search limit the prefix was scanned for
PF_REF = 9      # the first move's reference (reference.py layout)
PF_LEN = PF_REF + R_LEN


def new_prefix():
    """Storage of one stance prefix (PF_* layout)."""
    return np.zeros(PF_LEN)


@njit(cache=True)
def slip_prefix(pre, L_td, Ld_td, La_td, th_td, thd_td, L_a0, v_max, a_max, tau_max, order, t_sub,
                n_nodes, p, wk):
    """The stance prefix of L_a0 [m] from touch-down into ``pre`` (PF_* layout)."""
    ref = pre[PF_REF:PF_REF + R_LEN]
    t_end1, full = slip_profile_first(ref, L_td, Ld_td, La_td, L_a0, v_max, a_max, p)
    n = int(ref[R_NSEG]) - 1
    t_hold = ref[R_SEG0 + SEG_W * n]
    tau, fa = _takeoff_scan(ref, J_TD, n, _takeoff_scan_start(ref, p[P_L0]), p[P_L0], tau_max)
    # slip_theta's segments end where the next one starts as long as the take-off is later
    th, thd = slip_theta_from(ref, J_TD, th_td, thd_td, t_hold, order, t_sub, n_nodes, p, wk)
    pre[PF_NSEG], pre[PF_T], pre[PF_TH], pre[PF_THD] = n, t_hold, th, thd
    pre[PF_TAU], pre[PF_FA], pre[PF_TEND1], pre[PF_FULL], pre[PF_TAU_MAX] = tau, fa, t_end1, full, tau_max


# The stance at the end of the first move's hold, where a thrust starting at t_s takes over: the
# same for both thrust directions of one L_a0 and |sigma|, so the grid keeps it per sigma pair.
HS_TS = 0       # [s] the thrust's start it holds for (NaN: nothing held)
HS_TAU = 1      # [s] take-off by then (NaN: none)
HS_FA = 2       # [m] L - L0 at HS_TS for the take-off scan
HS_TH = 3       # [rad] theta at HS_TS
HS_THD = 4      # [rad/s] thetad at HS_TS
HS_LEN = 5


@njit(**NO_REFCOUNT)
def slip_stance_prefixed(pre, ref, hold, th_td, thd_td, L_a0, t_s, v_max, a_max, La_top, order, t_sub,
                         n_nodes, p, wk):
    """``slip_stance`` of (L_a0, t_s) from its prefix ``pre`` (``slip_prefix`` of the same touch-down,
    L_a0 and tau_max): the same return values, bit for bit. ``ref`` is left holding the profile.

    ``hold`` (HS_* layout) carries the stance at the thrust's start between calls with the same
    ``pre``: used when it is for this t_s, else computed and left there. Set hold[HS_TS] to NaN
    for a new prefix.
    """
    for i in range(R_LEN):  # a slice assignment needs the reference counting
        ref[i] = pre[PF_REF + i]
    ts, full = slip_profile_thrust(ref, pre[PF_TEND1], pre[PF_FULL], L_a0, t_s, v_max, a_max, La_top)
    n = int(pre[PF_NSEG])
    nseg = int(ref[R_NSEG])
    tau_max = pre[PF_TAU_MAX]
    L0 = p[P_L0]
    b1 = R_SEG0 + SEG_W * (n + 1)
    if nseg > n + 1 and ref[b1] == ts:
        # the thrust starts after a hold (segment n): the stance there may be held already
        if hold[HS_TS] != ts:
            tau_h, fa_h = pre[PF_TAU], pre[PF_FA]
            if tau_h != tau_h:
                tau_h, fa_h = _takeoff_scan(ref, n, n + 1, fa_h, L0, tau_max)
            th_h, thd_h = slip_theta_from(ref, n, pre[PF_TH], pre[PF_THD], ts, order, t_sub, n_nodes, p, wk)
            hold[HS_TS], hold[HS_TAU], hold[HS_FA], hold[HS_TH], hold[HS_THD] = ts, tau_h, fa_h, th_h, thd_h
        j0, t0, tau, fa, th0, thd0 = n + 1, ts, hold[HS_TAU], hold[HS_FA], hold[HS_TH], hold[HS_THD]
    else:
        j0, t0, tau, fa, th0, thd0 = n, pre[PF_T], pre[PF_TAU], pre[PF_FA], pre[PF_TH], pre[PF_THD]
    if tau != tau:
        tau, _ = _takeoff_scan(ref, j0, nseg, fa, L0, tau_max)
    if tau != tau:
        return np.nan, np.nan, np.nan, np.nan, np.nan, ts, STANCE_NO_TAKEOFF
    if tau > full:
        return np.nan, np.nan, np.nan, np.nan, np.nan, ts, STANCE_NO_ROOM
    if tau >= t0:
        th, thd = slip_theta_from(ref, j0, th0, thd0, tau, order, t_sub, n_nodes, p, wk)
    else:  # a take-off before the held state: from touch-down (slip_stance itself)
        th, thd = slip_theta_from(ref, J_TD, th_td, thd_td, tau, order, t_sub, n_nodes, p, wk)
    return _stance_end(ref, tau, th, thd, ts)


# --------------------------------------------------------------------------- the template itself

@njit(cache=True)
def template_rhs(ref, t, x, p, out):
    """The SLIP template under PFL, x = [theta, L, thetad, Ld]: what the closed form approximates.

    Written literally, L_a = L_lin + L_nl with L_nl the state feedback that cancels the SLIP's
    non-linear radial terms, and the robot's theta equation (eq.stance_accel, u_hip = 0).
    """
    th, L, thd, Ld = x[0], x[1], x[2], x[3]
    M, W, k = p[P_M_h], p[P_W_h], p[P_k]
    L_nl = (W * (math.cos(th) - 1.0) - M * L * thd * thd) / k
    La = ref_La(ref, t) + L_nl
    out[0] = thd
    out[1] = Ld
    out[2] = eq.stance_accel(th, L, 0.0, thd, Ld, 0.0, 0.0, 0.0, p)[0]
    out[3] = (M * L * thd * thd - W * math.cos(th) + k * (La - L + p[P_L0] + p[P_c_main])) / M


def integrate_template(ref, Xs_td, p, rtol=1e-10, atol=1e-12, tau_max=0.6):
    """Numerical reference: the template integrated by ``solve_ivp`` (DOP853) to take-off.

    Integrates [theta, L, thetad, Ld] with ``template_rhs`` segment by segment (L_lin's
    acceleration steps at the segment starts) until L rises through L0. Returns
    (tau_TO [s], theta_TO [rad], thetad_TO [rad/s], Ld_TO [m/s]); NaNs if it never takes off.
    """
    from scipy.integrate import solve_ivp

    L0 = p[P_L0]
    buf = np.empty(4)

    def f(t, x):
        template_rhs(ref, t, x, p, buf)
        return buf.copy()

    def lift(t, x):
        return x[1] - L0
    lift.terminal = True
    lift.direction = 1.0

    n = int(ref[R_NSEG])
    edges = [ref[R_SEG0 + SEG_W * j] for j in range(1, n) if 0.0 < ref[R_SEG0 + SEG_W * j] < tau_max]
    x = np.array([Xs_td[0], Xs_td[1], Xs_td[3], Xs_td[4]], dtype=float)
    t = 0.0
    for t_next in edges + [tau_max]:
        sol = solve_ivp(f, (t, t_next), x, method="DOP853", rtol=rtol, atol=atol, events=lift)
        if sol.t_events[0].size and sol.t_events[0][0] > 1e-9:
            y = sol.y_events[0][0]
            return float(sol.t_events[0][0]), float(y[0]), float(y[2]), float(y[3])
        x = sol.y[:, -1]
        t = t_next
    return np.nan, np.nan, np.nan, np.nan
