"""`frankctl sysid excite --port`: the excitation episodes on FRANK (or the emulator) over the serial link.

The currents come from the same :class:`frankctl.sysid.excite.Profile` as in simulation (servos,
chirps, bench steps; chirp phases drawn from the config's seed in the simulation's order), fed
with the measured sample instead of the simulated sensors. Each episode is its own armed
session: new session (HELLO; the emulator re-stages its robot), CLEAR_FAULT, the operator's
go-ahead unless ``assume_yes``, ARM, one COMMAND answering each TELEMETRY for ``duration_s``,
then zero current and DISARM before the operator resets the robot for the next one.

What the host cannot measure is not invented: ``held`` is 1 on bench rows only because the user
stated the body is clamped (``bench_clamped``; bench episodes are refused without it), and the
host checks the statement as far as it can: a bench episode stops the run if the body's measured
x or y moves by more than ``clamp_tol_m``. Drops start when the robot is released at the first
command; the predicted touch-down (for the hip's quiet time) uses the measured hip height at that
moment. An episode ends early ("caught") when the measured hip drops below ``sim.y_min`` or
|theta| exceeds ``sim.theta_max_deg``, as in simulation.

Safety, as run-hardware: the host clamps every current to the smaller of the robot's and the
device's u_max (HostLink), checks every sample against :class:`SafetyLimits` (leg length, SEA
travel, angle), device faults/reset/unexpected disarm and consecutive missed deadlines (the
device's ``cmd_seq`` echo); a trip, a silent device, a disconnect or Ctrl-C/SIGTERM ends the run,
and however it ends ``HostLink.close()`` sends zero current and DISARM before the logs are
written. Rows measured up to then are kept.

The run directory is the simulated excite's (config.yaml, metadata.json with a ``hardware``
block, trace.csv with the ``held`` column, summary.json, status.json) plus run-hardware's raw
``telemetry.csv`` and ``commands.csv``. In trace.csv the plant-truth columns hold what the host
knows: x, y, theta, L, La the measurement, thetad and Lad the servo's rate estimate, the other
rates, references and ground forces empty (NaN); u_leg/u_hip the currents that left the host
(clamped, mA-quantised).
"""
from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from frankctl.layout import M_CONTACT, M_L, M_LA, M_LEN, M_T, M_TH, M_X, M_Y
from frankctl.experiments.hardware import (COMMAND_COLUMNS, TELEMETRY_COLUMNS, HardwareRecorder, LineFile, PortError,
                                           close_and_log, ident_dict, link_stats, shielded, stop_signals,
                                           update_metadata, arm_prompt)
from frankctl.hardware.link import (DEFAULT_BAUD, HostLink, LinkError, ProtocolMismatch, TelemetrySample,
                                    UnsafeCommand)
from frankctl.hardware.safety import SafetyLimits, SafetyMonitor
from frankctl.hardware.protocol import AckStatus, Command, fault_names
from frankctl.hardware.robot import RunAborted
from frankctl.sysid.errors import SysidError
from frankctl.sysid.excite import (EXCITE_COLUMNS, BenchEpisode, ExciteConfig, ExciteResult, Profile,
                                   episode_rngs)

U32 = 1 << 32
_COL = {c: i for i, c in enumerate(EXCITE_COLUMNS)}


class LinkLog(HardwareRecorder):
    """run-hardware's raw link log (telemetry.csv, commands.csv) without its steps/trace files."""

    def __init__(self, run, t0: float | None = None):  # noqa: D107 - same fields as HardwareRecorder
        self.t0 = time.perf_counter() if t0 is None else t0
        self.steps_rows, self.run = [], run
        self._tel, self._cmd, self._trace = [], [], []
        self._oldest, self._last_flush = None, self.t0
        self._steps = None
        self._files = {} if run is None else {"telemetry": LineFile(run.path / "telemetry.csv", TELEMETRY_COLUMNS),
                                              "commands": LineFile(run.path / "commands.csv", COMMAND_COLUMNS)}
        self._write_trace = False
        self.write_error: OSError | None = None  # HardwareRecorder's: the first failed write (a full disk)


@dataclass
class ExciteHardwareResult:
    result: ExciteResult
    run_dir: Path | None
    status: str
    reason: str
    summary: dict


