"""`frankctl emulate`: the simulated FRANK behind the device side of the serial protocol.

The firmware logic is :class:`~frankctl.hardware.device.DeviceProtocol`, unchanged, or with
``device_kind="c"`` (``--device c``) the reference C firmware of ``firmware/`` through its POSIX
port (:class:`~frankctl.hardware.cdevice.CDevice`, the same interface); the robot
under it is the project's simulator (the plant pieces of :class:`~frankctl.sim.robot.SimRobot`:
the config's plant parameters with their mismatch, its sensor noise, quantisation and delay, its
ground), reached through the device's ``Plant`` interface. The link is a raw pseudo-terminal or
a TCP socket on loopback, so ``run-hardware`` talks to it exactly as it talks to FRANK.

Clocks:

- ``realtime``: the device ticks every 1/tick_rate s of wall time whatever the host does. Each
  tick integrates the plant one control period under the current setpoint, then samples. Tick
  timestamps are the nominal tick times (a firmware timer is exact; scheduling jitter of this
  process is not the robot's), and a tick this process overslept still runs on the device
  (watchdog, horizon playback, one plant period) but its telemetry is skipped, as a UART that
  cannot keep up would lose it.
- ``lockstep``: one plant step and one tick per accepted COMMAND, and a tick without a step
  after every answered request (HELLO, CLEAR_FAULT, ARM, ...), so the host always has a sample
  to answer. Device time is simulated time: nothing depends on wall time, so a run against it
  repeats exactly and matches ``frankctl simulate``. The protocol watchdog runs on that time too,
  so it cannot trip while the device waits; a second, wall-clock watchdog does: armed and no
  accepted COMMAND for ``wall_watchdog_ms`` (default 1000 ms) of wall time zeroes the current and
  latches WATCHDOG, so a host that died or stalled never leaves the device driving current. A
  stall lasts until the host gives up (and the wall-clock watchdog trips), and ``delay`` holds
  frames until later ticks.

Staging: the robot is held at the config's initial state (the apex, moving at ``initial.xdot``)
until the first COMMAND applied while armed, like an operator holding it until the run starts. A new
session (HELLO) after that re-stages it with the config's seed, so repeated runs against one
emulator repeat.

Faults (``--fault``, repeatable; times are seconds of run time, i.e. since the robot was
released): ``drop:P`` / ``corrupt:P`` / ``garbage:P`` share of device->host frames lost /
with one byte changed / preceded by random bytes; ``forge:P`` share with one payload byte
changed under a recomputed, valid CRC (what CRC-16 lets through once in 65536 random
corruptions: only the host's plausibility checks stand between it and the controller); ``drop-rx:P`` / ``corrupt-rx:P`` the same for
what the host sends; ``delay:MS`` every outgoing frame late by MS ms; ``stall:T,DUR`` the
firmware stops communicating for DUR s (its safety tick, the watchdog, keeps running);
``disconnect:T`` the cable is pulled (the link closes for good, the device keeps running);
``reset:T`` the device reboots.
"""
from __future__ import annotations

import errno
import gc
import json
import math
import os
import select
import socket
import sys
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from frankctl.config.schema import ExperimentConfig
from frankctl.layout import M_CONTACT, M_L, M_LA, M_LEN, M_TH, M_X, M_Y
from frankctl.build import initial_flight_state
from frankctl.build import make_sim_robot
from frankctl.model.hybrid import STANCE, stance_grf
from frankctl.sim import plant as pl

from .cdevice import make_device
from .device import DeviceConfig, FaultConfig, RawSample
from .pty import open_raw_pty
from .protocol import ChannelScale, EncoderScaling, amps_to_mA, fault_names, si_to_counts

# 1e8 counts per metre / radian: 10 nm and 10 nrad steps keep the wire's quantisation far below
# the simulator's own sensor model, and i32 still spans +-21 m of hip travel.
FINE_SCALING = EncoderScaling(*(ChannelScale(1e8) for _ in range(5)))
CLOCKS = ("realtime", "lockstep")
DEFAULT_WALL_WATCHDOG_MS = 1000  # lockstep: wall time without a COMMAND that trips WATCHDOG


class FaultSpecError(ValueError):
    pass


# The host gives up on a device silent for link.no_answer_s (0.25 s by default): a frame delayed
# past a second tests nothing a shorter one does not.
MAX_FAULT_DELAY_MS = 1000.0


