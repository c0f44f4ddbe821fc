"""The simulator as a robot of the experiment loop."""
from __future__ import annotations

import numpy as np

from frankctl.layout import M_CONTACT, M_LEN
from frankctl.sim import plant as pl


def reset_hop_record(hs: np.ndarray) -> None:
    """A fresh per-hop record (``sim.plant.HS_*``): events and apex unknown (NaN), counters and
    flags zero, the minimum normal force not seen yet. Every plant engine starts a hop with it."""
    hs[:] = np.nan
    for i in (pl.HS_U_PEAK, pl.HS_N_STANCE, pl.HS_N_SAT, pl.HS_ERR2, pl.HS_SLIP, pl.HS_FALL):
        hs[i] = 0.0
    hs[pl.HS_GRF_MIN] = np.inf


class SimRobot:
    """FRANK simulated: the plant with its own parameters, sensors and ground.

    ``advance`` runs the compiled tick loop with the experiment's controller arrays until the
    controller needs the experiment (contact change), a hop ends (apex), the robot falls, or
    the trace buffer (``chunk`` ticks) is full.
    """

    def __init__(self, p_plant: np.ndarray, sc: np.ndarray, sg: np.ndarray, ground: np.ndarray,
                 rng: np.random.Generator, chunk: int = 2048):
        self.p = p_plant
        self.sc = sc
        self.sg = sg
        self.ground = ground
        self.rng = rng
        self.ps = np.zeros(pl.PS_LEN)
        self.ring = np.zeros((pl.RING, pl.N_CH))
        self.trace = np.zeros((chunk, pl.N_TRACE))
        self.hs = np.zeros(pl.HS_LEN)
        self._resume = 0
        self.meas = np.zeros(M_LEN)
        self._noisy = bool(np.any(sc[pl.SC_NOISE:pl.SC_NOISE + 5] > 0))
        # filled in place each call: the draws of rng.standard_normal((chunk, N_CH)), no allocation
        self._noise = np.zeros((chunk, pl.N_CH))
        self._zero_noise = np.zeros((chunk, pl.N_CH))
        self._prefilled = False
        # the noise block's row of the next call's first tick: > 0 when the last call ended at a
        # return the contact switch did not cause, whose block goes on (advance)
        self._noise_row = 0

    def reset(self, Xf0: np.ndarray, t0: float = 0.0) -> None:
        self.ps[:] = 0.0
        self.ps[pl.PS_PHASE] = 0
        self.ps[pl.PS_T] = t0
        self.ps[pl.PS_XF:pl.PS_XF + 8] = Xf0
        self._prefilled = False
        self._noise_row = 0
        self.new_hop(0)

    def first_sample(self) -> np.ndarray:
        """The sensor sample the first tick will take (its noise draw, quantisation, delay), for
        the estimator's start. The noise block of the first ``advance`` is drawn here, so the
        noise stream is the one a run without this call draws; the plant and its delay ring
        are left as they were."""
        noise = self._zero_noise
        if self._noisy:
            noise = self._noise
            pl.fill_standard_normal(self.rng, noise)
            self._prefilled = True
        meas = np.zeros(M_LEN)
        pl.sample_sensors(self.ps.copy(), self.sc, self.ring.copy(), noise[0], self.p, meas)
        return meas

    def new_hop(self, hop: int) -> None:
        reset_hop_record(self.hs)
        self.ps[pl.PS_GROUND] = self.ground[min(hop, len(self.ground) - 1)]

    @property
    def t(self) -> float:
        return float(self.ps[pl.PS_T])

    def advance(self, ctrl, step: int) -> tuple[int, np.ndarray]:
        """The compiled tick loop until it needs the experiment.

        The sensor noise is drawn in blocks of ``chunk`` rows, one row a tick, and a block ends
        only where a device could tell: at a change of the contact switch (the sample that shows
        it is the block's last), after the apex that ends a hop, or when it is used up. Returns
        for the host's own reasons (a touch-down the estimate accepts ticks after the switch
        closed, the settled-foot re-plan: ``planner.replan_settled_s``) do not end it, so the
        emulator's replay (``hardware.emulator``'s ``_NoiseSchedule``, which sees only the
        device's side) stays on the same rows.
        """
        noise, row0 = self._zero_noise, self._noise_row
        self._noise_row = 0
        if self._noisy:
            noise = self._noise
            if self._prefilled:  # first_sample drew this block: its row 0 is the first tick's
                self._prefilled = False
            elif row0 == 0:
                pl.fill_standard_normal(self.rng, noise)
        flag0 = self.meas[M_CONTACT]
        trace = self.trace[:self.trace.shape[0] - row0]
        code, rows, self._resume = pl.run_ticks(
            self.ps, self.p, self.sc, self.ring, noise[row0:], self.sg, ctrl.est, ctrl.ref, ctrl.cg, ctrl.p,
            self.hs, trace, step, self._resume, self.meas)
        if code == pl.EXIT_CONTACT:
            # the switch's state at the sample before this one (the next call's first tick
            # commands without sampling: the block goes on from the row this sample used)
            flag_before = trace[rows - 1, pl.N_TRACE - 1] if rows > 0 else flag0
            if self.meas[M_CONTACT] == flag_before:
                self._noise_row = row0 + rows
        return code, trace[:rows]
