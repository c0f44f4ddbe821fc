"""Framing, CRC, message layouts and sequence tracking (pure, no I/O)."""
from __future__ import annotations

import math
import random
import re
from pathlib import Path

import pytest
from cobs import cobs

from frankctl.hardware.protocol import (
    HORIZON_LIMIT,
    MAX_FRAME_LEN,
    PROTOCOL_MINOR,
    Ack,
    AckStatus,
    Arm,
    ChannelScale,
    ClearFault,
    Command,
    Disarm,
    EncoderScaling,
    Fault,
    ForeignVersion,
    FrameDecoder,
    Hello,
    Ident,
    MsgType,
    SeqTracker,
    SeqVerdict,
    Telemetry,
    UnknownMessage,
    amps_to_mA,
    counts_to_si,
    crc16,
    encode_frame,
    fault_names,
    frame_body,
    mA_to_amps,
    si_to_counts,
)

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"

TEL = Telemetry(123456, 108600, 10000, 1043, 1250000, 600000, 1500, -250, 0b011, 0, 41, 0)
MESSAGES = [
    Hello(1, 0, 0xDEADBEEF),
    Ident(1, 0, (1, 2, 3), 0x4B4E5246, 0xDEADBEEF, 1000, 5, 15000,
          EncoderScaling(L=ChannelScale(200000.0, -7), theta=ChannelScale(20860.756, 12))),
    Arm(), Disarm(), ClearFault(),
    Ack(int(MsgType.ARM), 77, int(AckStatus.REFUSED_FAULT), int(Fault.WATCHDOG | Fault.RESET), False),
    TEL,
    Command(-15000, 14999, 1, 65535),
    Command(-15000, 14999, 1, 65535, ()),
    Command(100, -200, 0, 7, tuple((i, -i) for i in range(HORIZON_LIMIT))),
    Ident(1, 1, (1, 1, 0), 0x4B4E5246, 5, 1000, 5, 15000, EncoderScaling(), 60),
]


def test_crc_is_ccitt_false():
    assert crc16(b"123456789") == 0x29B1


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_frame_round_trip(msg):
    wire = encode_frame(msg, 0x1234)
    assert wire[0] == 0 and wire[-1] == 0 and 0 not in wire[1:-1]
    whole = FrameDecoder().feed(wire)
    dec = FrameDecoder()
    bytewise = [f for b in wire for f in dec.feed(bytes([b]))]
    for frames in (whole, bytewise):
        assert len(frames) == 1
        assert frames[0].seq == 0x1234 and frames[0].msg == msg


def test_garbage_between_frames_resyncs():
    rng = random.Random(1)
    frames = [(Command(i, -i, 0, i), i) for i in range(50)]
    stream = bytearray()
    for msg, seq in frames:
        # Garbage with and without zero bytes, before every frame.
        stream += bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
        stream += encode_frame(msg, seq)
    dec = FrameDecoder()
    got = []
    for i in range(0, len(stream), 7):  # arbitrary chunking
        got += dec.feed(bytes(stream[i:i + 7]))
    assert [(f.msg, f.seq) for f in got] == frames
    assert dec.stats.crc_errors + dec.stats.malformed > 0  # the garbage was seen and counted


def test_every_corrupted_byte_is_counted_and_dropped():
    wire = encode_frame(TEL, 9)
    nxt = encode_frame(Command(1, 2, 0, 9), 10)
    for pos in range(1, len(wire) - 1):
        for flip in (0x01, 0x80, 0xFF):
            bad = bytearray(wire)
            bad[pos] ^= flip
            dec = FrameDecoder()
            got = dec.feed(bytes(bad) + nxt)
            # The corrupted frame never comes out; the following one always does.
            assert [f.msg for f in got] == [Command(1, 2, 0, 9)], (pos, flip)
            assert dec.stats.crc_errors + dec.stats.malformed >= 1


def test_bad_crc_counted_as_crc_error():
    body = bytearray(frame_body(TEL, 3))
    body[5] ^= 0x10
    dec = FrameDecoder()
    assert dec.feed(b"\x00" + cobs.encode(bytes(body)) + b"\x00") == []
    assert dec.stats.crc_errors == 1 and dec.stats.frames == 0


