"""A plain scipy ``solve_ivp`` implementation of the simulated robot, for checks and benchmarks.

Same plant equations, same sensors, same compiled controller, same hop loop as
:class:`frankctl.sim.robot.SimRobot`; only the integration differs: each control period is
integrated by ``solve_ivp`` (DOP853) with its own event location. Tests use it at rtol 1e-10
as the accuracy reference; ``benchmarks/bench_simulate.py`` times it against the fast loop.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from frankctl.control.controller import controller_command, controller_estimate
from frankctl.layout import C_LEN, C_ULEG, C_UHIP
from frankctl.model.hybrid import FLIGHT, STANCE, rhs, takeoff_map, touchdown_map
from frankctl.params import P_L0
from frankctl.sim import plant as pl
from frankctl.sim.robot import SimRobot


class ReferenceRobot(SimRobot):
    """SimRobot with each tick integrated by solve_ivp (no trace rows are produced)."""

    def __init__(self, *args, rtol: float = 1e-10, atol: float = 1e-12, method: str = "DOP853", **kw):
        super().__init__(*args, **kw)
        self.rtol, self.atol, self.method = rtol, atol, method
        self._cout = np.zeros(C_LEN)

    def _integrate_tick(self, u_leg: float, u_hip: float) -> bool:
        ps, p, hs = self.ps, self.p, self.hs
        L0 = p[P_L0]
        t = ps[pl.PS_T]
        t_end = t + self.sg[pl.SG_DT]
        apex = False
        while t < t_end - 1e-15:
            phase, X = pl.plant_state(ps)
            X = X.copy()
            out = np.empty_like(X)

            def f(_t, x, phase=phase, out=out):
                rhs(phase, x, u_leg, u_hip, p, out)
                return out.copy()

            events = []
            if phase == STANCE:
                def takeoff(_t, x):
                    return x[1] - L0
                takeoff.terminal, takeoff.direction = True, 1
                events.append(takeoff)
            else:
                ground = ps[pl.PS_GROUND]

                def touchdown(_t, x):
                    return x[1] - L0 * np.cos(x[2]) - ground
                touchdown.terminal, touchdown.direction = True, -1
                events.append(touchdown)
                if hs[pl.HS_T_TO] == hs[pl.HS_T_TO] and hs[pl.HS_T_APEX] != hs[pl.HS_T_APEX]:
                    def apex_ev(_t, x):
                        return x[5]
                    apex_ev.terminal, apex_ev.direction = True, -1
                    events.append(apex_ev)
            sol = solve_ivp(f, (t, t_end), X, method=self.method, rtol=self.rtol, atol=self.atol, events=events)
            hit = [i for i, te in enumerate(sol.t_events) if len(te)]
            if not hit:
                Xn, t = sol.y[:, -1], t_end
                if phase == STANCE:
                    ps[pl.PS_XS:pl.PS_XS + 6] = Xn
                else:
                    ps[pl.PS_XF:pl.PS_XF + 8] = Xn
                break
            i = min(hit, key=lambda k: sol.t_events[k][0])
            t, Xn = sol.t_events[i][0], sol.y_events[i][0]
            if phase == STANCE:
                hs[pl.HS_T_TO], hs[pl.HS_LD_TO], hs[pl.HS_THETA_TO] = t, Xn[4], Xn[0]
                Xf = np.empty(8)
                takeoff_map(Xn, ps[pl.PS_FOOTX], ps[pl.PS_FOOTY], p, Xf)
                ps[pl.PS_XF:pl.PS_XF + 8] = Xf
                ps[pl.PS_PHASE], ps[pl.PS_PHASE_T0] = FLIGHT, t
            elif events[i].__name__ == "touchdown":
                Xs = np.empty(6)
                foot_x = touchdown_map(Xn, p, Xs)
                ps[pl.PS_XS:pl.PS_XS + 6] = Xs
                ps[pl.PS_FOOTX], ps[pl.PS_FOOTY] = foot_x, ps[pl.PS_GROUND]
                ps[pl.PS_PHASE], ps[pl.PS_PHASE_T0] = STANCE, t
                hs[pl.HS_T_TD], hs[pl.HS_THETA_TD], hs[pl.HS_FOOT_X] = t, Xs[0], foot_x
                hs[pl.HS_GROUND_Y] = ps[pl.PS_GROUND]
            else:
                hs[pl.HS_T_APEX], hs[pl.HS_Y_APEX], hs[pl.HS_XD_APEX] = t, Xn[1], Xn[4]
                ps[pl.PS_XF:pl.PS_XF + 8] = Xn
                apex = True
        ps[pl.PS_T] = t_end
        return apex

    def first_sample(self) -> np.ndarray:
        """As SimRobot's, with this loop's one draw per tick: the first tick's, kept for it."""
        self._first_noise = self.rng.standard_normal(pl.N_CH) if self._noisy else None
        meas = np.zeros(len(self.meas))
        pl.sample_sensors(self.ps.copy(), self.sc, self.ring.copy(),
                          self._zero_noise[0] if self._first_noise is None else self._first_noise, self.p, meas)
        return meas

    def _tick_noise(self) -> np.ndarray:
        first, self._first_noise = getattr(self, "_first_noise", None), None
        if first is not None:
            return first
        return self._zero_noise[0] if not self._noisy else self.rng.standard_normal(pl.N_CH)

    def advance(self, ctrl, step: int) -> tuple[int, np.ndarray]:
        cout = self._cout
        while True:
            if self._resume == 0:
                pl.sample_sensors(self.ps, self.sc, self.ring, self._tick_noise(), self.p, self.meas)
                if controller_estimate(ctrl.est, self.meas, ctrl.cg, ctrl.p) == 1:
                    self._resume = 1
                    return pl.EXIT_CONTACT, self.trace[:0]
            self._resume = 0
            controller_command(ctrl.est, ctrl.ref, ctrl.cg, ctrl.p, cout)
            if int(self.ps[pl.PS_PHASE]) == STANCE:
                self.hs[pl.HS_U_PEAK] = max(self.hs[pl.HS_U_PEAK], abs(cout[C_ULEG]))
            apex = self._integrate_tick(cout[C_ULEG], cout[C_UHIP])
            fall = pl.fall_check(self.ps, self.sg, self.p)
            if fall != pl.FALL_NONE:
                self.hs[pl.HS_FALL] = fall
                return pl.EXIT_FELL, self.trace[:0]
            if apex:
                return pl.EXIT_APEX, self.trace[:0]
