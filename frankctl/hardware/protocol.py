"""The FRANK serial protocol: messages, byte layouts, framing, CRC, sequence tracking.

Pure: no I/O, no clocks, no printing. ``docs/protocol.md`` is the normative description a
firmware author implements from; this module is its reference implementation, and the
constants here are the ones the document quotes.

Frame on the wire (both directions)::

    0x00 | COBS( type:u8 | seq:u16 | payload | crc:u16 ) | 0x00

All integers little-endian. The CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no
reflection, no final xor; ``binascii.crc_hqx(data, 0xFFFF)``) over type, seq and payload.
The leading 0x00 is what lets a frame survive garbage sent just before it: the garbage is
terminated (and dropped) by that delimiter instead of being glued onto the frame.
"""
from __future__ import annotations

import binascii
import math
import struct
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from typing import NamedTuple, Union

from cobs import cobs

# Versioning rule: the major version must match exactly or the host refuses to go on (and the
# device refuses to arm). Minor versions only append payload fields or give meaning to
# reserved bits, so a receiver accepts payloads longer than it knows and ignores the tail.
PROTOCOL_MAJOR = 1
PROTOCOL_MINOR = 1  # 1.1: the command horizon (IDENT horizon_max, COMMAND horizon entries)

DELIMITER = b"\x00"
CRC_INIT = 0xFFFF
HEADER = struct.Struct("<BH")  # type, seq
CRC = struct.Struct("<H")
MIN_FRAME_LEN = HEADER.size + CRC.size
# Longest decoded frame any version may send; longer runs without a delimiter are garbage.
MAX_FRAME_LEN = 255
# The longest COBS encoding of a MAX_FRAME_LEN body: one code byte per 254 data bytes, plus one.
MAX_ENCODED_LEN = MAX_FRAME_LEN + MAX_FRAME_LEN // 254 + 1  # 257
SEQ_MOD = 1 << 16

INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1

# Most horizon entries one COMMAND can carry: the body is 3 + 8 + 4 n + 2 bytes and must stay
# within MAX_FRAME_LEN (docs/protocol.md §5 COMMAND).
HORIZON_LIMIT = (MAX_FRAME_LEN - 3 - 8 - 2) // 4  # 60
# frankctl's default horizon [ticks]: covers the host stalls measured under `stress-ng --cpu 2`
# (docs/hardware.md "Host jitter"); not part of the wire contract.
DEFAULT_HORIZON = 25

# Currents travel as signed milliamps (1 mA per count, +-32.767 A range) in both directions.
MA_PER_A = 1000.0


class MsgType(IntEnum):
    """Message type byte. Host->device below 0x80, device->host from 0x80."""

    HELLO = 0x01
    ARM = 0x02
    DISARM = 0x03
    CLEAR_FAULT = 0x04
    COMMAND = 0x10
    IDENT = 0x81
    ACK = 0x82
    TELEMETRY = 0x90


HOST_TO_DEVICE = frozenset({MsgType.HELLO, MsgType.ARM, MsgType.DISARM, MsgType.CLEAR_FAULT, MsgType.COMMAND})
DEVICE_TO_HOST = frozenset({MsgType.IDENT, MsgType.ACK, MsgType.TELEMETRY})


class Fault(IntFlag):
    """Latched device fault bits (u16). Any set bit means zero current and disarmed."""

    WATCHDOG = 1 << 0      # no valid COMMAND for watchdog_ms while armed
    OVERCURRENT = 1 << 1   # measured |current| above the device trip level
    ENCODER = 1 << 2       # an encoder read failed or reported an implausible jump
    RESET = 1 << 3         # the device (re)booted: power-on, brown-out, watchdog reset
    ESTOP = 1 << 4         # the emergency stop input is (or was) active
    UNDERVOLTAGE = 1 << 5  # motor supply below the driver's minimum
    OVERTEMP = 1 << 6      # motor or driver over temperature
    INTERNAL = 1 << 15     # any other firmware-detected error


def fault_names(faults: int) -> list[str]:
    """Names of the set fault bits (unknown bits as ``BIT<n>``), for messages and logs."""
    names = []
    for bit in range(16):
        if faults & (1 << bit):
            try:
                names.append(Fault(1 << bit).name or f"BIT{bit}")
            except ValueError:
                names.append(f"BIT{bit}")
    return names


class TelemetryFlags(IntFlag):
    ARMED = 1 << 0    # the device is armed and applying commanded currents
    CONTACT = 1 << 1  # foot contact switch closed
    SESSION = 1 << 2  # a HELLO with a matching major version was received since boot