def check_hardware_config(cfg: ExciteConfig, bench_clamped: bool) -> None:
    """Refuse, before anything is opened, what the robot cannot do or the host cannot know."""
    if cfg.plant.scale:
        raise SysidError(f"plant.scale {cfg.plant.scale} describes a simulated robot; on hardware the robot is "
                         "what it is: drop the plant section (or --set plant.scale={}) with --port")
    bench = [i for i, ep in enumerate(cfg.episodes) if isinstance(ep, BenchEpisode)]
    if bench and not bench_clamped:
        raise SysidError(f"episodes {bench} are bench episodes: the body must be clamped in a fixture, and the host "
                         "cannot see a clamp. Pass --bench-clamped to state that it will be (their rows get held=1), "
                         "or leave them out of the config")


def run_excite_hardware(cfg: ExciteConfig, port: str, *, baud: int = DEFAULT_BAUD, assume_yes: bool = False,
                        confirm: Callable[[str], bool] | None = None, bench_clamped: bool = False,
                        out: Path | None = None, root: Path = Path("results"), overrides: list[str] | None = None,
                        argv: list[str] | None = None, stem: str = "sysid_excite",
                        limits: SafetyLimits | None = None, connect_timeout_s: float = 2.0,
                        no_answer_s: float = 0.25, clamp_tol_m: float = 0.005,
                        on_episode: Callable[[dict], None] | None = None) -> ExciteHardwareResult:
    """Run every episode of ``cfg`` on the device at ``port`` (any pyserial URL); writes a run directory.

    ``confirm(prompt) -> bool`` is asked before arming and before each episode unless ``assume_yes``;
    a False answer ends the run there (nothing further is armed).
    """
    from frankctl.sysid.logs import finish_excite_run, start_excite_run

    check_hardware_config(cfg, bench_clamped)
    # The port first: a port that cannot be opened is a bad --port (exit 2, nothing created, and
    # nothing sent, so no claim that zero current went anywhere), as in run-hardware.
    try:
        link: HostLink | None = HostLink(port, baud, u_max_A=cfg.robot.u_max)
    except LinkError as e:
        raise PortError(port, e) from None
    try:
        run = start_excite_run(out, cfg, overrides or [], argv, stem, root)
    except BaseException:
        link.close()  # nothing was armed; the port is not left open behind a refused --out
        raise
    rec = LinkLog(run)
    monitor = SafetyMonitor(limits or SafetyLimits.from_params(cfg.robot))
    hw_meta = {"port": port, "baud": baud, "host_u_max_A": cfg.robot.u_max, "bench_clamped": bench_clamped}
    blocks: list[np.ndarray] = []
    episodes: list[dict] = []
    status, reason, end = "error", "", "exception"
    disarm_acked: bool | None = None
    counters = {"commands": 0, "device_ticks": 0, "missed_deadlines": 0}
    try:
        with stop_signals():
            ident = link.connect(timeout_s=connect_timeout_s)
            hw_meta["device"] = ident_dict(ident)
            hw_meta["u_max_A"] = link.u_max_A
            update_metadata(run, hw_meta)
            if ident.tick_rate_hz != round(cfg.rate_hz):
                raise RunAborted("rate_mismatch", f"device ticks at {ident.tick_rate_hz} Hz, the config's rate_hz is "
                                                  f"{cfg.rate_hz:g}; nothing was armed")
            if not assume_yes and (confirm is None or not confirm(arm_prompt(ident, port, link.u_max_A, False))):
                raise RunAborted("not_confirmed", "arming was not confirmed (use --yes to skip the question); "
                                                  "nothing was armed")
            rng_ep, _ = episode_rngs(cfg.seed)
            dt = 1.0 / cfg.rate_hz
            t0, index = 0.0, 0
            for spec in cfg.episodes:
                for _ in range(spec.repeat):
                    phases = rng_ep.uniform(0, 2 * math.pi, 4)
                    if not isinstance(spec, BenchEpisode):
                        rng_ep.uniform(*spec.height)  # the simulation's draw: keeps later phases the same
                    if not assume_yes and not confirm(_episode_prompt(index, spec)):
                        raise RunAborted("not_confirmed", f"episode {index} was not confirmed; the run stops here")
                    rows, ended = _episode(link, cfg, spec, phases, rng_ep, index, t0, dt, monitor, rec,
                                           no_answer_s, clamp_tol_m, counters, blocks)
                    ep = {"episode": index, "kind": spec.kind, "t0": t0, "t1": t0 + rows * dt, "rows": rows,
                          "ended": ended}
                    episodes.append(ep)
                    if on_episode is not None:
                        on_episode(ep)
                    t0 += rows * dt + cfg.sim.gap_s
                    index += 1
            status, reason, end = "completed", "", "completed"
    except RunAborted as e:
        status, reason, end = "aborted", e.message, e.kind
    except ProtocolMismatch as e:
        status, reason, end = "aborted", f"{e}; nothing was armed", "protocol_mismatch"
    except UnsafeCommand as e:
        status, reason, end = "aborted", str(e), "unsafe_command"
    except LinkError as e:
        status, reason, end = "aborted", str(e), {"LinkTimeout": "no_answer", "LinkDisconnected": "disconnected"
                                                  }.get(type(e).__name__, "link_error")
    except KeyboardInterrupt:
        status, reason, end = "interrupted", "interrupted by the user", "interrupted"
    except Exception as e:  # noqa: BLE001 - any failure must still end in zero current and a status
        status, reason, end = "error", f"{type(e).__name__}: {e}", "exception"
        traceback.print_exc()
    finally:
        with shielded():
            if link is not None:
                disarm_acked = close_and_log(link, rec)  # zero current and DISARM before anything else
            rec.close()
            if len(episodes) < len(blocks):  # the episode the run stopped in
                n = len(blocks[-1])
                episodes.append({"episode": len(episodes), "kind": "?", "t0": float(blocks[-1][0, 0]) if n else 0.0,
                                 "t1": float(blocks[-1][-1, 0]) + 1.0 / cfg.rate_hz if n else 0.0, "rows": n,
                                 "ended": f"{status}: {reason}"})
                kinds = [ep.kind for ep in cfg.episodes for _ in range(ep.repeat)]
                episodes[-1]["kind"] = kinds[len(episodes) - 1]
            rows = np.vstack(blocks) if blocks else np.zeros((0, len(EXCITE_COLUMNS)))
            result = ExciteResult(EXCITE_COLUMNS, rows, episodes)
            summary = {"status": status, "reason": reason, "end": end, "port": port, "disarm_acked": disarm_acked,
                       "device": hw_meta.get("device", {}), **counters,
                       "max_consecutive_missed_limit": monitor.limits.max_missed_deadlines, **link_stats(link)}
            finish_excite_run(run, cfg, result, status, reason, summary)
    return ExciteHardwareResult(result, run.path, status, reason, summary)