@dataclass
class EmulatorFaults:
    """Parsed ``--fault`` options: per-frame rates for the device, scheduled events for us."""

    rates: FaultConfig = field(default_factory=FaultConfig)
    stall: list[tuple[float, float]] = field(default_factory=list)  # (run time s, duration s)
    disconnect_at: float | None = None
    reset_at: list[float] = field(default_factory=list)

    @classmethod
    def parse(cls, specs: list[str] | tuple[str, ...], seed: int = 0) -> "EmulatorFaults":
        out = cls(rates=FaultConfig(seed=seed))
        rate_fields = {"drop": "drop_tx", "corrupt": "corrupt_tx", "forge": "forge_tx", "garbage": "garbage_tx",
                       "drop-rx": "drop_rx", "corrupt-rx": "corrupt_rx"}
        for spec in specs:
            kind, _, arg = spec.partition(":")
            kind = kind.strip().lower()
            try:
                vals = [float(v) for v in arg.split(",")] if arg.strip() else []
            except ValueError:
                raise FaultSpecError(f"--fault {spec!r}: arguments must be numbers") from None
            if any(not math.isfinite(v) or v < 0 for v in vals):
                raise FaultSpecError(f"--fault {spec!r}: arguments must be finite and >= 0")

            def need(n: int) -> None:
                if len(vals) != n:
                    raise FaultSpecError(f"--fault {spec!r}: '{kind}' takes {n} argument(s)")

            if kind in rate_fields:
                need(1)
                if vals[0] > 1:
                    raise FaultSpecError(f"--fault {spec!r}: a rate is a share in [0, 1]")
                setattr(out.rates, rate_fields[kind], vals[0])
            elif kind == "delay":
                need(1)
                if vals[0] > MAX_FAULT_DELAY_MS:
                    raise FaultSpecError(f"--fault {spec!r}: a delay is at most {MAX_FAULT_DELAY_MS:g} ms (the "
                                         "host gives up on a device silent for link.no_answer_s, 0.25 s by default)")
                out.rates.delay_tx_us = int(round(vals[0] * 1000))
            elif kind == "stall":
                need(2)
                out.stall.append((vals[0], vals[1]))
            elif kind == "disconnect":
                need(1)
                out.disconnect_at = vals[0]
            elif kind == "reset":
                need(1)
                out.reset_at.append(vals[0])
            else:
                raise FaultSpecError(
                    f"--fault {spec!r}: unknown fault '{kind}' (drop, corrupt, forge, garbage, drop-rx, corrupt-rx, "
                    "delay, stall, disconnect, reset)")
        return out


class _NoiseSchedule:
    """Sensor-noise rows in the order SimRobot uses them.

    SimRobot draws (chunk x channels) blocks of standard normals and uses one row a tick. A block
    ends at a change of the contact flag (the sample that shows it used the old block's row; the
    next tick, which commands without sampling, is the new block's row 0), after the tick that
    passes an apex following a take-off, or when it is used up; SimRobot's returns for the
    host's own reasons (a touch-down the estimate accepts ticks after the switch closed, the
    settled-foot re-plan) do not end one. The emulator knows all three from the plant and the
    samples, so it can replay the same rows: that is what makes a noisy lockstep run match
    ``simulate``. If SimRobot changes how it draws noise, this must follow (the lockstep
    replay test, tests/hardware/test_hw_run.py, fails loudly if it does not).
    """

    def __init__(self, rng: np.random.Generator, chunk: int, noisy: bool):
        self.rng, self.chunk, self.noisy = rng, chunk, noisy
        self.block: np.ndarray | None = None
        self.row = 0
        self._zero = np.zeros(pl.N_CH)

    def _new_block(self, row: int) -> None:
        self.block = self.rng.standard_normal((self.chunk, pl.N_CH)) if self.noisy else None
        self.row = row

    def sample_row(self) -> np.ndarray:
        if self.block is None and self.noisy:
            self._new_block(self.row)
        return self.block[self.row] if self.noisy else self._zero

    def contact_changed(self) -> None:
        self._new_block(0)

    def stepped(self, hop_ended: bool) -> None:
        self.row += 1
        if hop_ended or self.row >= self.chunk:
            self.block = None
            self.row = 0