class CommandFlags(IntFlag):
    DRY_RUN = 1 << 0  # host forced the currents to zero (informational; currents are 0 anyway)


class AckStatus(IntEnum):
    OK = 0
    REFUSED_FAULT = 1       # ARM with a latched fault, or CLEAR_FAULT while a cause persists
    REFUSED_NO_SESSION = 2  # ARM before a HELLO with a matching major version
    UNSUPPORTED = 3         # a message type this firmware does not handle


# ---------------------------------------------------------------------------------------------
# Encoder scaling


@dataclass(frozen=True)
class ChannelScale:
    """One position channel: ``si = (counts - offset_counts) / counts_per_unit``."""

    counts_per_unit: float
    offset_counts: int = 0

    def to_si(self, counts: int) -> float:
        return (counts - self.offset_counts) / self.counts_per_unit

    def to_counts(self, value_si: float) -> int:
        """Nearest count (ties to even), saturated to int32 so a wild value cannot wrap."""
        if not math.isfinite(value_si):
            raise ValueError(f"cannot encode non-finite position {value_si!r}")
        c = round(value_si * self.counts_per_unit) + self.offset_counts
        return max(INT32_MIN, min(INT32_MAX, c))


class EncoderCounts(NamedTuple):
    """Raw position counts as telemetry carries them (int32 each)."""

    L: int
    La: int
    theta: int
    x: int
    y: int


class SensorSI(NamedTuple):
    """Positions in SI: leg length L [m], SEA position La [m], hip angle theta [rad], hip x, y [m]."""

    L: float
    La: float
    theta: float
    x: float
    y: float


@dataclass(frozen=True)
class EncoderScaling:
    """Counts-to-SI scaling of the five position channels, announced by the device in IDENT.

    Defaults are a usable choice for firmware that has no reason to pick others:

    - ``L`` leg length, foot to hip: 200 000 counts/m (5 um), absolute (the device homes
      against the hard stop and reports ``round(L0 * 200000)`` there).
    - ``La`` SEA (ball-screw nut) position: 1 000 000 counts/m (1 um), zero where the model
      puts La = 0.
    - ``theta`` hip angle in the model's sign convention: 2**17 counts/rev
      (a 17-bit absolute joint encoder), zero with the leg vertical.
    - ``x``, ``y`` hip position, computed on the device from the boom encoders (x = L_B times
      the boom yaw angle, the arc length travelled; y = hip height above the floor from the
      boom pitch): 1 000 000 counts/m (1 um).
    """

    L: ChannelScale = ChannelScale(200_000.0)
    La: ChannelScale = ChannelScale(1_000_000.0)
    theta: ChannelScale = ChannelScale(2**17 / (2 * math.pi))
    x: ChannelScale = ChannelScale(1_000_000.0)
    y: ChannelScale = ChannelScale(1_000_000.0)

    def channels(self) -> tuple[ChannelScale, ...]:
        return (self.L, self.La, self.theta, self.x, self.y)


CHANNELS = ("L", "La", "theta", "x", "y")


def counts_to_si(scaling: EncoderScaling, counts: EncoderCounts) -> SensorSI:
    return SensorSI(*(ch.to_si(c) for ch, c in zip(scaling.channels(), counts)))


def si_to_counts(scaling: EncoderScaling, L: float, La: float, theta: float, x: float, y: float) -> EncoderCounts:
    return EncoderCounts(*(ch.to_counts(v) for ch, v in zip(scaling.channels(), (L, La, theta, x, y))))


def amps_to_mA(current_A: float) -> int:
    """Current in A to the wire's int16 milliamps: nearest (ties to even), saturated."""
    if not math.isfinite(current_A):
        raise ValueError(f"cannot encode non-finite current {current_A!r}")
    return max(INT16_MIN, min(INT16_MAX, round(current_A * MA_PER_A)))


def mA_to_amps(current_mA: int) -> float:
    """The one conversion back to A, shared by device, host and simulator so they agree bit for bit."""
    return current_mA / MA_PER_A


# ---------------------------------------------------------------------------------------------
# Messages


@dataclass(frozen=True)
class Hello:
    """Host -> device: opens a session. Disarms the device; answered by IDENT."""

    proto_major: int = PROTOCOL_MAJOR
    proto_minor: int = PROTOCOL_MINOR
    nonce: int = 0  # echoed in IDENT so the host can tell its answer from a stale one

    TYPE = MsgType.HELLO
    LAYOUT = struct.Struct("<BBI")

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.proto_major, self.proto_minor, self.nonce)

    @classmethod
    def unpack(cls, payload: bytes) -> "Hello":
        return cls(*cls.LAYOUT.unpack_from(payload))


