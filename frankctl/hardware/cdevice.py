"""The reference C firmware (``firmware/``) as the emulator's device, through ctypes.

:class:`CDevice` is a drop-in for :class:`~frankctl.hardware.device.DeviceProtocol`: the same
constructor, ``on_bytes`` / ``service`` / ``tick`` / ``reset`` / ``disconnect`` /
``trip_watchdog``, the same state attributes and :class:`DeviceStats`. The protocol itself
(framing, sequence rules, handshake, arming, watchdog, latched faults, clamp, horizon) runs in
C: ``firmware/core/frank.c`` behind the POSIX port ``firmware/posix/frank_posix.c``, whose HAL
calls back into the plant here. The fault injection of :class:`FaultConfig` is not firmware, it
is the wire and the test rig, so it stays in Python and mirrors ``DeviceProtocol``'s draws one
for one (same seeded RNG, same order): lost/corrupted/forged/garbled/delayed outgoing frames on
the frames the C core hands to its ``send``, lost incoming frames through the core's
``rx_filter`` hook, corrupted incoming chunks before the core sees them, a stalled firmware
(bytes held back, TELEMETRY suppressed, the safety tick still running) and a pulled cable.

The library is compiled on first use with the system C compiler into the user cache
(``$XDG_CACHE_HOME/frankctl/firmware/<hash of the sources>/``), or taken from
``FRANKCTL_FIRMWARE_LIB`` if set; nothing is downloaded.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

from .device import DeviceConfig, DeviceStats, FaultConfig, WireRig
from .protocol import DecoderStats, amps_to_mA, mA_to_amps

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"
SOURCES = ("core/frank.h", "core/frank.c", "posix/frank_posix.c")
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC", "-shared")
U32 = 1 << 32

# fp_get keys, in the order of the enum in frank_posix.c
KEYS = ("armed", "session", "faults", "active_faults", "sp_leg", "sp_hip", "last_cmd_us", "last_cmd_seq", "tx_seq",
        "boot_us", "rx_lost", "rx_reordered", "rx_discontinuities", "rx_unexpected", "hellos", "commands_received",
        "commands_applied", "watchdog_trips", "ticks", "crc_errors", "malformed", "frames", "unknown_type",
        "deadline_us", "tick_n", "n_entries", "since", "horizon_ticks", "held_ticks", "late_commands",
        "expired_commands")
K = {name: i for i, name in enumerate(KEYS)}


class FirmwareBuildError(RuntimeError):
    pass


class _Scale(ctypes.Structure):
    _fields_ = [("counts_per_unit", ctypes.c_double), ("offset", ctypes.c_int32)]


class _Config(ctypes.Structure):
    _fields_ = [("device_id", ctypes.c_uint32), ("fw_major", ctypes.c_uint8), ("fw_minor", ctypes.c_uint8),
                ("fw_patch", ctypes.c_uint8), ("proto_major", ctypes.c_uint8), ("proto_minor", ctypes.c_uint8),
                ("horizon_max", ctypes.c_uint8), ("tick_rate_hz", ctypes.c_uint16), ("watchdog_ms", ctypes.c_uint16),
                ("u_max_mA", ctypes.c_int32), ("overcurrent_mA", ctypes.c_int32), ("scale", _Scale * 5)]


_Sample = ctypes.c_int32 * 9  # frank_sample: L, La, theta, x, y, i_leg_mA, i_hip_mA, contact, faults
READ_FN = ctypes.CFUNCTYPE(None, ctypes.POINTER(ctypes.c_int32))
SET_FN = ctypes.CFUNCTYPE(None, ctypes.c_int32, ctypes.c_int32)
SEND_FN = ctypes.CFUNCTYPE(None, ctypes.POINTER(ctypes.c_uint8), ctypes.c_size_t)
FILTER_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int32, ctypes.c_int32)
FRAME_FN = ctypes.CFUNCTYPE(None, ctypes.POINTER(ctypes.c_uint8), ctypes.c_size_t, ctypes.c_int)

_lib = None
_lib_lock = threading.Lock()


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "frankctl" / "firmware"


def _source_hash() -> str:
    h = hashlib.sha256(" ".join(CFLAGS).encode())
    for rel in SOURCES:
        h.update(rel.encode() + b"\0" + (FIRMWARE_DIR / rel).read_bytes())
    return h.hexdigest()[:16]


def build_library(log=None) -> Path:
    """Compile the POSIX port into the cache (once per source version) and return its path."""
    missing = [rel for rel in SOURCES if not (FIRMWARE_DIR / rel).is_file()]
    if missing:
        raise FirmwareBuildError(f"firmware sources not found: {FIRMWARE_DIR / missing[0]} "
                                 "(--device c needs a source checkout of frankctl)")
    out = cache_dir() / _source_hash() / "libfrank.so"
    if out.is_file():
        return out
    want = os.environ.get("CC")
    cc = shutil.which(want) if want else (shutil.which("gcc") or shutil.which("cc"))
    if not cc:
        raise FirmwareBuildError(f"C compiler {want!r} (CC) not found" if want else
                                 "no C compiler: gcc or cc on PATH, or CC=... (make firmware-deps installs gcc)")
    (log or (lambda m: print(m, file=sys.stderr, flush=True)))(f"compiling firmware ({cc}) into {out.parent}")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    srcs = [str(FIRMWARE_DIR / s) for s in SOURCES if s.endswith(".c")]
    try:
        res = subprocess.run([cc, *CFLAGS, "-o", str(tmp), *srcs], capture_output=True, text=True)
    except OSError as e:
        raise FirmwareBuildError(f"cannot run the C compiler {cc!r}: {e.strerror or e}") from None
    if res.returncode != 0:
        raise FirmwareBuildError(f"compiling firmware failed ({cc}): {res.stderr.strip()[:2000]}")
    os.replace(tmp, out)  # atomic: a concurrent build never loads half a file
    return out


def load_library(log=None) -> ctypes.CDLL:
    global _lib
    with _lib_lock:
        if _lib is None:
            path = os.environ.get("FRANKCTL_FIRMWARE_LIB") or str(build_library(log))
            lib = ctypes.CDLL(path)
            vp, u32, sz = ctypes.c_void_p, ctypes.c_uint32, ctypes.c_size_t
            for name, args in (("fp_init", [vp, ctypes.POINTER(_Config), READ_FN, SET_FN, SEND_FN, FILTER_FN, u32]),
                               ("fp_rx", [vp, u32, ctypes.c_char_p, sz]), ("fp_tick", [vp, u32, ctypes.c_int]),
                               ("fp_poll", [vp, u32]), ("fp_boot", [vp, u32]), ("fp_trip_watchdog", [vp]),
                               ("fp_decoder_init", [vp]), ("fp_decoder_feed", [vp, ctypes.c_char_p, sz, FRAME_FN]),
                               ("fp_decoder_counts", [vp, ctypes.POINTER(ctypes.c_uint32)])):
                getattr(lib, name).argtypes = args
            lib.fp_get.argtypes = [vp, ctypes.c_int]
            lib.fp_get_all.argtypes = [vp, ctypes.POINTER(ctypes.c_int64), ctypes.c_int]
            lib.fp_get.restype = ctypes.c_int64
            for name in ("fp_size", "fp_config_size", "fp_sample_size", "fp_decoder_size"):
                getattr(lib, name).restype = sz
            lib.fp_decoder_feed.restype = sz
            if lib.fp_config_size() != ctypes.sizeof(_Config) or lib.fp_sample_size() != ctypes.sizeof(_Sample) \
                    or lib.fp_key_count() != len(KEYS):
                raise FirmwareBuildError("firmware/posix and cdevice.py disagree on frank_config, frank_sample or "
                                         "the fp_get keys")
            _lib = lib
        return _lib


class _DecoderView:
    def __init__(self, dev: "CDevice"):
        self._dev = dev

    @property
    def stats(self) -> DecoderStats:
        g = self._dev._get
        return DecoderStats(frames=g("frames"), crc_errors=g("crc_errors"), malformed=g("malformed"),
                            unknown_type=g("unknown_type"))


class CDevice(WireRig):
    """The C firmware behind the ``DeviceProtocol`` interface (see the module docstring)."""

    def __init__(self, plant, config: DeviceConfig | None = None, faults: FaultConfig | None = None,
                 now_us: int = 0):
        self._lib = lib = load_library()
        self.plant = plant
        self.config = config or DeviceConfig()
        self._py = self._rig_counts = DeviceStats()  # the rig's counters: resets, tx, injections
        self._init_rig(faults)
        self._now = now_us
        self._all = (ctypes.c_int64 * len(KEYS))()
        self.decoder = _DecoderView(self)
        c = self.config
        cfg = _Config(device_id=c.device_id, fw_major=c.firmware[0], fw_minor=c.firmware[1], fw_patch=c.firmware[2],
                      proto_major=c.protocol_major, proto_minor=c.protocol_minor,
                      horizon_max=int(getattr(c, "horizon_max", 0)), tick_rate_hz=c.tick_rate_hz,
                      watchdog_ms=c.watchdog_ms, u_max_mA=amps_to_mA(c.u_max_A),
                      overcurrent_mA=amps_to_mA(min(c.overcurrent_A, 32.767)))
        for i, ch in enumerate(c.scaling.channels()):
            cfg.scale[i].counts_per_unit = float(ch.counts_per_unit)
            cfg.scale[i].offset = int(ch.offset_counts)
        self._cfg = cfg
        # The callbacks must outlive every call into the library: keep them on the instance.
        self._cbs = (READ_FN(self._read), SET_FN(self._set), SEND_FN(self._on_send), FILTER_FN(self._filter))
        self._mem = ctypes.create_string_buffer(lib.fp_size())
        self._p = ctypes.cast(self._mem, ctypes.c_void_p)
        lib.fp_init(self._p, ctypes.byref(cfg), *self._cbs, now_us % U32)
        self.boot_us = now_us

    # -- HAL callbacks ------------------------------------------------------------------------

    def _read(self, out) -> None:
        s = self.plant.read_raw()
        c = s.counts
        for i, v in enumerate((c.L, c.La, c.theta, c.x, c.y, s.i_leg_mA, s.i_hip_mA, 1 if s.contact else 0,
                               int(s.faults))):
            out[i] = v

    def _set(self, leg_mA: int, hip_mA: int) -> None:
        self.plant.apply_current(mA_to_amps(leg_mA), mA_to_amps(hip_mA))

    def _filter(self, msg_type: int, seq: int) -> int:
        if self._chance("drop_rx", self.fault_config.drop_rx):
            self._py.injected_rx_drops += 1
            return 0
        return 1

    def _on_send(self, ptr, n) -> None:
        self._send_wire(ctypes.string_at(ptr, n), self._now)

    # -- state --------------------------------------------------------------------------------

    def _get(self, key: str) -> int:
        return int(self._lib.fp_get(self._p, K[key]))

    @property
    def armed(self) -> bool:
        return bool(self._get("armed"))

    @property
    def session(self) -> bool:
        return bool(self._get("session"))

    @property
    def faults(self) -> int:
        return self._get("faults")

    @property
    def setpoint_mA(self) -> tuple[int, int]:
        return self._get("sp_leg"), self._get("sp_hip")

    @property
    def setpoint_A(self) -> tuple[float, float]:
        a, b = self.setpoint_mA
        return mA_to_amps(a), mA_to_amps(b)

    @property
    def last_cmd_us(self) -> int:
        return self._get("last_cmd_us")

    @property
    def last_cmd_seq(self) -> int:
        return self._get("last_cmd_seq")

    @property
    def tx_seq(self) -> int:
        return self._get("tx_seq")

    @property
    def tick_n(self) -> int:
        return self._get("tick_n")

    @property
    def deadline_us(self) -> int:
        """The watchdog deadline on the caller's clock (the firmware keeps it mod 2^32)."""
        d = self._get("deadline_us")
        return d + ((self._now - d + (1 << 31)) // U32) * U32  # the unwrapped value nearest to now

    @property
    def tick_us(self) -> int:
        return 1_000_000 // self.config.tick_rate_hz

    def ident(self, nonce: int = 0):
        """The IDENT the firmware sends, as it sends it: a HELLO to a scratch copy, decoded."""
        from .protocol import FrameDecoder, Hello, Ident, encode_frame

        scratch = CDevice(_NullPlant(), self.config)
        frames = FrameDecoder().feed(scratch.on_bytes(encode_frame(Hello(nonce=nonce), 0), 0))
        (msg,) = [f.msg for f in frames if isinstance(f.msg, Ident)]
        return msg

    @property
    def watchdog_us(self) -> int:
        return self.config.watchdog_ms * 1000

    @property
    def stats(self) -> DeviceStats:
        self._lib.fp_get_all(self._p, self._all, len(KEYS))
        v, p = self._all, self._py

        def g(key: str) -> int:
            return int(v[K[key]])

        return DeviceStats(
            rx_lost=g("rx_lost"), rx_reordered=g("rx_reordered"), rx_unexpected=g("rx_unexpected"),
            hellos=g("hellos"), commands_received=g("commands_received"), commands_applied=g("commands_applied"),
            watchdog_trips=g("watchdog_trips"), horizon_ticks=g("horizon_ticks"), held_ticks=g("held_ticks"),
            late_commands=g("late_commands"), expired_commands=g("expired_commands"), resets=p.resets, ticks=g("ticks"), tx_frames=p.tx_frames,
            tx_bytes=p.tx_bytes, injected_tx_drops=p.injected_tx_drops,
            injected_tx_corruptions=p.injected_tx_corruptions, injected_rx_drops=p.injected_rx_drops,
            injected_rx_corruptions=p.injected_rx_corruptions, injected_tx_forgeries=p.injected_tx_forgeries)

    def reset(self, now_us: int) -> bytes:
        """Reboot: the firmware's boot path (disarmed, zero current, RESET latched, seq 0)."""
        self._now = now_us
        self._rx_pending.clear()
        self._tx_queue.clear()
        self._lib.fp_boot(self._p, now_us % U32)
        self.boot_us = now_us
        self._py.resets += 1
        return b""

    def trip_watchdog(self) -> None:
        self._lib.fp_trip_watchdog(self._p)

    # -- driving ------------------------------------------------------------------------------

    def on_bytes(self, data: bytes, now_us: int) -> bytes:
        self._now = now_us
        self._receive(data, now_us)
        return self.service(now_us)

    def service(self, now_us: int) -> bytes:
        self._now = now_us
        self._scheduled(now_us)
        self._lib.fp_poll(self._p, now_us % U32)  # the watchdog, connected or not
        if self.disconnected:
            return b""
        if not self.stalled(now_us) and self._rx_pending:
            data = bytes(self._rx_pending)
            self._rx_pending.clear()
            self._lib.fp_rx(self._p, now_us % U32, data, len(data))
        return self._flush(now_us)

    def tick(self, now_us: int, send: bool = True) -> bytes:
        """One firmware tick; ``send=False`` skips only its TELEMETRY (as DeviceProtocol.tick)."""
        out = self.service(now_us)
        self._now = now_us
        link_up = send and not (self.stalled(now_us) or self.disconnected)
        self._lib.fp_tick(self._p, now_us % U32, 1 if link_up else 0)
        return out + self._flush(now_us)


class _NullPlant:
    def read_raw(self):
        from .device import RawSample
        from .protocol import EncoderCounts

        return RawSample(EncoderCounts(0, 0, 0, 0, 0))

    def apply_current(self, u_leg_A: float, u_hip_A: float) -> None:
        pass


class CFrameDecoder:
    """The C decoder alone (firmware/core), for comparing verdicts with protocol.FrameDecoder."""

    def __init__(self):
        self._lib = lib = load_library()
        self._mem = ctypes.create_string_buffer(lib.fp_decoder_size())
        self._p = ctypes.cast(self._mem, ctypes.c_void_p)
        lib.fp_decoder_init(self._p)
        self._got: list[tuple[bytes, int]] = []
        self._cb = FRAME_FN(lambda ptr, n, v: self._got.append((ctypes.string_at(ptr, n), v)))

    def feed(self, data: bytes) -> list[tuple[bytes, int]]:
        """Bodies (type..crc) of the frames completed by ``data`` with their verdict
        (0 good, 1 unknown type, 2 foreign version)."""
        self._got = []
        self._lib.fp_decoder_feed(self._p, data, len(data), self._cb)
        return self._got

    @property
    def counts(self) -> dict:
        arr = (ctypes.c_uint32 * 4)()
        self._lib.fp_decoder_counts(self._p, arr)
        return dict(zip(("frames", "crc_errors", "malformed", "unknown_type"), arr))


DEVICE_KINDS = ("python", "c")


def make_device(kind: str, plant, config: DeviceConfig | None = None, faults: FaultConfig | None = None,
                now_us: int = 0):
    """The emulator's device: ``python`` (DeviceProtocol) or ``c`` (the reference firmware)."""
    if kind == "python":
        from .device import DeviceProtocol

        return DeviceProtocol(plant, config, faults, now_us=now_us)
    if kind == "c":
        return CDevice(plant, config, faults, now_us=now_us)
    raise ValueError(f"device must be one of {DEVICE_KINDS}, got {kind!r}")