class SimPlant:
    """The simulator as the device firmware's ``Plant``: encoders, contact switch, motor currents."""

    def __init__(self, cfg: ExperimentConfig, scaling: EncoderScaling = FINE_SCALING):
        self.cfg = cfg
        self.scaling = scaling
        self.u = (0.0, 0.0)
        self.max_abs_u = 0.0
        self.restages = 0
        self.stage()
        self.restages = 0

    def stage(self) -> None:
        """Put the robot at the config's initial state, held, with fresh seeded noise and ground."""
        self.robot = robot = make_sim_robot(self.cfg)
        robot.reset(initial_flight_state(self.cfg))
        noisy = bool(np.any(robot.sc[pl.SC_NOISE:pl.SC_NOISE + 5] > 0))
        self.noise = _NoiseSchedule(robot.rng, robot.trace.shape[0], noisy)
        self.meas = np.zeros(M_LEN)
        self.hop = 0
        self.released = False
        self.fallen = pl.FALL_NONE
        self.steps = 0
        self._contact = 0.0  # what the host's estimator believes before its first sample: flight
        self._counts = None
        self._contact_flag = False
        self.restages += 1

    @property
    def t(self) -> float:
        """Run time: plant seconds since release."""
        return self.robot.t

    def release(self) -> None:
        self.released = True

    def read_raw(self) -> RawSample:
        # Sampling twice at one instant (a session tick, an arm tick) must read the same thing
        # and must not consume a noise row or a delay-ring slot the simulator would not.
        if self._counts is None:
            self._sample(self.noise.sample_row())
            m = self.meas
            if m[M_CONTACT] != self._contact:
                self._contact = m[M_CONTACT]
                self.noise.contact_changed()
            self._counts = si_to_counts(self.scaling, m[M_L], m[M_LA], m[M_TH], m[M_X], m[M_Y])
            self._contact_flag = m[M_CONTACT] > 0.5
        return RawSample(self._counts, amps_to_mA(self.u[0]), amps_to_mA(self.u[1]), self._contact_flag, 0)

    def _sample(self, noise_row: np.ndarray) -> None:
        """One sensor sample of the plant into self.meas (the simulator's sensor model)."""
        r = self.robot
        pl.sample_sensors(r.ps, r.sc, r.ring, noise_row, r.p, self.meas)

    def apply_current(self, u_leg_A: float, u_hip_A: float) -> None:
        self.u = (u_leg_A, u_hip_A)
        self.max_abs_u = max(self.max_abs_u, abs(u_leg_A), abs(u_hip_A))

    def step(self) -> None:
        """One control period under the held currents, as SimRobot's tick loop does it."""
        if not self.released or self.fallen:
            return  # held by the operator, or lying on the floor
        fall, hop_ended = self._advance()
        self.steps += 1
        self._counts = None
        if fall != pl.FALL_NONE:
            self.fallen = fall
            return
        if hop_ended:
            self._record_hop()
            self.hop += 1
            self.robot.new_hop(self.hop)  # the next foothold's ground height, as in the simulator
        self.noise.stepped(hop_ended)

    def _advance(self) -> tuple[int, bool]:
        """The plant one period on under self.u: (fall code, whether the hop's apex was passed)."""
        r = self.robot
        ps, p = r.ps, r.p
        u_leg, u_hip = self.u
        if int(ps[pl.PS_PHASE]) == STANCE:
            _, grf_n = stance_grf(ps[pl.PS_XS:pl.PS_XS + 6], u_leg, u_hip, p)
            ps[pl.PS_NEG_GRF] = ps[pl.PS_NEG_GRF] + 1 if grf_n < 0.0 else 0.0
        apex = pl.integrate_tick(ps, u_leg, u_hip, r.sg, p, r.hs)
        return pl.fall_check(ps, r.sg, p), apex == 1 and r.hs[pl.HS_T_TO] == r.hs[pl.HS_T_TO]

    def _record_hop(self) -> None:
        """Called with the hop's record complete, before the next hop resets it."""


