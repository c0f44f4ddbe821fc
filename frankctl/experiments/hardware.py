"""`frankctl run-hardware` as one Python call: config and port in, run directory out.

Order of a run: run directory and metadata; connect (HELLO/IDENT: a protocol, identity or rate
mismatch stops here, nothing armed); the operator's confirmation unless ``assume_yes``; a fresh
session; CLEAR_FAULT; then :func:`run_hops` with a :class:`HardwareRobot`, which arms at its
first tick. However the run ends, ``HostLink.close()`` sends zero current and DISARM first, then
the logs are flushed and ``status.json`` / ``summary.json`` say how it ended.

Besides the simulator's files the run directory gets ``telemetry.csv`` (every TELEMETRY frame
received, raw counts) and ``commands.csv`` (every COMMAND sent, in mA as on the wire, with the
controller's request and the latency). Rows are buffered in memory and written in the control
loop's idle time (after each command, until 60 % of the tick is used), flushed every 20 ms and
forced out if they are 0.25 s old, so the loop's deadline does not pay for the disk.
"""
from __future__ import annotations

import contextlib
import gc
import math
import signal
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from frankctl.config.load import dump_config, load_experiment
from frankctl.config.schema import ExperimentConfig, LinkCfg
from frankctl.control.controller import controller_command, controller_estimate
from frankctl.control.horizon import predict_horizon
from frankctl.layout import C_LEN, M_LEN
from frankctl.estimation import pack, rk4_step
from frankctl.build import initial_flight_state
from frankctl.experiments.loop import Controller, LoopResult, run_hops, step_columns
from frankctl.experiments.simulate import warm_up
from frankctl.experiments.summary import summarize
from frankctl.hardware.link import HostLink, LinkError, ProtocolMismatch, TelemetrySample
from frankctl.hardware.safety import SafetyLimits
from frankctl.hardware.protocol import DEFAULT_HORIZON, AckStatus, Command, fault_names
from frankctl.hardware.robot import HardwareRobot, RunAborted, realtime_scheduling
from frankctl.model.integrate import GUARD_APEX, GUARD_CONTACT, guard, locate_event
from frankctl.model.hybrid import STANCE, stance_grf
from frankctl.runs import COMPLETED_STATUSES
from frankctl.runs.rundir import RunWriter, clean_json, release_claim
from frankctl.runs.signals import StartupInterrupted, Stop, stop_signals
from frankctl.runs.writers import naming, open_new
from frankctl.userfiles import UserFileError
from frankctl.sim.plant import N_TRACE, TRACE_COLUMNS

TELEMETRY_COLUMNS = ("rx_ms", "seq", "t_us", "L", "La", "theta", "x", "y", "i_leg_mA", "i_hip_mA", "flags",
                     "faults", "cmd_seq", "rx_errors", "used", "late")
COMMAND_COLUMNS = ("tx_ms", "seq", "answers_seq", "u_leg_mA", "u_hip_mA", "flags", "u_leg_req", "u_hip_req",
                   "latency_ms", "kind")
_TRACE_FMT = ",".join(["%.9g"] * N_TRACE) + "\n"  # what CsvStream.write_array (np.savetxt) writes


class LineFile:
    """A CSV file of preformatted lines (the raw link logs), flushed by its owner's schedule."""

    def __init__(self, path: Path, columns):
        self.path = path
        self.fh = open_new(path, text=True)
        self.fh.write(",".join(columns) + "\n")
        self.fh.flush()

    def write(self, text: str) -> None:
        with naming(self.path):
            self.fh.write(text)

    def flush(self) -> None:
        with naming(self.path):
            self.fh.flush()

    def close(self) -> None:
        # close() flushes and releases the file even when that flush fails (a full disk); a
        # separate flush() first would leave it open on the error
        if not self.fh.closed:
            with naming(self.path):
                self.fh.close()


