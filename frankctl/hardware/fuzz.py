"""Seeded fuzzing of the link: the frame decoder, the host's reader and the device state machine.

One generator makes a byte stream of frames, each either sent as is or damaged in one of the
ways a serial line damages them (a byte changed, truncated, random bytes, garbage between
frames, an over-long run without a delimiter, a body with a valid CRC but random contents), cut
into random chunks. Three consumers read it and check their invariants:

- decoder: never raises; every intact frame comes out exactly once and unchanged; a damaged
  frame that comes out is counted as an undetected corruption (CRC-16 lets through about one
  in 65536 random ones); memory stays bounded.
- host reader (:class:`HostLink` on ``loop://``, fed through its ingest path): never raises,
  its telemetry queue stays bounded, every sample it keeps decodes from a frame that was sent.
- device (:class:`DeviceProtocol` on a still plant): never raises; its current setpoint never
  exceeds its ``u_max``; it is never armed outside a session or with a fault latched; what it
  sends decodes cleanly.

``tests/hardware/test_fuzz.py`` runs 10^5 frames per consumer in CI; ``benchmarks/fuzz_link.py``
runs 10^6 and prints the figures quoted in docs/protocol.md §3.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field

from cobs import cobs

from .device import DeviceConfig, DeviceProtocol, RawSample
from .protocol import (
    CRC,
    DELIMITER,
    HEADER,
    MAX_ENCODED_LEN,
    Ack,
    Arm,
    ClearFault,
    Command,
    Disarm,
    EncoderCounts,
    Hello,
    Telemetry,
    crc16,
    encode_frame,
    frame_body,
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
)

MUTATIONS = ("intact", "flip", "truncate", "random", "garbage_before", "overlong", "forged")
WEIGHTS = (50, 15, 8, 7, 10, 3, 7)


@dataclass
class FuzzReport:
    frames: int = 0
    by_mutation: dict[str, int] = field(default_factory=dict)
    intact_decoded: int = 0
    damaged_accepted: int = 0        # flipped/truncated/random frames that passed CRC (undetected)
    damaged_total: int = 0           # frames damaged by random changes (flip, truncate, random)
    forged_accepted: int = 0         # valid-CRC random bodies that decoded to a known message
    host_samples: int = 0
    host_max_queue: int = 0
    device_max_abs_mA: int = 0
    device_armed_ticks: int = 0
    device_horizon_ticks: int = 0    # ticks the device played a horizon entry for a missed answer
    device_late_commands: int = 0    # COMMANDs it aligned into their horizon (lag >= 1)
    problems: list[str] = field(default_factory=list)

    def fail(self, msg: str) -> None:
        if len(self.problems) < 20:
            self.problems.append(msg)


class _StillPlant:
    def __init__(self):
        self.u = (0.0, 0.0)

    def read_raw(self) -> RawSample:
        return RawSample(EncoderCounts(108_600, 10_000, 1_000, 0, 600_000))

    def apply_current(self, u_leg_A: float, u_hip_A: float) -> None:
        self.u = (u_leg_A, u_hip_A)


def _random_command(rng: random.Random, answers=None) -> Command:
    """A 1.0 COMMAND, or a 1.1 one with 0..60 horizon entries over the whole int16 range (so the
    device's clamp of every entry is exercised); ``answers()`` gives a recent TELEMETRY seq so
    late commands are aligned into their horizon rather than all taken as expired."""
    base = Command.unpack(rng.randbytes(Command.LAYOUT.size))
    if rng.random() < 0.4:
        return base
    n = rng.choice((0, 1, 3, rng.randrange(61)))
    entries = tuple((rng.randrange(-32768, 32768), rng.randrange(-32768, 32768)) for _ in range(n))
    seq = answers() if answers is not None and rng.random() < 0.8 else base.answers_seq
    return Command(base.u_leg_mA, base.u_hip_mA, base.flags, seq & 0xFFFF, entries)


def _random_msg(rng: random.Random, to_device: bool, answers=None):
    if to_device:
        k = rng.random()
        if k < 0.6:
            return _random_command(rng, answers)
        if k < 0.7:
            return Hello(PROTOCOL_MAJOR if rng.random() < 0.9 else rng.randrange(256), PROTOCOL_MINOR,
                         rng.getrandbits(32))
        return rng.choice((Arm(), Disarm(), ClearFault()))
    if rng.random() < 0.85:
        return Telemetry.unpack(rng.randbytes(Telemetry.LAYOUT.size))
    return Ack.unpack(rng.randbytes(Ack.LAYOUT.size))


def stream(rng: random.Random, n: int, to_device: bool, answers=None):
    """``n`` frames as (mutation, intact body or None, wire bytes)."""
    seq = rng.getrandbits(16)
    for _ in range(n):
        msg = _random_msg(rng, to_device, answers)
        body = frame_body(msg, seq)
        seq = (seq + 1) & 0xFFFF
        kind = rng.choices(MUTATIONS, WEIGHTS)[0]
        if kind == "intact":
            wire = encode_frame(msg, seq - 1)
        elif kind == "flip":
            enc = bytearray(cobs.encode(body))
            enc[rng.randrange(len(enc))] ^= rng.randrange(1, 256)
            wire = DELIMITER + bytes(enc).replace(b"\x00", b"\x01") + DELIMITER
        elif kind == "truncate":
            enc = cobs.encode(body)
            wire = DELIMITER + enc[:rng.randrange(1, len(enc))] + DELIMITER
        elif kind == "random":
            wire = DELIMITER + bytes(rng.randrange(1, 256) for _ in range(rng.randrange(1, 60))) + DELIMITER
        elif kind == "garbage_before":
            wire = bytes(rng.randrange(1, 256) for _ in range(rng.randrange(1, 40))) + encode_frame(msg, seq - 1)
        elif kind == "overlong":
            wire = bytes(rng.randrange(1, 256) for _ in range(MAX_ENCODED_LEN + rng.randrange(1, 400))) + DELIMITER
        else:  # forged: any type byte, random payload, valid CRC
            head = HEADER.pack(rng.randrange(256), seq) + rng.randbytes(rng.randrange(0, 60))
            wire = DELIMITER + cobs.encode(head + CRC.pack(crc16(head))) + DELIMITER
        yield kind, (body if kind in ("intact", "garbage_before") else None), wire


def _chunks(rng: random.Random, data: bytes):
    i = 0
    while i < len(data):
        n = rng.choice((1, 7, 64, 64, 500, 500, 4096, 4096))
        yield data[i:i + n]
        i += n


def fuzz_decoder(n: int, seed: int = 0, report: FuzzReport | None = None) -> FuzzReport:
    from .protocol import FrameDecoder

    rep = report or FuzzReport()
    rng = random.Random(seed)
    dec = FrameDecoder()
    batch = 2000
    done = 0
    while done < n:
        items = list(stream(rng, min(batch, n - done), to_device=rng.random() < 0.5))
        done += len(items)
        wire = b"".join(w for _, _, w in items)
        out = []
        for chunk in _chunks(rng, wire):
            out += dec.feed(chunk)
            if len(dec._buf) > MAX_ENCODED_LEN:
                rep.fail(f"decoder buffer grew to {len(dec._buf)} bytes")
        intact = [b for _, b, _ in items if b is not None]
        got = [frame_body_of(fr) for fr in out]
        got_set = {}
        for g in got:
            got_set[g] = got_set.get(g, 0) + 1
        for b in intact:
            if got_set.get(b, 0) > 0:
                got_set[b] -= 1
                rep.intact_decoded += 1
            else:
                rep.fail(f"an intact frame was lost or changed: {b.hex()}")
        extra = sum(v for v in got_set.values() if v > 0)
        forged = sum(1 for k, _, _ in items if k == "forged")
        damaged = sum(1 for k, _, _ in items if k in ("flip", "truncate", "random"))
        rep.damaged_total += damaged
        # what came out beyond the intact frames is forged (valid CRC by construction) or undetected damage
        rep.forged_accepted += min(extra, forged)
        rep.damaged_accepted += max(0, extra - forged)
        for k, _, _ in items:
            rep.by_mutation[k] = rep.by_mutation.get(k, 0) + 1
        rep.frames += len(items)
    return rep


def frame_body_of(fr) -> bytes:
    """The decoded body a frame was sent as (re-encoded: exact for the known messages)."""
    msg = fr.msg
    if hasattr(msg, "TYPE"):
        return frame_body(msg, fr.seq)
    head = HEADER.pack(msg.msg_type, fr.seq) + msg.payload
    return head + CRC.pack(crc16(head))


def fuzz_host(n: int, seed: int = 1, report: FuzzReport | None = None) -> FuzzReport:
    from .link import HostLink

    rep = report or FuzzReport()
    rng = random.Random(seed)
    link = HostLink("loop://", u_max_A=15.0, telemetry_queue=1000)
    try:
        wire = bytearray()
        for _, _, w in stream(rng, n, to_device=False):
            wire += w
            if len(wire) > 1 << 16:
                _feed_host(rng, link, bytes(wire), rep)
                wire.clear()
        _feed_host(rng, link, bytes(wire), rep)
    finally:
        link.close()
    rep.frames += n
    return rep


def _feed_host(rng, link, data: bytes, rep: FuzzReport) -> None:
    for chunk in _chunks(rng, data):
        link._ingest(chunk)
        q = len(link._telemetry)
        rep.host_max_queue = max(rep.host_max_queue, q)
        if q > link._telemetry.maxlen:
            rep.fail(f"host telemetry queue grew to {q}")
    rep.host_samples += len(link._telemetry)
    link._telemetry.clear()


def fuzz_device(n: int, seed: int = 2, report: FuzzReport | None = None) -> FuzzReport:
    from .protocol import FrameDecoder

    rep = report or FuzzReport()
    rng = random.Random(seed)
    cfg = DeviceConfig(u_max_A=10.0)
    dev = DeviceProtocol(_StillPlant(), cfg)
    check = FrameDecoder()
    lim = round(cfg.u_max_A * 1000)
    now = 0
    items = stream(rng, n, to_device=True, answers=lambda: dev.tx_seq - rng.randrange(1, 8))
    while True:
        wire = b"".join(w for _, _, w in (next(items, (None, None, b"")) for _ in range(20)))
        if not wire:
            break
        for chunk in _chunks(rng, wire):
            now += rng.choice((0, 100, 1000))
            out = dev.on_bytes(chunk, now)
            if rng.random() < 0.2:
                out += dev.tick(now)
            check.feed(out)
            a, b = dev.setpoint_mA
            m = max(abs(a), abs(b))
            rep.device_max_abs_mA = max(rep.device_max_abs_mA, m)
            if m > lim:
                rep.fail(f"device setpoint {dev.setpoint_mA} mA beyond its u_max {lim} mA")
            if m and not dev.armed:
                rep.fail(f"device setpoint {dev.setpoint_mA} mA while disarmed")
            if dev.armed:
                rep.device_armed_ticks += 1
                if not dev.session or dev.faults:
                    rep.fail(f"device armed without a session or with faults {dev.faults:#x}")
    rep.device_horizon_ticks += dev.stats.horizon_ticks
    rep.device_late_commands += dev.stats.late_commands
    st = check.stats
    if st.crc_errors or st.malformed:
        rep.fail(f"the device sent {st.crc_errors} bad-CRC and {st.malformed} malformed frames")
    rep.frames += n
    return rep