def test_overlong_garbage_is_bounded_and_counted_once():
    dec = FrameDecoder()
    for _ in range(100):
        assert dec.feed(b"\x55" * 1000) == []
    assert len(dec._buf) <= MAX_FRAME_LEN + 2
    got = dec.feed(encode_frame(Arm(), 5))
    assert [f.msg for f in got] == [Arm()]
    assert dec.stats.malformed == 1


def test_short_payload_malformed_longer_payload_accepted():
    def framed(type_byte, payload, seq=1):
        head = bytes([type_byte]) + seq.to_bytes(2, "little") + payload
        return b"\x00" + cobs.encode(head + crc16(head).to_bytes(2, "little")) + b"\x00"

    dec = FrameDecoder()
    assert dec.feed(framed(MsgType.COMMAND, Command(5, 6, 0, 7).pack()[:-1])) == []
    assert dec.stats.malformed == 1
    # A newer minor version may append fields: they are ignored, the frame is used.
    cmd11 = Command(5, 6, 0, 7, ((8, 9),))
    got = dec.feed(framed(MsgType.COMMAND, cmd11.pack() + b"\x01\x02"))
    assert [f.msg for f in got] == [cmd11]
    ident10 = Ident(1, 0, (1, 0, 0), 1, 2, 1000, 5, 15000)
    got = dec.feed(framed(MsgType.IDENT, ident10.pack() + b"\x07"))  # minor 0: byte 79 is not horizon_max
    assert got[0].msg.horizon_max == 0
    got = dec.feed(framed(0x42, b"xyz"))
    assert isinstance(got[0].msg, UnknownMessage) and got[0].msg_type == 0x42


def test_other_major_version_is_recognised_not_misparsed():
    ident = Ident(2, 7, (9, 9, 9), 1, 2, 1000, 5, 15000)
    got = FrameDecoder().feed(encode_frame(ident, 0))
    assert isinstance(got[0].msg, ForeignVersion)
    assert (got[0].msg.proto_major, got[0].msg.proto_minor) == (2, 7)


def test_sequence_gaps_reorders_wrap_and_restart():
    t = SeqTracker(max_gap=100)
    assert t.observe(65533) is SeqVerdict.RESYNC
    assert t.observe(65534) is SeqVerdict.NEW
    assert t.observe(1) is SeqVerdict.NEW          # wraps through 65535, 0: two lost
    assert t.lost == 2
    assert t.observe(0) is SeqVerdict.STALE        # arrived late
    assert t.observe(1) is SeqVerdict.STALE        # duplicate
    assert t.reordered == 2
    assert t.observe(5) is SeqVerdict.NEW and t.lost == 5
    assert t.observe(30000) is SeqVerdict.RESYNC   # peer rebooted: not 29994 lost frames
    assert t.discontinuities == 1 and t.lost == 5
    assert t.observe(30001) is SeqVerdict.NEW


def test_scaling_round_trip_and_quantisation():
    s = EncoderScaling()
    si = (0.543, -0.0123456, -0.31, 12.3456789, 0.61)
    counts = si_to_counts(s, *si)
    back = counts_to_si(s, counts)
    res = [1 / ch.counts_per_unit for ch in s.channels()]
    for a, b, r in zip(si, back, res):
        assert abs(a - b) <= r / 2 + 1e-15
    assert si_to_counts(s, *back) == counts
    assert counts.L == 108600
    off = ChannelScale(1000.0, -500)
    assert off.to_counts(0.0) == -500 and off.to_si(500) == 1.0
    assert ChannelScale(1e6).to_counts(1e9) == 2**31 - 1  # saturates, never wraps
    with pytest.raises(ValueError):
        ChannelScale(1.0).to_counts(math.nan)


def test_current_scaling():
    assert amps_to_mA(1.2344) == 1234 and amps_to_mA(-15.0) == -15000
    assert amps_to_mA(1e6) == 32767
    # the nearest mA, not the one towards zero, on both signs
    assert amps_to_mA(1.2346) == 1235 and amps_to_mA(-1.2346) == -1235
    assert mA_to_amps(amps_to_mA(3.217)) == 3.217
    with pytest.raises(ValueError):
        amps_to_mA(math.nan)


def test_fault_names():
    assert fault_names(int(Fault.WATCHDOG | Fault.ESTOP) | (1 << 9)) == ["WATCHDOG", "ESTOP", "BIT9"]