class MujocoSimPlant(SimPlant):
    """The MuJoCo plant (plant.engine: mujoco) as the device firmware's ``Plant``: the same
    staging, noise schedule and hop counting as :class:`SimPlant`, stepped by MuJoCo."""

    def _sample(self, noise_row: np.ndarray) -> None:
        self.robot.sample(noise_row, self.meas)

    def _advance(self) -> tuple[int, bool]:
        r = self.robot
        u_leg, u_hip = self.u
        prev = r._state
        r.plant.step(u_leg, u_hip)
        r._state = r.plant.state()
        apex = r.hop.after_step(r.plant.t, 0.0, float("nan"), u_leg, prev, r._state)
        return r.hop.fall(r.plant.t, r._state), apex == 1

    def _record_hop(self) -> None:
        # the plant's truth of each hop, for grading a run by what the robot did rather than by
        # the host's estimate (tools/mujoco_table.py)
        r = self.robot
        self.truth_hops.append({"step": self.hop, "h_apex": r.hs[pl.HS_Y_APEX], "xdot_apex": r.hs[pl.HS_XD_APEX],
                                "foot_x": r.hs[pl.HS_FOOT_X], "ground_y": r.hs[pl.HS_GROUND_Y],
                                **r.step_extras()})

    def stage(self) -> None:
        super().stage()
        self.truth_hops: list[dict] = []


def make_plant(cfg: ExperimentConfig, scaling: EncoderScaling = FINE_SCALING) -> SimPlant:
    """The emulated robot of cfg's plant engine."""
    stepped = cfg.plant.engine == "mujoco" or cfg.ground.contact == "compliant"  # both MujocoRobot's loop
    return MujocoSimPlant(cfg, scaling) if stepped else SimPlant(cfg, scaling)


def warm_plant(cfg: ExperimentConfig) -> None:
    """Compile (or load from numba's cache) every plant call, before the device starts ticking:
    a first call that compiles for seconds would stall the firmware loop and trip its watchdog."""
    sp = make_plant(cfg)
    sp.release()
    for _ in range(3):
        sp.read_raw()
        sp.step()
    xs = np.zeros(6)
    xs[1] = cfg.robot.L0
    stance_grf(xs, 0.0, 0.0, cfg.robot.to_array())


# ---------------------------------------------------------------------------------------------
# Transports: bytes in and out, never blocking the tick.


class _PtyTransport:
    def __init__(self):
        self.master, self.slave, self.path = open_raw_pty()
        os.set_blocking(self.master, False)
        self.open = True
        self.tx_overflow = 0

    @property
    def url(self) -> str:
        return self.path

    def rlist(self) -> list:
        return [self.master] if self.open else []

    def read(self, ready: list) -> bytes:
        if not self.open or self.master not in ready:
            return b""
        try:
            return os.read(self.master, 65536)
        except BlockingIOError:
            return b""
        except OSError as e:
            if e.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes) -> None:
        if not (data and self.open):
            return
        try:
            os.write(self.master, data)  # a partial write tears a frame, as an overrun UART would
        except BlockingIOError:
            self.tx_overflow += 1  # nobody reading: drop, never delay the tick
        except OSError:
            self.tx_overflow += 1

    def pull_cable(self) -> None:
        # Closing the master hangs up the slave: the host's next read fails like a pulled cable.
        if self.open:
            self.open = False
            os.close(self.master)
            os.close(self.slave)

    def close(self) -> None:
        self.pull_cable()


class _TcpTransport:
    """One host at a time on 127.0.0.1; the device keeps ticking with nobody connected."""

    def __init__(self, port: int):
        self.server = socket.create_server(("127.0.0.1", port))
        self.server.setblocking(False)
        self.port = self.server.getsockname()[1]
        self.conn: socket.socket | None = None
        self.open = True
        self.tx_overflow = 0
        self.connections = 0

    @property
    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    def rlist(self) -> list:
        if not self.open:
            return []
        return [self.server] + ([self.conn] if self.conn is not None else [])

    def _drop_conn(self) -> None:
        if self.conn is not None:
            try:
                self.conn.close()
            finally:
                self.conn = None

    def read(self, ready: list) -> bytes:
        if not self.open:
            return b""
        if self.server in ready:
            try:
                c, _ = self.server.accept()
            except BlockingIOError:
                c = None
            if c is not None:
                if self.conn is not None:
                    c.close()  # a second host would fight the first for the robot
                else:
                    c.setblocking(False)
                    c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # 43-byte frames must not wait
                    self.conn = c
                    self.connections += 1
        if self.conn is not None and self.conn in ready:
            try:
                data = self.conn.recv(65536)
            except BlockingIOError:
                return b""
            except OSError:
                data = b""
            if not data:
                self._drop_conn()
            return data
        return b""

    def write(self, data: bytes) -> None:
        if not (data and self.conn is not None):
            return
        try:
            self.conn.send(data)
        except BlockingIOError:
            self.tx_overflow += 1
        except OSError:
            self._drop_conn()

    def pull_cable(self) -> None:
        self._drop_conn()
        if self.open:
            self.open = False
            self.server.close()

    def close(self) -> None:
        self.pull_cable()