@dataclass(frozen=True)
class Ident:
    """Device -> host: identity, versions, rates, limits and the encoder scaling in use."""

    proto_major: int
    proto_minor: int
    firmware: tuple[int, int, int]
    device_id: int
    nonce: int
    tick_rate_hz: int
    watchdog_ms: int
    u_max_mA: int
    scaling: EncoderScaling = field(default_factory=EncoderScaling)
    # 1.1: horizon entries per COMMAND the device stores (0 = none). Absent in a 1.0 IDENT,
    # which is what a device of minor version 0 sends (pack omits it for proto_minor 0).
    horizon_max: int = 0

    TYPE = MsgType.IDENT
    LAYOUT = struct.Struct("<BBBBBIIHHH" + "di" * 5)  # the 1.0 part (79 bytes)

    def pack(self) -> bytes:
        scale = []
        for ch in self.scaling.channels():
            scale += [float(ch.counts_per_unit), int(ch.offset_counts)]
        base = self.LAYOUT.pack(
            self.proto_major, self.proto_minor, *self.firmware, self.device_id, self.nonce,
            self.tick_rate_hz, self.watchdog_ms, self.u_max_mA, *scale,
        )
        if self.proto_minor >= 1:
            return base + struct.pack("<B", self.horizon_max)
        return base

    @classmethod
    def unpack(cls, payload: bytes) -> "Ident":
        v = cls.LAYOUT.unpack_from(payload)
        chans = [ChannelScale(v[10 + 2 * i], v[11 + 2 * i]) for i in range(5)]
        if not all(math.isfinite(c.counts_per_unit) and c.counts_per_unit != 0 for c in chans):
            raise ValueError("IDENT carries a zero or non-finite encoder scale")
        # A 1.0 device sends no horizon_max: it stores no horizon.
        horizon_max = payload[cls.LAYOUT.size] if v[1] >= 1 and len(payload) > cls.LAYOUT.size else 0
        return cls(v[0], v[1], (v[2], v[3], v[4]), v[5], v[6], v[7], v[8], v[9], EncoderScaling(*chans),
                   horizon_max)

    @property
    def firmware_str(self) -> str:
        return ".".join(map(str, self.firmware))

    @property
    def u_max_A(self) -> float:
        return mA_to_amps(self.u_max_mA)


class _NoPayload:
    """A message that is its type alone: empty payload both ways."""

    LAYOUT = struct.Struct("<")

    def pack(self) -> bytes:
        return b""

    @classmethod
    def unpack(cls, payload: bytes):
        return cls()


@dataclass(frozen=True)
class Arm(_NoPayload):
    """Host -> device: allow nonzero currents. Refused while a fault is latched."""

    TYPE = MsgType.ARM


@dataclass(frozen=True)
class Disarm(_NoPayload):
    """Host -> device: zero current now. Always accepted."""

    TYPE = MsgType.DISARM


@dataclass(frozen=True)
class ClearFault(_NoPayload):
    """Host -> device: clear latched faults whose cause is gone. Does not arm."""

    TYPE = MsgType.CLEAR_FAULT


@dataclass(frozen=True)
class Ack:
    """Device -> host: the answer to ARM, DISARM, CLEAR_FAULT (or an unsupported type)."""

    acked_type: int
    acked_seq: int  # the host seq of the request answered
    status: int     # AckStatus
    faults: int     # latched Fault bits after handling the request
    armed: bool

    TYPE = MsgType.ACK
    LAYOUT = struct.Struct("<BHBHB")

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.acked_type, self.acked_seq, self.status, self.faults, int(self.armed))

    @classmethod
    def unpack(cls, payload: bytes) -> "Ack":
        t, s, st, f, a = cls.LAYOUT.unpack_from(payload)
        return cls(t, s, st, f, bool(a & 1))


