"""Open-loop runs of the project's model for identification (pure, compiled).

The plant's ``integrate_tick`` locates contact events and switches phase; identification needs
the opposite: stay in the phase the log says the robot was in, from a given state, under the
logged currents, and report the encoder channels at every logged sample. These kernels do that
with the project's vector fields (``frankctl.model.hybrid.rhs``, i.e. the generated equations)
and the same fixed-step RK4 as the plant, so a fit sees exactly the simulator's physics.

Chunk kinds: ``KIND_FLIGHT`` (leg on its stop, body free), ``KIND_STANCE`` (foot pinned),
``KIND_HELD`` (leg on its stop, body clamped on a bench: only the SEA equation applies, since
the flight leg-angle equation assumes a free body).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from frankctl.model.hybrid import FLIGHT, STANCE, rhs
from frankctl.model.integrate import rk4_to
from frankctl.params import P_L0

KIND_FLIGHT, KIND_STANCE, KIND_HELD = 0, 1, 2
KIND_NAMES = {KIND_FLIGHT: "flight", KIND_STANCE: "stance", KIND_HELD: "held"}

# Output channels of a chunk run, in this column order everywhere in sysid.
CH_THETA, CH_L, CH_LA = 0, 1, 2
CHANNELS = ("theta", "L", "La")

# Index of each kind's initial-state entries in the 8-vector X0 used for every chunk:
# stance uses X0[:6] = (theta, L, La, thetad, Ld, Lad); flight uses all 8 =
# (x, y, theta, La, xd, yd, thetad, Lad).
STANCE_STATE = ("theta", "L", "La", "thetad", "Ld", "Lad")
FLIGHT_STATE = ("x", "y", "theta", "La", "xd", "yd", "thetad", "Lad")


@njit(cache=True)
def simulate_chunks(kind, start, length, X0, t, u_leg, u_hip, p, substeps, out):
    """Run every chunk from its initial state under the logged (held) currents.

    ``out[row] = (theta, L, La)`` at each sample of each chunk; row ``start[c]`` is the initial
    state itself. Currents of row i act over [t[i], t[i+1]], as in the run format.
    """
    Xs = np.empty(6)
    Xf = np.empty(8)
    L0 = p[P_L0]
    for c in range(kind.shape[0]):
        a = start[c]
        n = length[c]
        if kind[c] == KIND_STANCE:
            for i in range(6):
                Xs[i] = X0[c, i]
            for j in range(n):
                r = a + j
                out[r, 0], out[r, 1], out[r, 2] = Xs[0], Xs[1], Xs[2]
                if j + 1 < n:
                    h = (t[r + 1] - t[r]) / substeps
                    for _ in range(substeps):
                        rk4_to(STANCE, Xs, u_leg[r], u_hip[r], h, p, Xs)
        else:
            for i in range(8):
                Xf[i] = X0[c, i]
            for j in range(n):
                r = a + j
                out[r, 0], out[r, 1], out[r, 2] = Xf[2], L0, Xf[3]
                if j + 1 < n:
                    h = (t[r + 1] - t[r]) / substeps
                    uh = 0.0 if kind[c] == KIND_HELD else u_hip[r]
                    for _ in range(substeps):
                        rk4_to(FLIGHT, Xf, u_leg[r], uh, h, p, Xf)


@njit(cache=True)
def accelerations(kind, q, qd, u_leg, u_hip, p, out):
    """Model accelerations (thetadd, Ldd, Ladd) at measured states, one row per sample.

    ``q``/``qd`` hold (theta, L, La) and their rates; ``kind`` is per row. Flight rows get
    Ldd = 0 (leg on its stop); held rows also thetadd = 0 (not modelled, see module doc).
    """
    Xs = np.empty(6)
    Xf = np.zeros(8)
    d = np.empty(8)
    for r in range(q.shape[0]):
        if kind[r] == KIND_STANCE:
            Xs[0], Xs[1], Xs[2] = q[r, 0], q[r, 1], q[r, 2]
            Xs[3], Xs[4], Xs[5] = qd[r, 0], qd[r, 1], qd[r, 2]
            rhs(STANCE, Xs, u_leg[r], u_hip[r], p, d[:6])
            out[r, 0], out[r, 1], out[r, 2] = d[3], d[4], d[5]
        else:
            Xf[2], Xf[3], Xf[6], Xf[7] = q[r, 0], q[r, 2], qd[r, 0], qd[r, 2]
            uh = 0.0 if kind[r] == KIND_HELD else u_hip[r]
            rhs(FLIGHT, Xf, u_leg[r], uh, p, d)
            out[r, 0] = 0.0 if kind[r] == KIND_HELD else d[6]
            out[r, 1] = 0.0
            out[r, 2] = d[7]
