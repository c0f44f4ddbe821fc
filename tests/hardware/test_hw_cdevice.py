"""The C reference firmware (firmware/) against the Python reference: decoder verdicts, the
device's bytes and state, and a whole lockstep run, equal."""
from __future__ import annotations

import csv
import os
import random
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pytest

from frankctl.hardware import fuzz
from frankctl.hardware.device import DeviceConfig, DeviceProtocol, FaultConfig
from frankctl.hardware.protocol import FrameDecoder, crc16

from .conftest import FakePlant, need_c_device

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _c_available():
    need_c_device()


def _bodies_py(dec: FrameDecoder, data: bytes) -> list[tuple[int, int]]:
    return [(f.msg_type, f.seq) for f in dec.feed(data)]


@pytest.mark.parametrize("to_device,seed", [(True, 0), (False, 1), (True, 7)])
def test_c_decoder_gives_the_python_decoders_verdicts(to_device, seed):
    """fuzz.py's seeded streams (every mutation, random chunking) through both decoders: the
    same frames come out, in the same order, and the same drops are counted the same way."""
    from cobs import cobs

    from frankctl.hardware.cdevice import CFrameDecoder

    rng = random.Random(seed)
    py, c = FrameDecoder(), CFrameDecoder()
    n_frames = 0
    for chunk in fuzz._chunks(rng, b"".join(w for _, _, w in fuzz.stream(rng, 20_000, to_device))):
        want = _bodies_py(py, chunk)
        got = c.feed(chunk)
        assert [(b[0], b[1] | b[2] << 8) for b, _ in got] == want
        for body, verdict in got:  # what the C decoder accepts has a good CRC and re-encodes
            assert crc16(body[:-2]) == int.from_bytes(body[-2:], "little")
            assert cobs.decode(cobs.encode(body)) == body
        n_frames += len(got)
    s = py.stats
    assert c.counts == {"frames": s.frames, "crc_errors": s.crc_errors, "malformed": s.malformed,
                        "unknown_type": s.unknown_type}
    assert n_frames > 5000 and s.crc_errors > 1000 and s.malformed > 500  # every verdict exercised


def _state(dev) -> tuple:
    st = asdict(dev.stats)
    return (dev.armed, dev.session, dev.faults, dev.setpoint_mA, dev.last_cmd_seq, st)


@pytest.mark.parametrize("seed", [2, 5])
def test_c_device_answers_byte_for_byte_like_the_python_device(seed):
    """Random host traffic (fuzz.py's to-device stream: every message, damaged and forged frames),
    ticks at random times, wire faults drawn on both sides from the same seed, plant faults
    switched on and off: after every call the C firmware has sent the same bytes as
    DeviceProtocol and is in the same state (armed, session, faults, setpoint, all counters)."""
    from frankctl.hardware.cdevice import CDevice

    cfg = DeviceConfig(u_max_A=10.0, overcurrent_A=12.0, watchdog_ms=5)
    faults = dict(seed=seed, drop_tx=0.02, corrupt_tx=0.02, forge_tx=0.01, garbage_tx=0.02, drop_rx=0.02,
                  corrupt_rx=0.01, delay_tx_us=0)
    pp, cp = FakePlant(), FakePlant()
    py = DeviceProtocol(pp, cfg, FaultConfig(**faults))
    c = CDevice(cp, cfg, FaultConfig(**faults))
    rng = random.Random(seed)
    now = 0
    items = fuzz.stream(rng, 30_000, to_device=True)
    sent = armed_checks = 0
    while True:
        wire = b"".join(w for _, _, w in (next(items, (None, None, b"")) for _ in range(20)))
        if not wire:
            break
        for chunk in fuzz._chunks(rng, wire):
            now += rng.choice((0, 100, 1000, 1000, 7000))
            if rng.random() < 0.01:
                pp.active_faults = cp.active_faults = rng.choice((0, 0, 16, 4))
            a, b = py.on_bytes(chunk, now), c.on_bytes(chunk, now)
            assert a == b
            if rng.random() < 0.3:
                a, b = py.tick(now), c.tick(now)
                assert a == b
            if rng.random() < 0.001:
                py.reset(now), c.reset(now)
            assert _state(py) == _state(c)
            assert pp.u == cp.u
            sent += len(a)
            armed_checks += py.armed
    assert sent > 100_000 and armed_checks > 100 and py.stats.commands_applied > 100
    assert py.stats.watchdog_trips > 0 and py.stats.injected_tx_forgeries > 0 and py.stats.injected_rx_drops > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_c_device_plays_horizons_like_the_python_device(seed):
    """A host that answers late, skips answers, sends horizons of random length (some longer
    than horizon_max), re-arms after the watchdog: both devices apply the same
    setpoint at every tick and agree on every horizon counter."""
    from frankctl.hardware.cdevice import CDevice
    from frankctl.hardware.protocol import Arm, ClearFault, Command, FrameDecoder, Hello, Telemetry, encode_frame

    cfg = DeviceConfig(u_max_A=10.0, watchdog_ms=3, horizon_max=12)
    pp, cp = FakePlant(), FakePlant()
    py, c = DeviceProtocol(pp, cfg), CDevice(cp, cfg)
    rng = random.Random(seed)
    dec = FrameDecoder()
    seq, now, tel = 500, 0, []

    def both(wire: bytes, t: int, tick: bool = False) -> None:
        a = py.tick(t) if tick else py.on_bytes(wire, t)
        b = c.tick(t) if tick else c.on_bytes(wire, t)
        assert a == b
        tel.extend(f.seq for f in dec.feed(a) if isinstance(f.msg, Telemetry))
        assert _state(py) == _state(c) and py.deadline_us == c.deadline_us and pp.u == cp.u

    for _ in range(3000):
        now += 1000
        both(b"", now, tick=True)
        if not py.armed:
            for m in (Hello(nonce=1), ClearFault(), Arm()):
                both(encode_frame(m, seq), now + 10)
                seq += 1
            continue
        if rng.random() < 0.25:
            continue  # no answer this tick: the horizon plays
        k = tel[-1 - min(len(tel) - 1, rng.choice((0, 0, 0, 1, 2, 5, 20, 70)))]
        n = rng.randrange(0, 20)
        h = tuple((rng.randrange(-15000, 15000), rng.randrange(-15000, 15000)) for _ in range(n))
        wire = encode_frame(Command(rng.randrange(-15000, 15000), rng.randrange(-15000, 15000), 0, k, h), seq)
        seq += 1
        both(wire, now + rng.randrange(1, 900))
    st = py.stats
    assert st.horizon_ticks > 100 and st.held_ticks > 10 and st.late_commands > 100 and st.expired_commands > 10
    assert st.watchdog_trips > 5