def test_doc_example_frames_decode():
    """Every 'hex:' example in docs/protocol.md is a valid frame and decodes to what it says."""
    text = DOC.read_text()
    examples = re.findall(r"^hex: ([0-9a-f ]+)$", text, flags=re.M)
    assert len(examples) >= 2
    for ex in examples:
        got = FrameDecoder().feed(bytes.fromhex(ex))
        assert len(got) == 1, ex
    assert FrameDecoder().feed(bytes.fromhex(examples[0]))[0].msg == Command(1500, -250, 0, 41)
    assert FrameDecoder().feed(bytes.fromhex(examples[1]))[0].msg == TEL
    hello = FrameDecoder().feed(bytes.fromhex(examples[2]))[0].msg
    assert (hello.proto_major, hello.proto_minor) == (1, PROTOCOL_MINOR) == (1, 1)
    with_horizon = Command(1500, -250, 0, 41, ((1480, -240), (1460, -230), (1440, -220)))
    decoded = [FrameDecoder().feed(bytes.fromhex(ex))[0].msg for ex in examples]
    assert with_horizon in decoded and Command(1500, -250, 0, 41, ()) in decoded
    assert encode_frame(with_horizon, 42).hex(" ") in examples
    assert "version 1.1" in text.splitlines()[0]


def test_horizon_layout_limits():
    # 3 + 8 + 4 * 60 + 2 = 253 bytes: the most entries a 255-byte body holds.
    assert HORIZON_LIMIT == 60
    assert len(frame_body(Command(0, 0, 0, 0, ((1, 1),) * HORIZON_LIMIT), 0)) <= MAX_FRAME_LEN
    with pytest.raises(ValueError):
        Command(0, 0, 0, 0, ((1, 1),) * (HORIZON_LIMIT + 1)).pack()
    # horizon_n says 3 entries, 2 are there: malformed, never used in part
    head = bytes([MsgType.COMMAND, 1, 0]) + Command(5, 6, 0, 7, ((1, 2), (3, 4), (5, 6))).pack()[:-4]
    dec = FrameDecoder()
    assert dec.feed(b"\x00" + cobs.encode(head + crc16(head).to_bytes(2, "little")) + b"\x00") == []
    assert dec.stats.malformed == 1
    # 1.0 layouts round-trip as 1.0: no horizon byte appears
    assert len(Command(1, 2, 0, 3).pack()) == 7 and Command.unpack(Command(1, 2, 0, 3).pack()).horizon is None
    assert len(Ident(1, 0, (1, 0, 0), 1, 2, 1000, 5, 15000, horizon_max=9).pack()) == 79
    assert len(Ident(1, 1, (1, 0, 0), 1, 2, 1000, 5, 15000, horizon_max=9).pack()) == 80


def test_reorder_window_and_reboot_hint():
    t = SeqTracker()
    for s in range(100, 200):
        t.observe(s)
    assert t.observe(199 - 31) is SeqVerdict.STALE    # within the reorder window
    assert t.observe(10) is SeqVerdict.RESYNC         # far behind: the peer restarted
    assert t.observe(11) is SeqVerdict.NEW
    assert t.observe(5, restarted=True) is SeqVerdict.RESYNC  # the frame says it rebooted
    assert t.lost == 0 and t.discontinuities == 2


def test_doc_uart_budget_and_default_horizon():
    """docs/protocol.md §1's UART table: bytes on the wire per horizon length, and the shares of a
    1 ms tick at 921 600 and 3 000 000 baud (10 bits per byte); the default horizon quoted in
    the docs is the code's."""
    from frankctl.hardware.protocol import DEFAULT_HORIZON

    text = DOC.read_text()
    table = re.findall(r"^  \| (\d+) \| (\d+) \| (\d+) %[^|]*\| (\d+) %", text, flags=re.M)
    assert len(table) >= 5
    for n, nbytes, share921, share3m in map(lambda r: tuple(map(int, r)), table):
        wire = encode_frame(Command(0, 0, 0, 0, ((0, 256),) * n), 0)  # zeros inside: COBS still adds one
        assert len(wire) == nbytes == 16 + 4 * n
        assert share921 == round(100 * nbytes * 10 / 921_600 * 1000)
        assert share3m == round(100 * nbytes * 10 / 3_000_000 * 1000)
    hw = (DOC.parent / "hardware.md").read_text()
    assert f"default {DEFAULT_HORIZON}, 0 = 1.0 behaviour" in text
    assert f"default {DEFAULT_HORIZON}, 0 = protocol 1.0" in hw and f"horizon of {DEFAULT_HORIZON} ticks" in hw