class HardwareRecorder:
    """The run's files: the loop's Sink (steps, trace) and the robot's Recorder (raw link log).

    Without a run directory it only keeps the steps (for the summary).
    """

    flush_every_s = 0.02
    max_age_s = 0.25

    def __init__(self, run: RunWriter | None, cfg: ExperimentConfig, trace: bool = True, t0: float | None = None):
        self.t0 = time.perf_counter() if t0 is None else t0
        self.steps_rows: list[dict] = []
        self.run = run
        self._tel: list[tuple] = []
        self._cmd: list[tuple] = []
        self._trace: list[np.ndarray] = []
        self._oldest: float | None = None
        self._last_flush = self.t0
        # the first failed write into the run directory (a full disk): the run ends "error",
        # and what it then still holds in memory is not written (it could not be)
        self.write_error: OSError | None = None
        if run is not None:
            self._steps = run.stream("steps.csv", step_columns(cfg))
            self._files = {"telemetry": LineFile(run.path / "telemetry.csv", TELEMETRY_COLUMNS),
                           "commands": LineFile(run.path / "commands.csv", COMMAND_COLUMNS)}
            if trace:
                self._files["trace"] = LineFile(run.path / "trace.csv", TRACE_COLUMNS)
        else:
            self._steps, self._files = None, {}
        self._write_trace = "trace" in self._files

    # -- Sink --------------------------------------------------------------------------------

    def trace(self, rows: np.ndarray) -> None:
        if self._write_trace and len(rows):
            self._trace.append(rows.copy())  # the robot reuses its buffer
            self._mark()

    def step(self, row: dict) -> None:
        self.steps_rows.append(row)
        if self._steps is not None and self.write_error is None:
            with self._writing():
                self._steps.write_row(row)  # one per hop, flushed at once

    # -- Recorder ----------------------------------------------------------------------------

    def telemetry(self, s: TelemetrySample, used: bool, late: int) -> None:
        if self._files:
            self._tel.append((s.host_rx_s, s.seq, s.tel, used, late))
            self._mark()

    def command(self, tx_s: float, seq: int, cmd: Command, u_leg_req: float, u_hip_req: float,
                latency_s: float, kind: str) -> None:
        if self._files:
            self._cmd.append((tx_s, seq, cmd, u_leg_req, u_hip_req, latency_s, kind))
            self._mark()

    def idle(self, until_s: float) -> None:
        if self._oldest is None or self.write_error is not None:
            return
        with self._writing():
            now = time.perf_counter()
            force = now - self._oldest > self.max_age_s
            while (force or now < until_s) and self._write_some(16):
                now = time.perf_counter()
            if now - self._last_flush > self.flush_every_s:
                self._flush()

    def flush_all(self) -> None:
        if self.write_error is not None:
            return
        with self._writing():
            while self._write_some(10_000):
                pass
            self._flush()

    def close(self) -> None:
        """Write what is pending and close the files, each even when another fails; raises the
        first failed write (also one the loop already raised: the run's status must say it)."""
        first: OSError | None = None
        try:
            self.flush_all()
        except OSError as exc:
            first = exc
        for f in self._files.values():
            try:
                f.close()
            except OSError as exc:
                first = first or exc
                self.write_error = self.write_error or exc
        if self.write_error is not None:
            raise self.write_error
        if first is not None:
            raise first

    @contextlib.contextmanager
    def _writing(self):
        try:
            yield
        except OSError as exc:
            self.write_error = exc
            raise

    # -- internals ---------------------------------------------------------------------------

    def _mark(self) -> None:
        if self._oldest is None:
            self._oldest = time.perf_counter()

    def _write_some(self, n: int) -> bool:
        """Format and write up to n rows of each kind; False when nothing is pending."""
        if not (self._tel or self._cmd or self._trace):
            self._oldest = None
            return False
        t0 = self.t0
        if self._tel:
            part, self._tel = self._tel[:n], self._tel[n:]
            self._files["telemetry"].write("".join(
                f"{1e3 * (rx - t0):.4f},{seq},{t.t_us},{t.L},{t.La},{t.theta},{t.x},{t.y},{t.i_leg_mA},"
                f"{t.i_hip_mA},{t.flags},{t.faults},{t.cmd_seq},{t.rx_errors},{int(used)},{late}\n"
                for rx, seq, t, used, late in part))
        if self._cmd:
            part, self._cmd = self._cmd[:n], self._cmd[n:]
            self._files["commands"].write("".join(
                f"{1e3 * (tx - t0):.4f},{seq},{c.answers_seq},{c.u_leg_mA},{c.u_hip_mA},{c.flags},"
                f"{ul!r},{uh!r},{1e3 * lat:.4f},{kind}\n"
                for tx, seq, c, ul, uh, lat, kind in part))
        if self._trace:
            rows = self._trace[0]
            head, rest = rows[:n], rows[n:]
            if len(rest):
                self._trace[0] = rest
            else:
                self._trace.pop(0)
            self._files["trace"].write("".join(_TRACE_FMT % tuple(r) for r in head.tolist()))
        if not (self._tel or self._cmd or self._trace):
            self._oldest = None
        return True

    def _flush(self) -> None:
        for f in self._files.values():
            f.flush()
        self._last_flush = time.perf_counter()