def _episode_prompt(index: int, spec) -> str:
    if isinstance(spec, BenchEpisode):
        what = (f"bench, {spec.duration_s:g} s: body clamped in the fixture, leg hanging on its stop, "
                "hip free of obstacles")
    else:
        what = (f"drop, {spec.duration_s:g} s: hold the robot at rest, leg vertical, hip at "
                f"{spec.height[0]:g}-{spec.height[1]:g} m; release it when the motors start")
    return f"Episode {index} ({what}). Ready?"


def _episode(link: HostLink, cfg: ExciteConfig, spec, phases, rng_ep, index: int, t0: float, dt: float,
             monitor: SafetyMonitor, rec: LinkLog, no_answer_s: float, clamp_tol_m: float, counters: dict,
             blocks: list[np.ndarray]) -> tuple[int, str]:
    """One armed episode; its rows go into ``blocks`` as they are measured (kept if it aborts)."""
    link.connect()  # a new session: the device's sample counter and (emulator) robot start afresh
    ack = link.clear_fault()
    if ack.status != AckStatus.OK:
        raise RunAborted("device_fault", f"device faults {'|'.join(fault_names(ack.faults))} persist after "
                                         "CLEAR_FAULT; episode not armed")
    for s in link.poll_telemetry_all(0.0):
        rec.telemetry(s, False, 0)  # pre-arm traffic, for the record
    link.arm()
    s = _first_armed(link, rec, no_answer_s)
    held = isinstance(spec, BenchEpisode)
    n = int(round(spec.duration_s * cfg.rate_hz))
    rows = np.full((n, len(EXCITE_COLUMNS)), np.nan)
    blocks.append(rows[:0])
    meas = np.zeros(M_LEN)
    th_max = math.radians(cfg.sim.theta_max_deg)
    prof: Profile | None = None
    t_us0 = s.tel.t_us
    answered: tuple[int, int] | None = None  # (telemetry seq, command seq) of the last command
    prev_seq = s.seq
    xy0 = (s.si.x, s.si.y)
    ended = "completed"
    written = 0
    for i in range(n):
        if i > 0:
            samples = link.poll_telemetry_all(no_answer_s)
            if not samples:
                raise RunAborted("no_answer", f"no telemetry from the device for {1e3 * no_answer_s:.0f} ms")
            for k, smp in enumerate(samples):
                late = 0 if (answered is not None and answered[0] == prev_seq and smp.tel.cmd_seq == answered[1]) else 1
                prev_seq = smp.seq
                counters["device_ticks"] += 1
                counters["missed_deadlines"] += late
                rec.telemetry(smp, k == len(samples) - 1, late)
                trip = monitor.record_deadline(bool(late))
                if trip is not None:
                    raise RunAborted(trip.kind, trip.message)
            s = samples[-1]
        else:
            rec.telemetry(s, True, 0)
        trip = monitor.check_telemetry(s, expect_armed=True)
        if trip is not None:
            raise RunAborted(trip.kind, trip.message)
        si = s.si
        tau = ((s.tel.t_us - t_us0) % U32) / 1e6
        meas[M_T] = t0 + tau
        meas[M_TH], meas[M_L], meas[M_LA], meas[M_X], meas[M_Y] = si.theta, si.L, si.La, si.x, si.y
        meas[M_CONTACT] = 1.0 if s.contact else 0.0
        if held:
            moved = max(abs(si.x - xy0[0]), abs(si.y - xy0[1]))
            if moved > clamp_tol_m:
                raise RunAborted("not_clamped", f"bench episode {index}: the body moved {1e3 * moved:.1f} mm "
                                                f"(limit {1e3 * clamp_tol_m:g} mm): it is not clamped")
        elif si.y < cfg.sim.y_min or abs(si.theta) > th_max:
            ended = "caught: " + ("hip too low" if si.y < cfg.sim.y_min else "leg angle out of range")
            break
        if prof is None:
            t_td = math.inf if held else math.sqrt(2 * max(si.y - cfg.robot.L0, 0.0) / cfg.robot.g)
            prof = Profile(cfg, spec, phases, rng_ep, t_td)
        u_leg_req, u_hip_req = prof.command(tau, meas)
        cmd = link.send_command(u_leg_req, u_hip_req, s.seq)
        tx = time.perf_counter()
        answered = (s.seq, (link.tx_seq - 1) & 0xFFFF)
        counters["commands"] += 1
        rec.command(tx, answered[1], cmd, u_leg_req, u_hip_req, tx - s.host_rx_s, "control")
        r = rows[i]
        r[_COL["t"]], r[_COL["step"]], r[_COL["phase"]] = meas[M_T], index, meas[M_CONTACT]
        r[_COL["x"]], r[_COL["y"]], r[_COL["theta"]], r[_COL["L"]], r[_COL["La"]] = si.x, si.y, si.theta, si.L, si.La
        r[_COL["thetad"]], r[_COL["Lad"]] = prof.thd_m, prof.Lad_m
        r[_COL["u_leg"]], r[_COL["u_hip"]] = cmd.u_leg_A, cmd.u_hip_A
        r[_COL["m_theta"]], r[_COL["m_L"]], r[_COL["m_La"]] = si.theta, si.L, si.La
        r[_COL["m_x"]], r[_COL["m_y"]], r[_COL["m_contact"]] = si.x, si.y, meas[M_CONTACT]
        r[_COL["held"]] = 1.0 if held else 0.0
        written = i + 1
        blocks[-1] = rows[:written]
        rec.idle(s.host_rx_s + 0.6 * dt)
    # end of the episode: zero current, then DISARM (close() does it again at the end of the run)
    last = link.last_telemetry.seq if link.last_telemetry else 0
    link.send_command(0.0, 0.0, last)
    rec.command(time.perf_counter(), (link.tx_seq - 1) & 0xFFFF, Command(0, 0, 0, last), 0.0, 0.0, math.nan, "end")
    link.disarm()
    return written, ended


def _first_armed(link: HostLink, rec: LinkLog, timeout_s: float) -> TelemetrySample:
    until = time.perf_counter() + timeout_s
    while time.perf_counter() < until:
        samples = link.poll_telemetry_all(max(0.0, until - time.perf_counter()))
        k = max((i for i, s in enumerate(samples) if not s.armed), default=-1) + 1
        for s in samples[:-1] if k < len(samples) else samples:
            rec.telemetry(s, False, 0)
        if k < len(samples):
            return samples[-1]
        for s in samples:
            if s.faults:
                trip = SafetyMonitor(SafetyLimits(0, 1, 0, 1, 1)).check_device(s.faults, s.armed, True)
                raise RunAborted(trip.kind, trip.message)
    raise RunAborted("no_answer", "armed, but no armed telemetry came from the device")
