"""Seeded, bounded fuzzing of the link (issue 11): 10^5 frames each through the decoder, the
host's reader and the device, with their invariants (frankctl/hardware/fuzz.py). The longer
run (10^6) is benchmarks/fuzz_link.py; its figures are in docs/protocol.md §3.

Also the decoder's size limits, and the forged (valid-CRC) corruption end to end."""
from __future__ import annotations

import pytest
from cobs import cobs

from frankctl.hardware import fuzz
from frankctl.hardware.protocol import (CRC, DELIMITER, HEADER, MAX_ENCODED_LEN, MAX_FRAME_LEN, FrameDecoder,
                                        crc16)

N = 100_000


def test_decoder_fuzz():
    rep = fuzz.fuzz_decoder(N, seed=11)
    assert rep.problems == []
    assert rep.frames == N
    assert rep.intact_decoded == rep.by_mutation["intact"] + rep.by_mutation["garbage_before"]
    # CRC-16 passes ~1/65536 random corruptions; ~3e4 damaged frames here: a handful at most
    assert rep.damaged_accepted <= 10
    assert rep.forged_accepted > 0  # valid-CRC bodies of known layouts do come through: CRC is not the last line


def test_host_reader_fuzz():
    rep = fuzz.fuzz_host(N, seed=12)
    assert rep.problems == [] and rep.frames == N
    assert rep.host_samples > N // 3
    assert rep.host_max_queue <= 1000


def test_device_fuzz():
    rep = fuzz.fuzz_device(N, seed=13)
    assert rep.problems == [] and rep.frames == N
    assert rep.device_max_abs_mA <= 10_000
    assert rep.device_armed_ticks > 0  # the fuzz did reach the armed state, so the clamp was exercised
    # 1.1 commands reached horizon playback and late alignment, so entries were clamped and played
    assert rep.device_horizon_ticks > 0 and rep.device_late_commands > 0


def _body(n: int) -> bytes:
    """A body of n bytes with a valid CRC and no zero byte (so its COBS encoding is longest)."""
    for seq in range(0x0101, 0xFFFF):
        head = (HEADER.pack(0x90, seq) + bytes(range(1, 256)) * 2)[:n - CRC.size]
        body = head + CRC.pack(crc16(head))
        if 0 not in body:
            return body
    raise AssertionError("no zero-free body")


@pytest.mark.parametrize("n, accepted", [(MAX_FRAME_LEN, True), (MAX_FRAME_LEN + 1, False)])
def test_decoded_body_limit_is_255(n, accepted):
    dec = FrameDecoder()
    head = (HEADER.pack(0x90, 1) + bytes(range(1, 256)) * 2)[:n - CRC.size]  # seq 1: a zero byte
    enc = cobs.encode(head + CRC.pack(crc16(head)))
    assert len(enc) <= MAX_ENCODED_LEN  # short enough for the buffer: only the body limit can refuse it
    frames = dec.feed(DELIMITER + enc + DELIMITER)
    # a 255-byte body decodes (as UnknownMessage or a message); 256 is malformed
    assert bool(frames) == accepted
    assert dec.stats.malformed == (0 if accepted else 1)


def test_encoded_run_limit_is_257():
    assert MAX_ENCODED_LEN == 257
    enc = cobs.encode(_body(MAX_FRAME_LEN))
    assert len(enc) == 257  # no zeros: the longest encoding of the longest body
    dec = FrameDecoder()
    assert dec.feed(enc + DELIMITER)  # 257 buffered bytes: kept
    dec.feed(b"\x01" * 258 + DELIMITER)  # 258: thrown away
    assert dec.stats.malformed == 1


def test_forged_corruption_end_to_end(emulator, tmp_path):
    """`--fault forge:P`: corrupted TELEMETRY with valid CRCs. Whatever the host makes of them
    (its plausibility checks trip, the controller is misled into a fall, or nothing shows), the
    run ends with zero current and the device disarmed; and at this rate over a few seeds the
    plausibility checks do catch some (docs/protocol.md §3)."""
    from frankctl.experiments.hardware import HardwareOptions, run_hardware
    from frankctl.hardware.safety import SafetyLimits

    from .conftest import hw_config

    ends = []
    for seed in range(4):
        cfg = hw_config("commands.hops=10", f"seed={seed}")
        em = emulator(cfg, clock="lockstep", faults=["forge:0.003"])
        res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(
            assume_yes=True, out=tmp_path / f"s{seed}",
            limits=SafetyLimits.from_params(cfg.robot, max_missed_deadlines=10**6)))
        st = em.stats()
        assert st["device"]["injected_tx_forgeries"] > 0
        assert not st["armed"] and st["plant_current_A"] == [0.0, 0.0]
        assert res.status in ("completed", "fell", "aborted"), res.reason
        ends.append(res.summary["end"])
    assert any(e in ("leg_length", "sea", "angle") for e in ends), ends