class PortError(UserFileError):
    """The port cannot be opened: nothing was created, nothing was sent."""

    def __init__(self, port: str, exc: Exception):
        why, e = str(exc), exc
        while e is not None:  # the OS's words ("No such file or directory"), not pyserial's wrapping
            if isinstance(e, OSError) and isinstance(e.strerror, str) and not e.strerror.startswith("could not"):
                why = e.strerror
            e = e.__cause__ or e.__context__
        super().__init__(f"--port {port}", f"cannot open it ({why}); expected a serial device, a pty "
                                           "printed by `frankctl emulate`, or socket://HOST:PORT")


# A hardware run that did every hop still is not the controller's run if the link was late
# too often: on a missed deadline the device played a predicted horizon entry or held the last
# one, so those ticks ran open loop. Above these shares it ends "completed_degraded" (exit code
# 3, docs/hardware.md). Covered misses are a subset of the missed ones, so the second rule is on
# the misses the horizon did *not* cover (the device held a stale current): rarer and worse.
MAX_MISSED_SHARE = 0.05
MAX_UNCOVERED_SHARE = 0.01
DEGRADED_ADVICE = [
    "--rt-priority 50 (SCHED_FIFO for the loop; needs root or CAP_SYS_NICE)",
    "fewer other programs on this machine",
    "on the emulator --clock lockstep, which does not depend on timing",
]


def advice_suffix(advice: list[str]) -> str:
    """How the advice is appended to a reason in status.json (one line of text there)."""
    return ". Try: " + "; ".join(advice) if advice else ""


def degraded_reason(summary: dict) -> str | None:
    """Why a completed hardware run's hops do not count as closed-loop ones, or None.

    Reads summary.json's ``device_ticks``, ``missed_deadlines`` and ``horizon_held_ticks``."""
    ticks = summary.get("device_ticks") or 0
    if not ticks:
        return None
    missed = summary.get("missed_deadlines") or 0
    held = summary.get("horizon_held_ticks") or 0
    covered = summary.get("horizon_ticks_played") or 0
    why = []
    if missed / ticks > MAX_MISSED_SHARE:
        why.append(f"{missed / ticks:.1%} of deadlines missed ({missed} of {ticks} ticks, {covered} of them "
                   f"covered by the horizon; limit {MAX_MISSED_SHARE:.0%})")
    if held / ticks > MAX_UNCOVERED_SHARE:
        why.append(f"{held / ticks:.1%} of ticks missed and not covered by the horizon, the device held a "
                   f"stale current ({held} of {ticks}; limit {MAX_UNCOVERED_SHARE:.0%})")
    if not why:
        return None
    return "every hop ran, but the link was late: " + "; ".join(why)


@dataclass
class HardwareRunResult:
    config: ExperimentConfig
    steps: list[dict]
    summary: dict
    run_dir: Path | None
    status: str
    reason: str


