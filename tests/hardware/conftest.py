"""Fixtures for the link tests: a trivial plant and the device state machine behind a real pty."""
from __future__ import annotations

import errno
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from frankctl.hardware.cdevice import DEVICE_KINDS, make_device
from frankctl.hardware.device import DeviceConfig, FaultConfig, RawSample
from frankctl.hardware.pty import open_raw_pty
from frankctl.hardware.protocol import EncoderScaling


class FakePlant:
    """Holds still at a plausible pose; reports the applied current as the measured one."""

    def __init__(self, scaling: EncoderScaling | None = None):
        self.scaling = scaling or EncoderScaling()
        self.u = (0.0, 0.0)
        self.max_abs_u = 0.0
        self.active_faults = 0
        self.pose = dict(L=0.543, La=0.01, theta=0.05, x=1.25, y=0.60)

    def read_raw(self) -> RawSample:
        return RawSample.from_si(self.scaling, **self.pose, i_leg_A=self.u[0], i_hip_A=self.u[1],
                                 faults=self.active_faults)

    def apply_current(self, u_leg_A: float, u_hip_A: float) -> None:
        self.u = (u_leg_A, u_hip_A)
        self.max_abs_u = max(self.max_abs_u, abs(u_leg_A), abs(u_hip_A))


class PtyDevice:
    """DeviceProtocol on a pty master in a thread, the way the emulator will run it.

    clock="realtime": ticks every tick_us of wall time whatever the host does;
    clock="lockstep": a tick (time unchanged) per session opened, then one 1-tick step per
    accepted COMMAND, on simulated time.
    """

    def __init__(self, config: DeviceConfig | None = None, faults: FaultConfig | None = None,
                 clock: str = "realtime", device: str = "python"):
        self.plant = FakePlant((config or DeviceConfig()).scaling)
        self.kind = device
        self.dev = make_device(device, self.plant, config, faults, now_us=0)
        self.clock = clock
        self.master, self.slave, self.path = open_raw_pty()
        os.set_blocking(self.master, False)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.tx_overflow = 0
        self._master_open = True
        self._t0 = time.perf_counter_ns()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def now_us(self) -> int:
        return (time.perf_counter_ns() - self._t0) // 1000

    def __enter__(self) -> "PtyDevice":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(2.0)
        if self._master_open:
            os.close(self.master)
            self._master_open = False
        os.close(self.slave)

    def _write(self, data: bytes) -> None:
        while data:
            try:
                n = os.write(self.master, data)
            except BlockingIOError:
                self.tx_overflow += 1  # host not reading: drop, as a UART would
                return
            except OSError:
                return
            data = data[n:]

    def _run(self) -> None:
        tick_us = 1_000_000 // self.dev.config.tick_rate_hz
        sim_us = 0
        next_tick = 0
        while not self._stop.is_set():
            timeout = 0.01 if self.clock == "lockstep" else max(0.0, (next_tick - self.now_us()) / 1e6)
            rl = [self.master] if self._master_open else []
            try:
                ready = select.select(rl, [], [], timeout)[0] if rl else (time.sleep(timeout) or [])
            except (OSError, ValueError):
                return
            data = b""
            if ready:
                try:
                    data = os.read(self.master, 4096)
                except OSError as e:
                    if e.errno not in (errno.EAGAIN, errno.EIO):
                        return
            with self.lock:
                if self.clock == "lockstep":
                    hellos, before = self.dev.stats.hellos, self.dev.stats.commands_received
                    out = self.dev.on_bytes(data, sim_us) if data else b""
                    if self.dev.stats.hellos != hellos:
                        out += self.dev.tick(sim_us)
                    for _ in range(self.dev.stats.commands_received - before):
                        sim_us += tick_us
                        out += self.dev.tick(sim_us)
                else:
                    now = self.now_us()
                    out = self.dev.on_bytes(data, now) if data else self.dev.service(now)
                    if now >= next_tick:
                        out += self.dev.tick(now)
                        next_tick += tick_us
                        if next_tick < now:
                            next_tick = now + tick_us  # overran: skip ticks rather than burst
                if self._master_open:
                    self._write(out)
                if self.dev.disconnected and self._master_open:
                    os.close(self.master)  # the host's next read fails like a pulled cable
                    self._master_open = False
                    # ... and the device keeps ticking: its watchdog must still stop the motors


def need_c_device() -> None:
    """The C firmware needs a C compiler: skipped locally without one, a failure under CI=true."""
    from frankctl.hardware.cdevice import FirmwareBuildError, load_library

    try:
        load_library()
    except FirmwareBuildError as e:
        if os.environ.get("CI", "").lower() == "true":
            raise
        pytest.skip(f"C firmware unavailable: {e}")


@pytest.fixture(params=DEVICE_KINDS)
def device_kind(request) -> str:
    """Each device-driving test runs against the Python device and the C reference firmware."""
    if request.param == "c":
        need_c_device()
    return request.param


@pytest.fixture
def fake_plant():
    return FakePlant()


@pytest.fixture
def pty_device(device_kind):
    made = []

    def make(**kw) -> PtyDevice:
        kw.setdefault("device", device_kind)
        d = PtyDevice(**kw).__enter__()
        made.append(d)
        return d

    yield make
    for d in made:
        d.__exit__(None, None, None)


# ---------------------------------------------------------------------------------------------
# run-hardware and the emulator: the simulated FRANK behind a real pty (no mock port)

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "frankctl.cli.hardware_cmd"]


def hw_config(*overrides: str, name: str = "apex_height.yaml"):
    from frankctl.config.load import load_experiment

    cfg, _ = load_experiment(ROOT / "configs" / name, list(overrides))
    return cfg


@pytest.fixture(scope="session")
def compiled():
    """Compile host loop and plant once in this process, before any subprocess needs the cache."""
    from frankctl.experiments.hardware import warm_host
    from frankctl.hardware.emulated_plant import warm_plant

    cfg = hw_config("commands.hops=1")
    warm_host(cfg)
    warm_plant(cfg)
    return cfg


@pytest.fixture
def emulator(compiled, device_kind):
    """In-process emulator factory: ``emulator(cfg, clock=..., faults=[...], **Emulator kwargs)``,
    with the Python device and with the C firmware (``device_kind``)."""
    from frankctl.hardware.emulator import Emulator
    from frankctl.hardware.emulator_faults import EmulatorFaults

    made = []

    def make(cfg, faults=(), **kw):
        kw.setdefault("device_kind", device_kind)
        em = Emulator(cfg, faults=EmulatorFaults.parse(list(faults), cfg.seed), **kw).__enter__()
        made.append(em)
        return em

    yield make
    for em in made:
        em.stop()


class EmulatorProcess:
    """`frankctl emulate` in its own process; its first stdout line is the port."""

    def __init__(self, args: list[str], stats: Path, device: str = "python"):
        self.stats_path = stats
        self.proc = subprocess.Popen(CLI + ["emulate", *args, "--device", device, "--stats", str(stats), "--quiet"], cwd=ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.url = self.proc.stdout.readline().strip()
        if not self.url:
            raise RuntimeError(f"emulator did not start: {self.proc.stderr.read()}")

    def stop(self) -> dict:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        return json.loads(self.stats_path.read_text()) if self.stats_path.exists() else {}


@pytest.fixture
def emulator_process(compiled, tmp_path, device_kind):
    made = []

    def make(*args: str) -> EmulatorProcess:
        ep = EmulatorProcess(list(args), tmp_path / f"emulator{len(made)}.json", device_kind)
        made.append(ep)
        return ep

    yield make
    for ep in made:
        ep.stop()
