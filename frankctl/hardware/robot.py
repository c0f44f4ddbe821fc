"""FRANK over the serial link as a robot of the experiment loop (``run_hops``).

Each TELEMETRY sample becomes a ``meas`` row (SI from the counts with the scaling the device
announced, contact from the foot switch) and goes through the same compiled
``controller_estimate`` / ``controller_command`` as the simulator; the currents go back in a
COMMAND answering that sample. The host never knows the plant's truth, so everything the
simulator takes from the plant comes from the estimate here:

- ``hs`` (the per-hop record behind ``steps.csv``): touch-down and take-off are the estimator's
  contact changes; apex is the estimated vertical hip speed crossing zero in flight after a
  take-off. The event time and state are located inside the tick by integrating the previous
  estimate with the controller's model under the applied currents (the simulator's event guards:
  foot height over the measured foothold, L - L0, and y'), so they are not quantised to the
  1 ms tick. ``foot_x`` and ``ground_y`` are the measured foothold; ``L_rms_mm``, ``grf_min``
  and ``slip`` use the estimated stance state and the controller's parameters.
- ``trace.csv``: the columns the simulator fills with plant truth (x ... Lad, grf_n, grf_t) hold
  the estimate after the sample was folded in; ``u_leg``/``u_hip`` are the currents that left the
  host (clamped, mA-quantised, zero in a dry run); ``m_*`` the sample as received.

The estimator predicts with the currents actually sent (``est[E_ULEG]``, ``est[E_UHIP]`` are
overwritten after each command), so a dry run or a clamp does not make it predict motion the
motors were never asked for.

Ending a run: any safety trip (:class:`~frankctl.hardware.link.SafetyMonitor` bounds, device
fault, reset, unexpected disarm, too many consecutive missed deadlines), a device that stops
answering, a disconnect or an unsafe command raises :class:`RunAborted` out of ``advance``;
Ctrl-C is a ``KeyboardInterrupt`` as for the simulator. Either way the trace rows of the
interrupted call are first handed to the loop (``advance`` returns them and raises on the next
call), so nothing already measured is lost. Zero current and DISARM are the caller's
``HostLink.close()``.

Deadlines are judged by the device's own account: the ``cmd_seq`` echoed in TELEMETRY n must be
the COMMAND that answered TELEMETRY n-1, otherwise that tick ran on an older command (late,
lost or corrupted on the way): a missed deadline. A telemetry frame that was never answered
(superseded while the host was busy) therefore shows up as a miss at the next tick.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from frankctl.config.schema import ExperimentConfig
from frankctl.control.controller import controller_command, controller_estimate
from frankctl.layout import (C_LEN, C_LREF,
                                     C_SAT, C_UHIP, C_ULEG, E_L, E_LA, E_LAD, E_LD, E_LEN, E_PHASE, E_T,
                                     E_TH, E_THD, E_UHIP, E_ULEG, E_X, E_XD, E_Y, E_YD, E_FOOTX, E_FOOTY,
                                     M_CONTACT, M_L, M_LA, M_LEN, M_T, M_TH, M_X, M_Y)
from frankctl.control.horizon import predict_horizon
from frankctl.estimation import pack
from frankctl.build import sim_array
from frankctl.model.hybrid import FLIGHT, STANCE, stance_grf
from frankctl.model.integrate import GUARD_APEX, GUARD_CONTACT, guard, locate_event, rk4_step
from frankctl.sim import plant as pl

from .link import ArmRefused, HostLink, LinkDisconnected, LinkError, LinkTimeout, TelemetrySample, UnsafeCommand
from .safety import SafetyLimits, SafetyMonitor
from .protocol import Command, Fault

_trace_row = pl.trace_row.py_func  # a row a tick, in Python: no compiled call's argument boxing

U32 = 1 << 32


class RunAborted(RuntimeError):
    """The run was stopped for a reason the host detected; ``kind`` is machine-readable."""

    def __init__(self, kind: str, message: str, advice: list[str] | None = None):
        super().__init__(message)
        self.kind = kind
        self.message = message
        self.advice = list(advice or [])  # what to try, one item a line on the terminal


class Recorder(Protocol):
    """Where the raw link traffic goes; ``idle`` is the loop's spare time until ``until_s``."""

    def telemetry(self, s: TelemetrySample, used: bool, late: int) -> None: ...

    def command(self, tx_s: float, seq: int, cmd: Command, u_leg_req: float, u_hip_req: float,
                latency_s: float, kind: str) -> None: ...

    def idle(self, until_s: float) -> None: ...