def warm_host(cfg: ExperimentConfig) -> None:
    """Compile (or load) everything the host loop calls from Python, outside any timing."""
    warm_up(cfg)
    ctrl = Controller(cfg)
    ctrl.start(initial_flight_state(cfg), 0.0)
    meas = np.zeros(M_LEN)
    controller_estimate(ctrl.est.copy(), meas, ctrl.cg, ctrl.p)
    controller_command(ctrl.est, ctrl.ref, ctrl.cg, ctrl.p, np.zeros(C_LEN))
    x6 = pack(ctrl.est, STANCE)
    x6[1] = cfg.robot.L0
    stance_grf(x6, 0.0, 0.0, ctrl.p)
    rk4_step(STANCE, x6, 0.0, 0.0, 1e-4, ctrl.p)
    rk4_step(0, pack(ctrl.est, 0), 0.0, 0.0, 1e-4, ctrl.p)
    predict_horizon(ctrl.est, ctrl.ref, ctrl.cg, ctrl.p, 2, 1e-3, 1.0, np.zeros((2, 2)))
    # The robot locates each event inside its tick (guard, locate_event): loading those from the
    # cache at the first touch-down stalled the loop for ~30 ms, a watchdog trip on a 5 ms device.
    xf = pack(ctrl.est, 0)
    for which in (GUARD_CONTACT, GUARD_APEX):
        for phase, X in ((0, xf), (STANCE, x6)):
            guard(phase, X, which, 0.0, ctrl.p)
            locate_event(phase, X, 0.0, 0.0, 1e-3, 1.0, -1.0, which, 0.0, ctrl.p)


