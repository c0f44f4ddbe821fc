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

Faults (``--fault``) are parsed in :mod:`frankctl.hardware.emulator_faults`; the plant under the
device is :mod:`frankctl.hardware.emulated_plant`; the links are :mod:`frankctl.hardware.transports`.
"""
from __future__ import annotations

import gc
import json
import select
import sys
import threading
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Callable

import numpy as np

from frankctl.config.schema import ExperimentConfig
from frankctl.sim import plant as pl

from .cdevice import make_device
from .device import DeviceConfig, FaultConfig
from .emulated_plant import FINE_SCALING, make_plant, warm_plant
from .emulator_faults import EmulatorFaults, FaultSpecError
from .protocol import EncoderScaling, fault_names
from .transports import PtyTransport, TcpTransport

CLOCKS = ("realtime", "lockstep")
DEFAULT_WALL_WATCHDOG_MS = 1000  # lockstep: wall time without a COMMAND that trips WATCHDOG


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
        self.transport = TcpTransport(tcp_port) if tcp_port is not None else PtyTransport()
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
            ready: list = []
            try:
                if rl:
                    ready = select.select(rl, [], [], timeout)[0]
                else:
                    time.sleep(timeout)  # nobody connected: the device still ticks on time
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