def test_watchdog_elapsed_is_signed(fake_plant):
    """A tick stamped with its nominal time just after a COMMAND accepted later (the real-time
    emulator does this) is not 71 minutes of silence: no trip."""
    from frankctl.hardware.cdevice import CDevice
    from frankctl.hardware.protocol import Arm, ClearFault, Command, Hello, encode_frame

    dev = CDevice(fake_plant, DeviceConfig(watchdog_ms=5))
    for i, m in enumerate((Hello(), ClearFault(), Arm())):
        dev.on_bytes(encode_frame(m, 10 + i), 1000)
    dev.on_bytes(encode_frame(Command(2000, 0), 13), 2050)
    dev.tick(2000)
    assert dev.armed and fake_plant.u == (2.0, 0.0)
    dev.tick(7050)
    assert dev.armed
    dev.tick(7051)
    assert not dev.armed and fake_plant.u == (0.0, 0.0)


def _steps(path: Path) -> list[dict]:
    with open(path) as fh:
        return [{k: v for k, v in r.items() if not k.endswith("_ms")} for r in csv.DictReader(fh)]


def test_c_and_python_devices_give_the_same_steps_in_lockstep(compiled, tmp_path):
    """The issue's equivalence: the same lockstep run-hardware against either device writes the
    same steps.csv (every column but wall-clock timings), byte for byte: both devices quantise
    nothing beyond the wire (whole mA, 1e8 counts per unit)."""
    from frankctl.experiments.hardware import HardwareOptions, run_hardware
    from frankctl.hardware.emulator import Emulator
    from frankctl.hardware.safety import SafetyLimits

    from .conftest import hw_config

    cfg = hw_config("commands.hops=4")
    out = {}
    for kind in ("python", "c"):
        with Emulator(cfg, clock="lockstep", device_kind=kind) as em:
            res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(
                out=tmp_path / kind, assume_yes=True, robot_options={"resend_after_s": 10.0, "no_answer_s": 60.0},
                limits=SafetyLimits.from_params(cfg.robot, max_missed_deadlines=10**9)))
            assert res.status == "completed"
            out[kind] = (_steps(tmp_path / kind / "steps.csv"), em.stats())
    (a, sa), (b, sb) = out["python"], out["c"]
    assert len(a) == 4 and a == b
    assert sa["device"]["commands_received"] == sb["device"]["commands_received"] > 1000
    assert sb["device_kind"] == "c" and sb["device"]["watchdog_trips"] == 0


def test_build_says_it_is_compiling(tmp_path):
    """First use compiles into the cache and says so; the second use loads it silently."""
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    env.pop("FRANKCTL_FIRMWARE_LIB", None)
    code = "from frankctl.hardware.cdevice import load_library; load_library()"
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT)
    assert first.returncode == 0, first.stderr
    assert "compiling firmware" in first.stderr
    assert list(tmp_path.glob("frankctl/firmware/*/libfrank.so"))
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT)
    assert second.returncode == 0 and "compiling" not in second.stderr