@contextlib.contextmanager
def shielded():
    """Hold Ctrl-C / SIGTERM while zeroing, disarming and writing the status: a second Ctrl-C
    must not be what leaves the robot armed or the run without its status."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    prev = {s: signal.signal(s, lambda *_: None) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in prev.items():
            signal.signal(s, h)


def ident_dict(ident) -> dict:
    if ident is None:
        return {}
    return {
        "device_id": f"0x{ident.device_id:08X}",
        "firmware": ident.firmware_str,
        "protocol": f"{ident.proto_major}.{ident.proto_minor}",
        "tick_rate_hz": ident.tick_rate_hz,
        "watchdog_ms": ident.watchdog_ms,
        "u_max_A": ident.u_max_A,
        "horizon_max": ident.horizon_max,
        "scaling_counts_per_unit": {n: ch.counts_per_unit for n, ch in
                                    zip(("L", "La", "theta", "x", "y"), ident.scaling.channels())},
    }


def arm_prompt(ident, port: str, u_max_A: float, dry_run: bool) -> str:
    what = ("DRY RUN: the loop runs, every current is forced to zero" if dry_run
            else f"the motors will be driven up to {u_max_A:g} A")
    return (f"Arm FRANK 0x{ident.device_id:08X} (firmware {ident.firmware_str}, protocol "
            f"{ident.proto_major}.{ident.proto_minor}) at {port}? {what}")


@dataclass(frozen=True)
class HardwareOptions:
    """How one run-hardware run goes, beyond its config and its link (the command line's options;
    frankctl.cli.hardware_cmd fills it).

    ``confirm(prompt) -> bool`` is asked before arming unless ``assume_yes``; without either the
    run stops before anything is armed. ``on_start(robot)`` is called once the robot exists,
    just before the loop (after the confirmation). ``u_max_A`` lowers the host's current clamp
    below the robot's ``u_max`` (never raises it above the device's own limit). ``horizon``:
    predicted ticks per COMMAND (protocol 1.1, docs/protocol.md §5a; 0 = 1.0 behaviour), cut to
    what the device stores.
    """

    dry_run: bool = False  # the whole loop with every current forced to zero
    assume_yes: bool = False
    confirm: Callable[[str], bool] | None = None
    out: Path | None = None  # the run directory (--out), else a fresh one under root
    root: Path = Path("results")
    write: bool = True
    trace: bool = True
    overrides: list[str] | None = None  # recorded in overrides.yaml
    stem: str = "run"
    argv: list[str] | None = None  # recorded in metadata.json
    on_hop: Callable[[int, dict], None] | None = None
    u_max_A: float | None = None
    limits: SafetyLimits | None = None
    robot_options: dict | None = None  # HardwareRobot's keyword arguments
    rt_priority: int = 0
    on_connect: Callable[[dict], None] | None = None
    horizon: int = DEFAULT_HORIZON
    on_start: Callable[[HardwareRobot], None] | None = None


def run_hardware(cfg: ExperimentConfig, link_cfg: LinkCfg, options: HardwareOptions | None = None
                 ) -> HardwareRunResult:
    """Run one experiment on FRANK (or the emulator) over ``link_cfg`` (``cfg.link`` with the
    command line's port and link options: any pyserial URL), as ``options`` say."""
    if link_cfg.port is None:
        raise ValueError("run_hardware: link.port is None (pass --port URL or set link.port)")
    port, baud, connect_timeout_s = link_cfg.port, link_cfg.baud, link_cfg.timeout_s
    expect_device_id, min_firmware = link_cfg.device_id_int, link_cfg.min_firmware_tuple
    o = options or HardwareOptions()
    dry_run, assume_yes, confirm, out, root, write, trace = (o.dry_run, o.assume_yes, o.confirm, o.out, o.root,
                                                             o.write, o.trace)
    overrides, stem, argv, on_hop, u_max_A, limits = o.overrides, o.stem, o.argv, o.on_hop, o.u_max_A, o.limits
    robot_options, rt_priority, on_connect, horizon, on_start = (o.robot_options, o.rt_priority, o.on_connect,
                                                                 o.horizon, o.on_start)
    host_u_max = cfg.robot.u_max if u_max_A is None else min(u_max_A, cfg.robot.u_max)
    # A mistyped port is a user error (one line, exit 2), not an aborted run with a directory
    # and a metrics table: the port is opened before anything is written, and the run
    # directory, claimed first so that a bad --out is reported as for every command, is removed
    # again if the port cannot be opened. The device says nothing until HELLO, so opening the
    # port before the (possibly long) compile costs nothing.
    run = None
    out_existed = out is not None and Path(out).exists()
    if write:
        run = RunWriter.create(out, root, stem, cfg.seed)
    try:
        link: HostLink | None = HostLink(port, baud, u_max_A=host_u_max, dry_run=dry_run,
                                         expect_device_id=expect_device_id, min_firmware=min_firmware,
                                         horizon=horizon)
    except LinkError as e:
        if run is not None:
            release_claim(run.path)
            if not out_existed:
                with contextlib.suppress(OSError):
                    run.path.rmdir()
        raise PortError(port, e) from None
    def write_start() -> None:
        run.write_start(dump_config(cfg), overrides or [], cfg.seed, cfg.kind, cfg.robot.params_hash(),
                        cfg.plant_params().params_hash(), argv)

    started = False
    try:
        with stop_signals() as stop:
            warm_host(cfg)
            if run is not None:
                write_start()
            started = True
    except KeyboardInterrupt:
        link.close()  # no session yet: closes the port
        # The compile can take minutes on a cold cache; a run stopped in it still says so.
        msg = f"interrupted by {stop.what} while compiling the controller, before connecting; nothing was armed"
        if run is not None:
            with shielded():
                if not started:
                    write_start()
                run.write_status("interrupted", msg, 0)
        raise StartupInterrupted(msg, run.path if run is not None else None, stop) from None
    except BaseException:
        link.close()  # no session yet: closes the port
        raise
    try:
        rec = HardwareRecorder(run, cfg, trace)
    except BaseException as exc:
        link.close()  # no session yet: closes the port
        if run is not None:
            with shielded():
                run.write_status("error", f"the run's files could not be created: {exc}", 0)
                with contextlib.suppress(OSError):
                    run.close()
        raise
    sched, restore_sched = realtime_scheduling(rt_priority)
    hw_meta = {"port": port, "baud": baud, "dry_run": dry_run, "host_u_max_A": host_u_max, "scheduling": sched,
               "host_horizon": horizon,
               "connect_timeout_s": connect_timeout_s,
               "expect_device_id": None if expect_device_id is None else f"0x{expect_device_id:08X}",
               "min_firmware": None if min_firmware is None else ".".join(map(str, min_firmware))}
    robot: HardwareRobot | None = None
    res: LoopResult | None = None
    status, reason, end = "error", "", "exception"
    advice: list[str] = []
    disarm_acked: bool | None = None
    wall0 = time.perf_counter()
    gc_was_enabled = gc.isenabled()
    stop = Stop()
    try:
        with stop_signals() as stop:
            ident = link.connect(timeout_s=connect_timeout_s)
            hw_meta["device"] = ident_dict(ident)
            hw_meta["u_max_A"] = link.u_max_A
            hw_meta["horizon"] = link.horizon
            if run is not None:
                update_metadata(run, hw_meta)
            if on_connect is not None:
                on_connect(hw_meta)
            if ident.tick_rate_hz != round(cfg.controller.rate_hz):
                raise RunAborted("rate_mismatch", f"device ticks at {ident.tick_rate_hz} Hz, the controller is set "
                                                  f"for {cfg.controller.rate_hz:g} Hz; nothing was armed")
            if not assume_yes:
                prompt = arm_prompt(ident, port, link.u_max_A, dry_run)
                if confirm is None or not confirm(prompt):
                    raise RunAborted("not_confirmed", "arming was not confirmed (use --yes to skip the question); "
                                                      "nothing was armed")
                link.connect(timeout_s=connect_timeout_s)  # a new session: the wait let buffers overflow
                # ... and the frames the OS dropped while the operator read the question are not
                # the run's: the link counters of summary.json start with this session
                link.stats = type(link.stats)()
            ack = link.clear_fault()
            if ack.status != AckStatus.OK:
                raise RunAborted("device_fault", f"device faults {'|'.join(fault_names(ack.faults))} persist after "
                                                 "CLEAR_FAULT; nothing was armed")
            robot = HardwareRobot(link, cfg, limits=limits, recorder=rec, **(robot_options or {}))
            if on_start is not None:  # e.g. the live view, which reads the robot's counters
                on_start(robot)
            gc.freeze()  # what exists now is not garbage; and a collection is a pause in the middle of a tick
            gc.disable()
            res = run_hops(cfg, robot, rec, on_hop)
            if res.status == "interrupted":  # the loop cannot tell Ctrl-C from SIGTERM; stop can
                res.reason = res.reason.replace("by the user", f"by {stop.what}", 1)
            status, reason, end = res.status, res.reason, res.status
    except RunAborted as e:
        status, reason, end = "aborted", e.message, e.kind
        advice = e.advice
    except ProtocolMismatch as e:
        status, reason, end = "aborted", f"{e}; nothing was armed", "protocol_mismatch"
    except LinkError as e:
        kind = type(e).__name__
        status, reason, end = "aborted", f"{e}", {"LinkTimeout": "no_answer", "LinkDisconnected": "disconnected"
                                                  }.get(kind, "link_error")
    except KeyboardInterrupt:
        where = (f"during hop {len(rec.steps_rows)}" if robot is not None
                 else "before arming (connecting to the device); nothing was armed")
        status, reason, end = "interrupted", f"interrupted by {stop.what} {where}", "interrupted"
    except Exception as e:  # noqa: BLE001 - any failure must still end in zero current and a status
        if e is rec.write_error:  # a full disk, not a bug: said in one line once the device is safe
            status, reason, end = "error", _write_failed(e), "write_failed"
        else:
            status, reason, end = "error", f"{type(e).__name__}: {e}", "exception"
            traceback.print_exc()  # a bug: the status says what, stderr says where
    finally:
        with shielded():
            if link is not None:
                disarm_acked = close_and_log(link, rec)  # zero current and DISARM before anything else
            if gc_was_enabled:
                gc.enable()
            restore_sched()
            try:
                rec.close()  # the logs' last rows: on a full disk this is where the failure shows
            except OSError as exc:
                if end != "write_failed":
                    status, reason, end = "error", _write_failed(exc, status, reason), "write_failed"
            wall = time.perf_counter() - wall0
            if res is None:
                res = LoopResult(steps=list(rec.steps_rows), status=status, reason=reason,
                                 sim_time_s=robot.t if robot is not None else 0.0, wall_s=wall)
            summary = summarize(cfg, res)
            summary.update(status=status, reason=reason, end=end, dry_run=dry_run, port=port,
                           armed=robot is not None and robot.armed_at_s is not None,
                           disarm_acked=disarm_acked, device=hw_meta.get("device", {}))
            summary.update(_timing(robot))
            summary.update(link_stats(link))
            degraded = degraded_reason(summary) if status in COMPLETED_STATUSES else None
            if degraded is not None:
                status, end = "completed_degraded", "completed_degraded"
                reason = degraded + (f"; {reason}" if reason else "")
                advice = advice or DEGRADED_ADVICE
                summary.update(status=status, reason=reason, end=end)
            summary["advice"] = advice
            if advice:  # status.json's reason keeps what to try, as before; the terminal shows it as lines
                reason += advice_suffix(advice)
                summary["reason"] = reason
            if run is not None:
                try:
                    run.write_json("summary.json", clean_json(summary))
                except OSError as exc:
                    rec.write_error = rec.write_error or exc
                    if end != "write_failed":
                        status, reason, end = ("error", _write_failed(exc, status, reason) + "; no summary.json",
                                               "write_failed")
                # on a full disk status.json is rewritten in place, over its reserve (RunWriter)
                run.write_status(status, reason, len(rec.steps_rows))
                try:
                    run.close()
                except OSError as exc:
                    rec.write_error = rec.write_error or exc
    if rec.write_error is not None:  # as simulate: status.json says "error", the command one line, exit 2
        raise rec.write_error
    return HardwareRunResult(cfg, list(rec.steps_rows), summary, run.path if run else None, status, reason)


def _write_failed(exc: OSError, status: str = "", reason: str = "") -> str:
    """status.json's reason when the run directory could not be written, and how the run had
    ended before that (``status``, ``reason``), if it had."""
    ended = f" (the run had ended {status}{': ' + reason if reason else ''})" if status else ""
    return f"writing the run directory failed: {exc}{ended}"


def close_and_log(link: HostLink, rec) -> bool:
    """Zero current and DISARM (:meth:`HostLink.close`), then log the zero command in
    commands.csv as it went: kind ``close`` if it was written to the link, ``close_unsent`` if
    the write failed (a dead device). Logged after the send, so the log never claims a zero
    that did not leave. Returns whether the DISARM was acknowledged."""
    had_session = link.ident is not None
    acked = link.close()
    sent = getattr(link, "close_command", None)
    if had_session and sent is not None:
        tx_s, seq, cmd, ok = sent
        rec.command(tx_s, seq, cmd, 0.0, 0.0, math.nan, "close" if ok else "close_unsent")
    return acked


def update_metadata(run: RunWriter, hw: dict) -> None:
    import json

    meta = json.loads((run.path / "metadata.json").read_text())
    meta["hardware"] = hw
    run.write_json("metadata.json", meta)


def _timing(robot: HardwareRobot | None) -> dict:
    keys = ("latency_ms_p50", "latency_ms_p99", "latency_ms_p999", "latency_ms_max", "latency_ms_mean")
    if robot is None:
        return {**{k: math.nan for k in keys}, "missed_deadlines": 0, "missed_deadline_share": math.nan}
    return robot.timing()


def link_stats(link: HostLink | None) -> dict:
    if link is None:
        return {"crc_errors": 0, "malformed_frames": 0, "lost_frames": 0}
    st = link.stats
    last = link.last_telemetry
    return {
        "crc_errors": st.crc_errors,
        "malformed_frames": st.malformed,
        "lost_frames": st.lost_frames,
        "reordered_frames": st.reordered,
        "seq_discontinuities": st.seq_discontinuities,
        "clamped_commands": st.clamped_commands,
        "device_rx_errors": last.tel.rx_errors if last is not None else None,
        "link": st.as_dict(),
    }


def run_hardware_config(config_path: str | Path, port: str, overrides: list[str] | None = None,
                        seed: int | None = None, **kwargs) -> HardwareRunResult:
    """Load a config file (with `--set`-style overrides) and run it on hardware: the notebook entry point."""
    cfg, _ = load_experiment(config_path, overrides, seed)
    return run_hardware(cfg, cfg.link.with_port(port),
                        HardwareOptions(overrides=overrides, stem=Path(config_path).stem, **kwargs))