@dataclass(frozen=True)
class Telemetry:
    """Device -> host, once per device tick. The frame's seq is the number a COMMAND answers."""

    t_us: int        # device time since boot [us], u32, wraps after ~71.6 min
    L: int           # leg length [counts]
    La: int          # SEA position [counts]
    theta: int       # hip angle [counts]
    x: int           # hip x from the boom [counts]
    y: int           # hip y from the boom [counts]
    i_leg_mA: int    # measured leg (SEA) motor current [mA]
    i_hip_mA: int    # measured hip motor current [mA]
    flags: int       # TelemetryFlags
    faults: int      # latched Fault bits
    cmd_seq: int     # host seq of the last COMMAND accepted (0 before any)
    rx_errors: int   # device-side count of frames dropped for bad CRC or bad form (wraps)

    TYPE = MsgType.TELEMETRY
    LAYOUT = struct.Struct("<IiiiiihhBHHH")

    def pack(self) -> bytes:
        return self.LAYOUT.pack(
            self.t_us, self.L, self.La, self.theta, self.x, self.y, self.i_leg_mA, self.i_hip_mA,
            self.flags, self.faults, self.cmd_seq, self.rx_errors,
        )

    @classmethod
    def unpack(cls, payload: bytes) -> "Telemetry":
        return cls(*cls.LAYOUT.unpack_from(payload))

    @property
    def counts(self) -> EncoderCounts:
        return EncoderCounts(self.L, self.La, self.theta, self.x, self.y)

    @property
    def armed(self) -> bool:
        return bool(self.flags & TelemetryFlags.ARMED)

    @property
    def contact(self) -> bool:
        return bool(self.flags & TelemetryFlags.CONTACT)

    @property
    def i_leg_A(self) -> float:
        return mA_to_amps(self.i_leg_mA)

    @property
    def i_hip_A(self) -> float:
        return mA_to_amps(self.i_hip_mA)


@dataclass(frozen=True)
class Command:
    """Host -> device: motor currents for the tick after TELEMETRY ``answers_seq``, and (1.1)
    the host's predicted currents for the ticks after that (docs/protocol.md §5a)."""

    u_leg_mA: int     # leg (SEA) motor current [mA], +-u_max
    u_hip_mA: int     # hip motor current [mA], +-u_max
    flags: int = 0    # CommandFlags
    answers_seq: int = 0  # seq of the TELEMETRY frame this command was computed from
    # 1.1: ((u_leg_mA, u_hip_mA), ...); entry j (1-based) is for the tick period that starts j
    # ticks after the TELEMETRY answered, the main setpoint for the period that TELEMETRY starts.
    # None is the 1.0 layout (no horizon_n byte at all); () a 1.1 COMMAND with horizon_n = 0.
    horizon: tuple[tuple[int, int], ...] | None = None

    TYPE = MsgType.COMMAND
    LAYOUT = struct.Struct("<hhBH")  # the 1.0 part (7 bytes); 1.1 appends u8 horizon_n + n x (i16, i16)
    ENTRY = struct.Struct("<hh")

    def pack(self) -> bytes:
        base = self.LAYOUT.pack(self.u_leg_mA, self.u_hip_mA, self.flags, self.answers_seq)
        if self.horizon is None:
            return base
        if len(self.horizon) > HORIZON_LIMIT:
            raise ValueError(f"a COMMAND carries at most {HORIZON_LIMIT} horizon entries, got {len(self.horizon)}")
        return base + bytes([len(self.horizon)]) + b"".join(self.ENTRY.pack(a, b) for a, b in self.horizon)

    @classmethod
    def unpack(cls, payload: bytes) -> "Command":
        v = cls.LAYOUT.unpack_from(payload)
        n0 = cls.LAYOUT.size
        if len(payload) == n0:
            return cls(*v)  # a 1.0 host: no horizon
        n = payload[n0]
        need = n0 + 1 + n * cls.ENTRY.size
        if len(payload) < need:
            # Cut short: the device must not guess which entries are missing (docs/protocol.md §5a).
            raise ValueError(f"horizon_n {n} needs {need} payload bytes, got {len(payload)}")
        horizon = tuple(cls.ENTRY.unpack_from(payload, n0 + 1 + i * cls.ENTRY.size) for i in range(n))
        return cls(*v, horizon)

    @property
    def horizon_n(self) -> int:
        return len(self.horizon) if self.horizon else 0

    @property
    def u_leg_A(self) -> float:
        return mA_to_amps(self.u_leg_mA)

    @property
    def u_hip_A(self) -> float:
        return mA_to_amps(self.u_hip_mA)


Message = Union[Hello, Ident, Arm, Disarm, ClearFault, Ack, Telemetry, Command]
MESSAGE_CLASSES: dict[int, type] = {
    int(c.TYPE): c for c in (Hello, Ident, Arm, Disarm, ClearFault, Ack, Telemetry, Command)
}