# ---------------------------------------------------------------------------------------------


class Emulator:
    """DeviceProtocol + SimPlant on a pty or a TCP port, under one of the two clocks.

    Use :meth:`serve` in the foreground (the CLI) or as a context manager, which serves from a
    thread (tests). All state changes happen under :attr:`lock`.
    """

    def __init__(self, cfg: ExperimentConfig, *, clock: str = "realtime", faults: EmulatorFaults | None = None,
                 tcp_port: int | None = None, device: DeviceConfig | None = None,
                 scaling: EncoderScaling = FINE_SCALING, log: Callable[[str], None] | None = None,
                 wall_watchdog_ms: int = DEFAULT_WALL_WATCHDOG_MS, device_kind: str = "python"):
        if clock not in CLOCKS:
            raise ValueError(f"clock must be one of {CLOCKS}, got {clock!r}")
        self.cfg = cfg
        self.clock = clock
        self.faults = faults or EmulatorFaults(rates=FaultConfig(seed=cfg.seed))
        if clock == "lockstep" and self.faults.rates.delay_tx_us:
            # In lockstep the device's time moves only with COMMANDs: a frame due "later" never
            # leaves, the HELLO answer first among them, and the handshake would wait forever.
            raise FaultSpecError("--fault delay: needs --clock realtime (a lockstep device's time moves only "
                                 "with commands, so a delayed frame would never be sent)")
        # The robot's own current limit unless told otherwise; the wire scaling is ours.
        base = device or DeviceConfig(u_max_A=min(cfg.robot.u_max, 32.767),
                                      overcurrent_A=min(cfg.robot.u_max * 4 / 3, 32.767))
        self.device_config = replace(base, scaling=scaling, tick_rate_hz=int(round(cfg.controller.rate_hz)))
        warm_plant(cfg)
        self.plant = make_plant(cfg, scaling)
        # python: DeviceProtocol; c: the reference firmware (firmware/) through its POSIX port
        self.device_kind = device_kind
        self.dev = make_device(device_kind, self.plant, self.device_config, self.faults.rates, now_us=0)
        self.transport = _TcpTransport(tcp_port) if tcp_port is not None else _PtyTransport()
        self.lock = threading.Lock()
        self.log = log or (lambda msg: None)
        self.tick_us = 1_000_000 // self.device_config.tick_rate_hz
        self.sim_us = 0
        self.overruns = 0
        self._late = np.zeros(1 << 17, dtype=np.int64)  # how late each real-time tick ran [us]
        self._n_late = 0
        self.events: list[dict] = []
        self._pending = sorted(
            [(t, "stall", d) for t, d in self.faults.stall]
            + ([(self.faults.disconnect_at, "disconnect", 0.0)] if self.faults.disconnect_at is not None else [])
            + [(t, "reset", 0.0) for t in self.faults.reset_at])
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.perf_counter_ns()
        self._last_faults = self.dev.faults
        self._last_armed = False
        if not 0 < wall_watchdog_ms <= 600_000:
            raise ValueError("wall_watchdog_ms must be in 1..600000")
        self.wall_watchdog_us = int(wall_watchdog_ms) * 1000
        self._last_cmd_wall_us = self.now_us()
        self.wall_watchdog_trips = 0

    @property
    def url(self) -> str:
        return self.transport.url

    def now_us(self) -> int:
        return (time.perf_counter_ns() - self._t0) // 1000

    # -- lifecycle ----------------------------------------------------------------------------

    def __enter__(self) -> "Emulator":
        self._thread = threading.Thread(target=self.serve, name="frank-emulator", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        self.transport.close()

    def serve(self) -> None:
        """Run until :meth:`stop` (or KeyboardInterrupt in the foreground)."""
        # Everything allocated so far (numba, numpy, the config) is never garbage: keep the
        # collector from walking it in the middle of a tick.
        gc.freeze()
        next_tick = self.now_us() + self.tick_us
        while not self._stop.is_set():
            if self.clock == "lockstep":
                timeout = 0.05
            else:
                wake = next_tick
                if self.dev.next_output_us is not None:
                    wake = min(wake, self.dev.next_output_us)
                timeout = max(0.0, (wake - self.now_us()) / 1e6)
            rl = self.transport.rlist()
            try:
                ready = select.select(rl, [], [], timeout)[0] if rl else (time.sleep(timeout) or [])
            except (OSError, ValueError):
                ready = []
            data = self.transport.read(ready)
            with self.lock:
                if self.clock == "lockstep":
                    out = self._lockstep(data)
                    self._wall_watchdog()
                else:
                    out, next_tick = self._realtime(data, next_tick)
                self._note_changes()
                self.transport.write(out)

    # -- clocks -------------------------------------------------------------------------------

    def _lockstep(self, data: bytes) -> bytes:
        dev = self.dev
        hellos, cmds, applied = dev.stats.hellos, dev.stats.commands_received, dev.stats.commands_applied
        out = dev.on_bytes(data, self.sim_us) if data else b""
        if dev.stats.hellos != hellos:
            self._new_session()
        n_cmd = dev.stats.commands_received - cmds
        if n_cmd:
            self._last_cmd_wall_us = self.now_us()
        if n_cmd == 0 and out:
            # An answered request (IDENT, ACK) comes with a sample of the same instant, so the
            # host always has one to answer: after ARM it is the run's first.
            out += dev.tick(self.sim_us)
        if dev.stats.commands_applied != applied:
            self.plant.release()
        for _ in range(n_cmd):
            self.plant.step()
            self.sim_us += self.tick_us
            self._scheduled(self.sim_us)
            out += dev.tick(self.sim_us)
        return out

    def _wall_watchdog(self) -> None:
        """Lockstep only: device time stands still without commands, so the protocol watchdog
        cannot see a dead host; wall time can (docs/protocol.md §8)."""
        dev = self.dev
        now = self.now_us()
        if not dev.armed:
            self._last_cmd_wall_us = now  # arming gives the host a full period for its first command
        elif now - self._last_cmd_wall_us > self.wall_watchdog_us:
            dev.trip_watchdog()
            self.wall_watchdog_trips += 1
            self._event("wall_watchdog", f"no COMMAND for {self.wall_watchdog_us // 1000} ms of wall time: "
                                         "current zeroed, WATCHDOG latched")

    def _realtime(self, data: bytes, next_tick: int) -> tuple[bytes, int]:
        dev = self.dev
        now = self.now_us()
        hellos, applied = dev.stats.hellos, dev.stats.commands_applied
        out = dev.on_bytes(data, now) if data else dev.service(now)
        if dev.stats.hellos != hellos:
            self._new_session()
        if dev.stats.commands_applied != applied:
            self.plant.release()
        if now >= next_tick:
            n = 1 + (now - next_tick) // self.tick_us
            # Every overslept tick still happens on the device (a firmware timer does not
            # oversleep): the plant is integrated period by period under the setpoint the device
            # had for it, so a command horizon plays on; only the last tick's TELEMETRY is sent.
            for i in range(n):
                self.plant.step()
                tick_at = next_tick + i * self.tick_us
                self._scheduled(tick_at)
                out += dev.tick(tick_at, send=i == n - 1)
            self.overruns += n - 1
            self._late[self._n_late % len(self._late)] = now - tick_at
            self._n_late += 1
            next_tick = tick_at + self.tick_us
        return out, next_tick

    def _new_session(self) -> None:
        if self.plant.released:
            self.plant.stage()
            self._event("restaged", "new session: robot re-staged at the initial state")

    def _scheduled(self, now_us: int) -> None:
        if not self.plant.released:
            return
        while self._pending and self.plant.t >= self._pending[0][0] - 1e-9:
            _, kind, dur = self._pending.pop(0)
            if kind == "stall":
                self.dev.inject_stall(now_us, int(round(dur * 1e6)))
                self._event("stall", f"firmware stalls for {dur:g} s")
            elif kind == "reset":
                self.dev.reset(now_us)
                self._event("reset", "device reboots")
            elif kind == "disconnect":
                self.transport.pull_cable()
                self._event("disconnect", "cable pulled: link closed, device keeps running")

    def _event(self, kind: str, msg: str) -> None:
        self.events.append({"kind": kind, "t_run_s": round(self.plant.t, 6), "device_us": self.sim_us
                            if self.clock == "lockstep" else self.now_us(), "message": msg})
        self.log(f"[{self.plant.t:8.3f} s] {msg}")

    def _note_changes(self) -> None:
        dev = self.dev
        if dev.faults != self._last_faults:
            new = dev.faults & ~self._last_faults
            if new:
                self._event("fault", f"fault latched: {'|'.join(fault_names(new))}")
            self._last_faults = dev.faults
        if dev.armed != self._last_armed:
            self._last_armed = dev.armed
            self._event("armed" if dev.armed else "disarmed", "armed" if dev.armed else "disarmed")
        if self.plant.fallen and not any(e["kind"] == "fell" for e in self.events):
            self._event("fell", f"robot fell: {pl.FALL_REASONS.get(self.plant.fallen, '?')}")

    # -- reporting ----------------------------------------------------------------------------

    def _lateness(self) -> dict:
        late = self._late[:min(self._n_late, len(self._late))]
        if not late.size:
            return {}
        return {"p50": float(np.percentile(late, 50)), "p99": float(np.percentile(late, 99)),
                "p999": float(np.percentile(late, 99.9)), "max": int(late.max()), "ticks": int(self._n_late)}

    def stats(self) -> dict:
        with self.lock:
            dev = self.dev
            return {
                "url": self.url,
                "clock": self.clock,
                "device_kind": self.device_kind,
                "device": asdict(dev.stats),
                "faults": fault_names(dev.faults),
                "armed": dev.armed,
                "setpoint_mA": list(dev.setpoint_mA),
                "plant_current_A": list(self.plant.u),
                "max_abs_current_A": self.plant.max_abs_u,
                "released": self.plant.released,
                "run_time_s": self.plant.t,
                "hops": self.plant.hop,
                "fallen": pl.FALL_REASONS.get(self.plant.fallen, "") if self.plant.fallen else "",
                "restages": self.plant.restages,
                "tx_overflow": self.transport.tx_overflow,
                "overruns": self.overruns,
                "wall_watchdog_ms": self.wall_watchdog_us // 1000,
                "wall_watchdog_trips": self.wall_watchdog_trips,
                "tick_late_us": self._lateness(),
                "events": list(self.events),
            }


def run_emulator(cfg: ExperimentConfig, *, clock: str = "realtime", faults: list[str] | tuple[str, ...] = (),
                 tcp_port: int | None = None, device: DeviceConfig | None = None,
                 scaling: EncoderScaling = FINE_SCALING, stats_path: Path | None = None,
                 announce: Callable[[str], None] | None = None, log: Callable[[str], None] | None = None,
                 rt_priority: int = 0, wall_watchdog_ms: int = 0, device_kind: str = "python",
                 on_serving: Callable[["Emulator"], None] | None = None) -> dict:
    """Serve in the foreground until Ctrl-C or SIGTERM; returns (and optionally writes) the stats.
    ``on_serving(emulator)`` is called once the port is announced (the live view hooks in here)."""
    import signal

    from .robot import realtime_scheduling

    em = Emulator(cfg, clock=clock, faults=EmulatorFaults.parse(list(faults), cfg.seed), tcp_port=tcp_port,
                  device=device, scaling=scaling, log=log,
                  wall_watchdog_ms=wall_watchdog_ms or DEFAULT_WALL_WATCHDOG_MS, device_kind=device_kind)
    prev = signal.getsignal(signal.SIGTERM)

    def _term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _term)
    sched, _ = realtime_scheduling(rt_priority)  # the process ends with the emulator
    if log is not None and rt_priority:
        log(f"emulator scheduling: {sched}")
    try:
        (announce or (lambda u: print(u, flush=True)))(em.url)
        if on_serving is not None:
            on_serving(em)
        em.serve()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, prev)
        em.transport.close()
        stats = em.stats()
        if stats_path is not None:
            Path(stats_path).write_text(json.dumps(stats, indent=2) + "\n")
    return stats


if __name__ == "__main__":  # pragma: no cover - `frankctl emulate` is the entry point
    sys.exit("use `frankctl emulate CONFIG` (or python -m frankctl.cli.hardware_cmd emulate CONFIG)")