class NullRecorder:
    def telemetry(self, s, used, late) -> None:
        pass

    def command(self, tx_s, seq, cmd, u_leg_req, u_hip_req, latency_s, kind) -> None:
        pass

    def idle(self, until_s) -> None:
        pass


@dataclass
class _Event:
    kind: str            # "td" | "to" | "apex"
    prev: np.ndarray     # the estimate before the sample that revealed the event
    dt: float            # from that estimate to the sample


def _locate(phase: int, X: np.ndarray, u_leg: float, u_hip: float, h: float, which: int, ground_y: float,
            p: np.ndarray):
    """(m, X(m)) with the guard ``which`` (model.integrate) crossing zero for m in (0, h] along the
    model, or None if it does not cross; the simulator's own event location."""
    g0 = guard(phase, X, which, ground_y, p)
    g1 = guard(phase, rk4_step(phase, X, u_leg, u_hip, h, p), which, ground_y, p)
    if (g0 > 0.0) == (g1 > 0.0) or not (math.isfinite(g0) and math.isfinite(g1)):
        return None
    m = locate_event(phase, X, u_leg, u_hip, h, g0, g1, which, ground_y, p)
    return m, rk4_step(phase, X, u_leg, u_hip, m, p)


class HardwareRobot:
    """The Robot protocol of :func:`frankctl.experiments.loop.run_hops` over a :class:`HostLink`.

    The link must be connected with faults cleared; the robot arms at its first ``advance`` (so
    the first command follows ARM by well under the watchdog time) and leaves disarming to
    ``link.close()``.
    """

    def __init__(self, link: HostLink, cfg: ExperimentConfig, *, limits: SafetyLimits | None = None,
                 recorder: Recorder | None = None, chunk: int = 50, resend_after_s: float = 0.05,
                 no_answer_s: float = 0.25, max_resends: int = 3, idle_share: float = 0.6):
        self.link = link
        self.cfg = cfg
        self.p = cfg.robot.to_array()  # the controller's model: the host knows nothing better
        self.L0 = cfg.robot.L0
        sg = sim_array(cfg)
        self.y_min, self.th_max = sg[pl.SG_Y_MIN], sg[pl.SG_TH_MAX]
        self.stance_max, self.flight_max = sg[pl.SG_STANCE_MAX], sg[pl.SG_FLIGHT_MAX]
        self.ground_mu = cfg.robot.ground_mu
        self.monitor = SafetyMonitor(limits or SafetyLimits.from_params(cfg.robot))
        self.rec = recorder or NullRecorder()
        self.chunk = chunk
        period = 1.0 / cfg.controller.rate_hz
        self.idle_s = idle_share * period
        # A resend only exists to keep a lockstep device going past a lost frame. Waiting
        # several watchdog periods first means it can never keep a real device armed: by then
        # its watchdog has tripped, and a resent command does not re-arm anything.
        wd_s = (link.ident.watchdog_ms / 1000.0) if link.ident is not None else 0.005
        self.resend_after_s = max(resend_after_s, 4 * wd_s)
        self.no_answer_s = max(no_answer_s, 2 * self.resend_after_s)
        self.max_resends = max_resends
        # Protocol 1.1 command horizon: entries per COMMAND this session (0: none, a 1.0 device)
        self.horizon = link.horizon
        self.dt = period
        self.tick_us = 1e6 * period
        self._hbuf = np.zeros((max(self.horizon, 1), 2))
        self.trace = np.zeros((chunk, pl.N_TRACE))
        self.hs = np.zeros(pl.HS_LEN)
        self.meas = np.zeros(M_LEN)
        self.cout = np.zeros(C_LEN)
        self._prev = np.zeros(E_LEN)
        self.t = 0.0
        # timing and link accounting for summary.json
        self.latencies_s: list[float] = []
        self.device_ticks = 0
        self.missed = 0
        self.max_missed_in_row = 0
        self.resends = 0
        self.samples_used = 0
        self.samples_skipped = 0
        self.horizon_ticks_played = 0  # missed ticks the device covered with a horizon entry
        self.horizon_held_ticks = 0    # missed ticks past the end of the horizon (last entry held)
        self.horizon_run = 0
        self.horizon_max_run = 0
        self.horizon_sent = 0          # entries sent, summed over control commands
        self.max_gap_s = 0.0           # longest time between two control commands
        self.armed_at_s: float | None = None
        self.reset(np.zeros(8))

    # -- Robot protocol ---------------------------------------------------------------------------

    def reset(self, Xf0: np.ndarray, t0: float = 0.0) -> None:
        self.t = float(t0)
        self._started = False
        self._exc: BaseException | None = None
        self._sample: TelemetrySample | None = None
        self._fresh = False
        self._resume = False
        self._t_us: int | None = None
        self._prev_seq: int | None = None
        self._answered: tuple[int, int] | None = None  # (telemetry seq, command seq) of the last answer
        self._last_cmd: tuple | None = None  # (u_leg, u_hip, sample, horizon) for a resend
        self._cmd_info: dict[int, tuple[int, int]] = {}  # command seq -> (answered t_us, horizon_n)
        self._last_ctrl_tx: float | None = None
        self._last_rx = self._last_tx = time.perf_counter()
        self._resends_in_row = 0
        self._event: _Event | None = None
        self._phase_t0 = self.t
        self._neg_grf = 0
        self.new_hop(0)

    def new_hop(self, hop: int) -> None:
        hs = self.hs
        hs[:] = np.nan
        for i in (pl.HS_U_PEAK, pl.HS_N_STANCE, pl.HS_N_SAT, pl.HS_ERR2, pl.HS_SLIP, pl.HS_FALL):
            hs[i] = 0.0
        hs[pl.HS_GRF_MIN] = np.inf

    def advance(self, ctrl, step: int) -> tuple[int, np.ndarray]:
        if self._exc is not None:
            exc, self._exc = self._exc, None
            raise exc
        rows = 0
        try:
            if not self._started:
                self._start()
            est, ref, cg, p, cout, hs, tr_buf = ctrl.est, ctrl.ref, ctrl.cg, ctrl.p, self.cout, self.hs, self.trace
            while rows < self.chunk:
                apex = False
                if self._resume:
                    self._resume = False  # the loop has re-planned on this sample: command it now
                    s = self._sample
                else:
                    s = self._sample if self._fresh else self._next_sample()
                    self._fresh = False
                    self._sample = s
                    self._fill_meas(s)
                    self._prev[:] = est
                    if controller_estimate(est, self.meas, cg, p) == 1:
                        # 1 is also the settled-foot re-plan (planner.replan_settled_s), no contact change
                        if int(est[E_PHASE]) != int(self._prev[E_PHASE]):
                            self._contact_change(est)
                        self._resume = True
                        return pl.EXIT_CONTACT, tr_buf[:rows]
                    apex = self._apex_seen(est)
                fall = self._fall(est)
                if fall != pl.FALL_NONE:
                    hs[pl.HS_FALL] = fall
                    return pl.EXIT_FELL, tr_buf[:rows]
                controller_command(est, ref, cg, p, cout)
                u_leg_req, u_hip_req = float(cout[C_ULEG]), float(cout[C_UHIP])
                horizon = self._predict(est, ref, cg, p, u_leg_req, u_hip_req)
                cmd = self._send(u_leg_req, u_hip_req, s, "control", horizon)
                u_leg, u_hip = cmd.u_leg_A, cmd.u_hip_A
                est[E_ULEG], est[E_UHIP] = u_leg, u_hip
                grf_t = grf_n = 0.0
                stance = int(est[E_PHASE]) == STANCE
                if stance:
                    grf_t, grf_n = stance_grf(pack(est, STANCE), u_leg, u_hip, p)
                _trace_row(tr_buf[rows], est[E_T], step + 1 if apex else step, est[E_PHASE], est[E_X], est[E_Y],
                           est[E_TH], est[E_L], est[E_LA], est[E_XD], est[E_YD], est[E_THD], est[E_LD], est[E_LAD],
                           u_leg, u_hip, grf_n, grf_t, cout, self.meas)
                rows += 1
                if stance:
                    hs[pl.HS_U_PEAK] = max(hs[pl.HS_U_PEAK], abs(u_leg))
                    hs[pl.HS_N_STANCE] += 1
                    hs[pl.HS_N_SAT] += cout[C_SAT]
                    if cout[C_LREF] == cout[C_LREF]:
                        hs[pl.HS_ERR2] += (est[E_L] - cout[C_LREF]) ** 2
                    hs[pl.HS_GRF_MIN] = min(hs[pl.HS_GRF_MIN], grf_n)
                    if grf_n < 0.0 or abs(grf_t) > self.ground_mu * grf_n:
                        hs[pl.HS_SLIP] = 1.0
                    self._neg_grf = self._neg_grf + 1 if grf_n < 0.0 else 0
                if self._event is not None:
                    self._locate_event(est)  # after the command: it is not on the deadline's path
                self.rec.idle(s.host_rx_s + self.idle_s)
                if apex:
                    return pl.EXIT_APEX, tr_buf[:rows]
            return pl.EXIT_BUFFER, tr_buf[:rows]
        except BaseException as exc:  # noqa: BLE001 - Ctrl-C too: hand over the rows first
            exc = self._translate(exc)
            if rows:
                self._exc = exc
                return pl.EXIT_BUFFER, self.trace[:rows]
            raise exc

    # -- starting -------------------------------------------------------------------------------

    def _start(self) -> None:
        link = self.link
        first = None
        for attempt in range(1 + self.max_resends):
            self._log(link.poll_telemetry_all(0.0), used_idx=None)  # pre-arm traffic, for the record
            # ARM is idempotent; asking again covers an armed sample lost on the way (a lockstep
            # device answers every request with a sample, and waits otherwise).
            try:
                link.arm()
            except ArmRefused as e:
                # HostLink takes an ARMED sample for a lost ACK and feeds the watchdog at once;
                # only if that sample was lost too does it repeat ARM after 100 ms, by when the
                # device, armed by the first one and sent no command, has tripped its watchdog.
                # Nothing has moved: clear that and arm again; any other fault stops the run.
                if e.ack is None or e.ack.faults != Fault.WATCHDOG or attempt == self.max_resends:
                    raise RunAborted("arm_refused", str(e)) from e
                link.clear_fault()
                continue
            if self.armed_at_s is None:
                self.armed_at_s = self._last_rx = time.perf_counter()
            until = time.perf_counter() + self.resend_after_s
            while first is None and time.perf_counter() < until:
                samples = link.poll_telemetry_all(max(0.0, until - time.perf_counter()))
                if not samples:
                    continue
                self._last_rx = time.perf_counter()
                # Only the armed samples after the last unarmed one are from this arming.
                k = max((i for i, s in enumerate(samples) if not s.armed), default=-1) + 1
                self._log(samples, used_idx=len(samples) - 1 if k < len(samples) else None)
                if k < len(samples):
                    first = samples[-1]
                    break
                for s in samples:
                    # Arming was acknowledged, so an unarmed sample with a fault is the device refusing.
                    if s.faults:
                        trip = self.monitor.check_device(s.faults, s.armed, expect_armed=True)
                        raise self._aborted(trip)
            if first is not None:
                break
        if first is None:
            raise RunAborted("no_answer", "armed, but no armed telemetry came from the device")
        self._started = True
        self._sample, self._fresh = first, True
        self._check(first)

    # -- per sample -------------------------------------------------------------------------------

    def _wait(self, allow_resend: bool = True) -> list[TelemetrySample]:
        link = self.link
        while True:
            now = time.perf_counter()
            # silent for no_answer_s, and for resend_after_s since the last command sent: a host
            # descheduled past the guard (a loaded machine) asks again before it gives up
            dead_at = max(self._last_rx + self.no_answer_s, self._last_tx + self.resend_after_s)
            resend_at = (self._last_tx + self.resend_after_s
                         if allow_resend and self._last_cmd is not None and self._resends_in_row < self.max_resends
                         else math.inf)
            samples = link.poll_telemetry_all(max(0.0, min(dead_at, resend_at) - now))
            if samples:
                self._last_rx = time.perf_counter()
                self._resends_in_row = 0
                return samples
            now = time.perf_counter()
            if now >= dead_at and now < resend_at:  # (dead_at >= resend_at while resends are left)
                raise RunAborted("no_answer", f"no telemetry from the device for {1e3 * (now - self._last_rx):.0f} ms")
            if now >= resend_at:
                u_leg, u_hip, s, horizon = self._last_cmd
                self._send(u_leg, u_hip, s, "resend", horizon)
                self._resends_in_row += 1
                self.resends += 1

    def _next_sample(self) -> TelemetrySample:
        samples = self._wait()
        newest = len(samples) - 1
        self._log(samples, used_idx=newest)
        for s in samples:
            self._check(s)
        return samples[newest]

    def _log(self, samples: list[TelemetrySample], used_idx: int | None) -> None:
        """Deadline accounting and the raw log for every frame received, used or not."""
        mon, rec = self.monitor, self.rec
        for i, s in enumerate(samples):
            late = 0
            if self._answered is not None:
                ans_tel, ans_cmd = self._answered
                late = 0 if (ans_tel == self._prev_seq and s.tel.cmd_seq == ans_cmd) else 1
                self.device_ticks += 1
                self.missed += late
                covered = self._count_horizon(s, late)
                # A miss the horizon covered ran on the host's prediction, not a stale setpoint.
                trip = mon.record_deadline(bool(late) and not covered)
                self.max_missed_in_row = max(self.max_missed_in_row, mon.missed_in_row)
                if trip is not None:
                    for rest in samples[i:]:
                        rec.telemetry(rest, False, late if rest is s else 0)
                    raise self._aborted(trip)
            self._prev_seq = s.seq
            used = i == used_idx
            if used:
                self.samples_used += 1
            elif self._started:
                self.samples_skipped += 1
            rec.telemetry(s, used, late)

    def _count_horizon(self, s: TelemetrySample, late: int) -> bool:
        """Horizon accounting for one TELEMETRY; True if a missed deadline was covered by the
        horizon. On a miss the period just ended ran on entry j of the command the device
        reports (``cmd_seq``), j = ticks from the TELEMETRY it answered to this one, less one
        (docs/protocol.md §5a); covered if 1 <= j <= its horizon_n."""
        info = self._cmd_info.get(s.tel.cmd_seq) if late else None
        if info is not None:
            t_us, h = info
            j = round(((s.tel.t_us - t_us) % U32) / self.tick_us) - 1
            if 1 <= j <= h:
                self.horizon_ticks_played += 1
                self.horizon_run += 1
                self.horizon_max_run = max(self.horizon_max_run, self.horizon_run)
                return True
        if late:
            self.horizon_held_ticks += 1
        self.horizon_run = 0
        return False

    def _predict(self, est, ref, cg, p, u_leg_req: float, u_hip_req: float):
        """The horizon entries [A] for the command about to be sent (None without a horizon)."""
        if self.horizon <= 0:
            return None
        link = self.link
        # Roll from the currents the device will actually apply (clamped, whole mA).
        est[E_ULEG], est[E_UHIP] = link.wire_A(u_leg_req), link.wire_A(u_hip_req)
        n = predict_horizon(est, ref, cg, p, self.horizon, self.dt, link.u_max_A, self._hbuf)
        return self._hbuf[:n].copy()

    def _aborted(self, trip) -> "RunAborted":
        seen, advice = self._late_hint(trip)
        return RunAborted(trip.kind, trip.message + seen, advice)

    def _late_hint(self, trip) -> tuple[str, list[str]]:
        """What the host saw and what to try when it was too late for the device (docs/hardware.md)."""
        if not (trip.kind == "missed_deadlines" or (trip.kind == "device_fault" and "WATCHDOG" in trip.message)):
            return "", []
        lat = np.array(self.latencies_s) * 1e3
        seen = (f"latency p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.1f} ms over {lat.size} commands, "
                f"longest gap between commands {1e3 * self.max_gap_s:.1f} ms" if lat.size else "no command was sent")
        ident = self.link.ident
        wd = ident.watchdog_ms if ident is not None else 5
        hmax = ident.horizon_max if ident is not None and ident.proto_minor >= 1 else 0
        if hmax:
            h_try = min(hmax, max(2 * self.horizon, 25))
            horizon = (f"--horizon {h_try} (now {self.horizon}: the device covers a gap of "
                       f"{self.horizon} ticks + {wd} ms; it stores up to {hmax})")
        else:
            horizon = "a device with protocol 1.1 and --horizon (this one stores no horizon)"
        return (f". The host answered too late for the device ({seen})",
                [horizon, "--rt-priority 50 (SCHED_FIFO for the loop; needs root or CAP_SYS_NICE)",
                 "fewer other programs on this machine",
                 "on the emulator a TCP port (frankctl emulate --tcp 0, --port socket://127.0.0.1:PORT) or "
                 "--clock lockstep, which does not depend on timing"])

    def _check(self, s: TelemetrySample) -> None:
        trip = self.monitor.check_telemetry(s, expect_armed=True)
        if trip is not None:
            raise self._aborted(trip)

    def _fill_meas(self, s: TelemetrySample) -> None:
        tel = s.tel
        if self._t_us is not None:
            # Accumulated like the simulator's clock (t += dt), so lockstep times match it bit for bit.
            self.t += ((tel.t_us - self._t_us) % U32) / 1e6
        self._t_us = tel.t_us
        m, si = self.meas, s.si
        m[M_T] = self.t
        m[M_TH], m[M_L], m[M_LA], m[M_X], m[M_Y] = si.theta, si.L, si.La, si.x, si.y
        m[M_CONTACT] = 1.0 if tel.contact else 0.0

    def _send(self, u_leg: float, u_hip: float, s: TelemetrySample, kind: str, horizon=None) -> Command:
        link = self.link
        cmd = link.send_command(u_leg, u_hip, s.seq, horizon_A=horizon)
        tx = time.perf_counter()
        seq = (link.tx_seq - 1) & 0xFFFF
        self._answered = (s.seq, seq)
        self._last_tx = tx
        self._last_cmd = (u_leg, u_hip, s, horizon)
        self._cmd_info[seq] = (s.tel.t_us, cmd.horizon_n)
        self._cmd_info.pop((seq - 256) & 0xFFFF, None)  # a device plays nothing older
        lat = tx - s.host_rx_s
        if kind == "control":
            self.latencies_s.append(lat)
            self.horizon_sent += cmd.horizon_n
            if self._last_ctrl_tx is not None:
                self.max_gap_s = max(self.max_gap_s, tx - self._last_ctrl_tx)
            self._last_ctrl_tx = tx
        self.rec.command(tx, seq, cmd, u_leg, u_hip, lat, kind)
        return cmd

    # -- events and falls from the estimate -----------------------------------------------------------

    def _contact_change(self, est: np.ndarray) -> None:
        hs, prev = self.hs, self._prev.copy()
        dt = est[E_T] - prev[E_T]
        t = est[E_T]
        if int(est[E_PHASE]) == STANCE:
            # Provisional until located; the foothold is measured, the ground is where it stands.
            hs[pl.HS_T_TD], hs[pl.HS_THETA_TD] = t, self.meas[M_TH]
            hs[pl.HS_FOOT_X], hs[pl.HS_GROUND_Y] = est[E_FOOTX], est[E_FOOTY]
            self._event = _Event("td", prev, dt)
        else:
            hs[pl.HS_T_TO], hs[pl.HS_LD_TO], hs[pl.HS_THETA_TO] = t, prev[E_LD], self.meas[M_TH]
            self._event = _Event("to", prev, dt)
        self._phase_t0 = t
        self._neg_grf = 0

    def _apex_seen(self, est: np.ndarray) -> bool:
        prev, hs = self._prev, self.hs
        if not (int(est[E_PHASE]) == FLIGHT and int(prev[E_PHASE]) == FLIGHT and hs[pl.HS_T_TO] == hs[pl.HS_T_TO]
                and prev[E_YD] > 0.0 >= est[E_YD]):
            return False
        hs[pl.HS_T_APEX], hs[pl.HS_Y_APEX], hs[pl.HS_XD_APEX] = est[E_T], est[E_Y], est[E_XD]
        self._event = _Event("apex", prev.copy(), est[E_T] - prev[E_T])
        return True

    def _locate_event(self, est: np.ndarray) -> None:
        ev, self._event = self._event, None
        hs, p, prev = self.hs, self.p, ev.prev
        if not ev.dt > 0.0:
            return
        u_leg, u_hip, t0 = prev[E_ULEG], prev[E_UHIP], prev[E_T]
        if ev.kind == "td":
            foot_y = hs[pl.HS_GROUND_Y]
            hit = _locate(FLIGHT, pack(prev, FLIGHT), u_leg, u_hip, ev.dt, GUARD_CONTACT, foot_y, p)
            if hit is not None:
                m, X = hit
                hs[pl.HS_T_TD], hs[pl.HS_THETA_TD] = t0 + m, X[2]
                self._phase_t0 = t0 + m
        elif ev.kind == "to":
            hit = _locate(STANCE, pack(prev, STANCE), u_leg, u_hip, ev.dt, GUARD_CONTACT, 0.0, p)
            if hit is not None:
                m, X = hit
                hs[pl.HS_T_TO], hs[pl.HS_LD_TO], hs[pl.HS_THETA_TO] = t0 + m, X[4], X[0]
                self._phase_t0 = t0 + m
        else:
            hit = _locate(FLIGHT, pack(prev, FLIGHT), u_leg, u_hip, ev.dt, GUARD_APEX, 0.0, p)
            if hit is not None:
                m, X = hit
                hs[pl.HS_T_APEX], hs[pl.HS_Y_APEX], hs[pl.HS_XD_APEX] = t0 + m, X[1], X[4]

    def _fall(self, est: np.ndarray) -> int:
        """The simulator's fall rules (frankctl.sim.plant.fall_check) on the estimate."""
        if est[E_Y] < self.y_min:
            return pl.FALL_HIP_LOW
        if abs(est[E_TH]) > self.th_max:
            return pl.FALL_ANGLE
        in_phase = est[E_T] - self._phase_t0
        if int(est[E_PHASE]) == STANCE:
            if self._neg_grf >= 3:
                return pl.FALL_UNLOADED
            if in_phase > self.stance_max:
                return pl.FALL_STANCE_TIMEOUT
        elif in_phase > self.flight_max:
            return pl.FALL_FLIGHT_TIMEOUT
        return pl.FALL_NONE

    # -- reporting ---------------------------------------------------------------------------------

    @staticmethod
    def _translate(exc: BaseException) -> BaseException:
        if isinstance(exc, LinkDisconnected):
            return RunAborted("disconnected", f"link lost: {exc}")
        if isinstance(exc, LinkTimeout):
            return RunAborted("no_answer", str(exc))
        if isinstance(exc, UnsafeCommand):
            return RunAborted("unsafe_command", str(exc))
        if isinstance(exc, LinkError) and not isinstance(exc, RunAborted):
            return RunAborted("link_error", str(exc))
        return exc

    def timing(self) -> dict:
        """Loop latency and deadline figures for summary.json."""
        lat = np.array(self.latencies_s) * 1e3
        q = (lambda x: float(np.percentile(lat, x))) if lat.size else (lambda x: math.nan)
        ticks = self.device_ticks
        return {
            "latency_ms_p50": q(50),
            "latency_ms_p99": q(99),
            "latency_ms_p999": q(99.9),
            "latency_ms_max": float(lat.max()) if lat.size else math.nan,
            "latency_ms_mean": float(lat.mean()) if lat.size else math.nan,
            "commands": int(lat.size),
            "device_ticks": ticks,
            "missed_deadlines": self.missed,
            "missed_deadline_share": self.missed / ticks if ticks else math.nan,
            "max_consecutive_missed": self.max_missed_in_row,
            "max_consecutive_missed_limit": self.monitor.limits.max_missed_deadlines,
            "telemetry_used": self.samples_used,
            "telemetry_skipped": self.samples_skipped,
            "resends": self.resends,
            "horizon": self.horizon,
            "horizon_mean_sent": self.horizon_sent / lat.size if lat.size else math.nan,
            "horizon_ticks_played": self.horizon_ticks_played,
            "horizon_max_run": self.horizon_max_run,
            "horizon_held_ticks": self.horizon_held_ticks,
            "max_command_gap_ms": 1e3 * self.max_gap_s,
        }


def realtime_scheduling(priority: int) -> tuple[str, Callable[[], None]]:
    """Ask the OS for SCHED_FIFO at ``priority`` (1..99) for this process.

    Returns what it got and a function that puts the old policy back. On a shared machine the
    loop's worst case is set by the scheduler, not by the code: another process holding the CPU
    for a few ms is a missed deadline, five of them a watchdog trip. The loop sleeps in
    select() between ticks, so a real-time priority cannot starve the machine.
    """
    import os

    if priority <= 0:
        return "default scheduling", lambda: None
    prio = min(int(priority), 99)
    try:
        old = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except (AttributeError, OSError) as e:
        return f"default scheduling (SCHED_FIFO refused: {e})", lambda: None

    def restore() -> None:
        try:
            os.sched_setscheduler(0, *old)
        except OSError:
            pass

    return f"SCHED_FIFO priority {prio}", restore