# ---------------------------------------------------------------------------------------------
# Framing


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF; crc16(b"123456789") == 0x29B1."""
    return binascii.crc_hqx(data, CRC_INIT)


def frame_body(msg: Message, seq: int) -> bytes:
    """The decoded frame: header, payload, CRC (what COBS then encodes)."""
    head = HEADER.pack(int(msg.TYPE), seq % SEQ_MOD) + msg.pack()
    return head + CRC.pack(crc16(head))


def encode_frame(msg: Message, seq: int) -> bytes:
    """Bytes for the wire: 0x00, COBS-encoded body, 0x00."""
    body = frame_body(msg, seq)
    if len(body) > MAX_FRAME_LEN:
        raise ValueError(f"frame body of {len(body)} bytes exceeds the protocol's {MAX_FRAME_LEN}")
    return DELIMITER + cobs.encode(body) + DELIMITER


@dataclass(frozen=True)
class Frame:
    seq: int
    msg: "Message | ForeignVersion | UnknownMessage"

    @property
    def msg_type(self) -> int:
        m = self.msg
        return m.msg_type if isinstance(m, (ForeignVersion, UnknownMessage)) else int(m.TYPE)


@dataclass(frozen=True)
class UnknownMessage:
    """A well-formed frame (good CRC) of a type this side does not know."""

    msg_type: int
    payload: bytes


@dataclass(frozen=True)
class ForeignVersion:
    """A HELLO or IDENT from a peer of another major version.

    The frame header and CRC, and the first two payload bytes of HELLO and IDENT
    (proto_major, proto_minor), keep their layout in every version, so a mismatch can always
    be reported as such instead of as an undecodable frame.
    """

    msg_type: int
    proto_major: int
    proto_minor: int
    payload: bytes

    @property
    def nonce(self) -> int:
        # HELLO's nonce position is shared by every version this side knows; best effort.
        return struct.unpack_from("<I", self.payload, 2)[0] if len(self.payload) >= 6 else 0


class BadFrame(ValueError):
    def __init__(self, kind: str, detail: str):
        super().__init__(f"{kind}: {detail}")
        self.kind = kind  # "crc" | "malformed"


def decode_body(body: bytes) -> tuple[int, Message | UnknownMessage | ForeignVersion]:
    """Parse one COBS-decoded frame; raises :class:`BadFrame` (CRC before anything else)."""
    if len(body) < MIN_FRAME_LEN:
        raise BadFrame("malformed", f"frame of {len(body)} bytes is shorter than {MIN_FRAME_LEN}")
    (crc_rx,) = CRC.unpack_from(body, len(body) - CRC.size)
    if crc16(body[:-CRC.size]) != crc_rx:
        raise BadFrame("crc", "CRC mismatch")
    msg_type, seq = HEADER.unpack_from(body)
    payload = body[HEADER.size:-CRC.size]
    cls = MESSAGE_CLASSES.get(msg_type)
    if cls is None:
        return seq, UnknownMessage(msg_type, bytes(payload))
    if cls in (Hello, Ident) and len(payload) >= 2 and not version_compatible(payload[0]):
        return seq, ForeignVersion(msg_type, payload[0], payload[1], bytes(payload))
    if len(payload) < cls.LAYOUT.size:
        raise BadFrame("malformed", f"{cls.TYPE.name} payload {len(payload)} < {cls.LAYOUT.size} bytes")
    try:
        return seq, cls.unpack(payload)
    except (struct.error, ValueError) as e:
        raise BadFrame("malformed", f"{cls.TYPE.name}: {e}") from None


@dataclass
class DecoderStats:
    bytes: int = 0
    frames: int = 0        # frames with a good CRC and a known layout (or a foreign version)
    crc_errors: int = 0    # dropped: CRC mismatch
    malformed: int = 0     # dropped: bad COBS, too short/long, payload too short
    unknown_type: int = 0  # good CRC, unknown type: handed on as UnknownMessage


class FrameDecoder:
    """Streaming decoder: feed any byte chunks, get back whole good frames.

    Bad frames are counted in :attr:`stats` and dropped here, so nothing downstream can act
    on them. A run of bytes longer than :data:`MAX_FRAME_LEN` without a delimiter is thrown
    away as it arrives (memory stays bounded however much garbage comes in) and counted once
    as malformed when its delimiter finally shows up.
    """

    def __init__(self, max_frame_len: int = MAX_FRAME_LEN):
        # COBS adds one byte per 254, so the encoded limit is a little above the decoded one
        # (257 for 255: docs/protocol.md §3 "Limits").
        self._max_frame = max_frame_len
        self._max_encoded = max_frame_len + max_frame_len // 254 + 1
        self._buf = bytearray()
        self._overflow = False
        self.stats = DecoderStats()

    def reset(self) -> None:
        self._buf.clear()
        self._overflow = False

    def feed(self, data: bytes) -> list[Frame]:
        """Decode the frames completed by ``data``. A good frame of unknown type comes back
        with an :class:`UnknownMessage` so the device can answer it UNSUPPORTED."""
        self.stats.bytes += len(data)
        out: list = []
        start = 0
        while True:
            end = data.find(0, start)
            if end < 0:
                self._append(data[start:])
                return out
            self._append(data[start:end])
            start = end + 1
            chunk, overflow = bytes(self._buf), self._overflow
            self._buf.clear()
            self._overflow = False
            if overflow:
                self.stats.malformed += 1
                continue
            if not chunk:
                continue  # back-to-back delimiters are the normal inter-frame gap
            item = self._decode(chunk)
            if item is not None:
                out.append(item)

    def _append(self, part: bytes) -> None:
        if self._overflow:
            return
        self._buf += part
        if len(self._buf) > self._max_encoded:
            self._buf.clear()
            self._overflow = True

    def _decode(self, chunk: bytes):
        try:
            body = cobs.decode(chunk)
        except cobs.DecodeError:
            self.stats.malformed += 1
            return None
        if len(body) > self._max_frame:  # an encoding of 257 bytes can decode to 256
            self.stats.malformed += 1
            return None
        try:
            seq, msg = decode_body(body)
        except BadFrame as e:
            if e.kind == "crc":
                self.stats.crc_errors += 1
            else:
                self.stats.malformed += 1
            return None
        if isinstance(msg, UnknownMessage):
            self.stats.unknown_type += 1
            return Frame(seq, msg)
        self.stats.frames += 1
        return Frame(seq, msg)


# ---------------------------------------------------------------------------------------------
# Sequence numbers


class SeqVerdict(IntEnum):
    NEW = 0            # newer than anything seen (possibly after a gap, counted as lost)
    STALE = 1          # a duplicate or older than the newest seen: drop, never act on it
    RESYNC = 2         # first frame, or a jump too large to be loss (peer rebooted): accepted


class SeqTracker:
    """Receiver-side view of one peer's u16 sequence numbers.

    Each sender numbers every frame it sends, of any type, +1 mod 2**16. A forward jump of
    up to ``max_gap`` counts the skipped numbers as lost. A frame at or up to
    ``reorder_window`` behind the newest seen is a duplicate or arrived late: counted as
    reordered, and it must be dropped. Any other jump means the peer restarted (a device
    reset starts again at 0) or a very long outage: counted as a discontinuity and tracking
    restarts there, so a reboot does not show as thousands of lost frames. A serial line
    does not reorder, so the window only needs to cover transports that might (TCP
    reconnects, USB retries). ``lost`` counts gaps when they are seen; a frame that turns
    up late afterwards is also counted in ``reordered``.
    """

    def __init__(self, max_gap: int = 1000, reorder_window: int = 32):
        if not 0 < max_gap < SEQ_MOD // 2 or not 0 < reorder_window < SEQ_MOD // 2:
            raise ValueError("max_gap and reorder_window must be in (0, 32768)")
        self.max_gap = max_gap
        self.reorder_window = reorder_window
        self.last: int | None = None
        self.lost = 0
        self.reordered = 0
        self.discontinuities = 0

    def resync(self, seq: int | None = None) -> None:
        """Forget the peer's position (a new session); the next frame is accepted as is."""
        self.last = seq

    def observe(self, seq: int, restarted: bool = False) -> SeqVerdict:
        """Classify one received seq. ``restarted``: the frame itself says the peer rebooted
        (TELEMETRY with a newly set RESET fault), which beats any inference from numbers."""
        if self.last is None:
            self.last = seq
            return SeqVerdict.RESYNC
        diff = (seq - self.last) % SEQ_MOD
        if 1 <= diff <= self.max_gap and not restarted:
            self.lost += diff - 1
            self.last = seq
            return SeqVerdict.NEW
        if (diff == 0 or diff >= SEQ_MOD - self.reorder_window) and not restarted:
            self.reordered += 1
            return SeqVerdict.STALE
        self.discontinuities += 1
        self.last = seq
        return SeqVerdict.RESYNC


def version_compatible(major: int) -> bool:
    """The versioning rule: only the major version has to match."""
    return major == PROTOCOL_MAJOR
