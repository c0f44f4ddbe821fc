"""The device side of the FRANK protocol as a pure state machine.

No serial port and no clock: the caller hands in received bytes and the time, and sends on
whatever bytes come back. That keeps one implementation for every transport (pty master, TCP
socket, an in-memory pipe in tests) and both emulator clocks:

- real time: call :meth:`DeviceProtocol.tick` every 1/tick_rate s of wall time and
  :meth:`DeviceProtocol.on_bytes` whenever bytes arrive, with ``now_us`` from a monotonic clock;
- lockstep: call ``tick`` (without advancing time) whenever a session opens
  (``stats.hellos`` went up), so the host has a first sample to answer; then after each
  accepted COMMAND (``stats.commands_received`` went up) step the plant one tick and call
  ``tick`` with the simulated time. The watchdog then runs on simulated time, so it only
  trips if the caller advances time without commands.

Safety rules enforced here, whatever the host sends: zero current until an explicit ARM; a
HELLO, a DISARM, any fault, or a reset disarm; the watchdog (no valid COMMAND for
``watchdog_ms`` while armed) zeroes the current and latches WATCHDOG, which only CLEAR_FAULT
followed by ARM undoes, and it keeps running after the link is gone (:meth:`disconnect` stops
only communication). Currents are clamped to the device's own ``u_max`` as a second line
behind the host's clamp.

Protocol 1.1's command horizon (docs/protocol.md §5a): a COMMAND may carry predicted
setpoints for the ticks after its own; the device aligns them to its ticks by the lag since
the TELEMETRY answered, plays the next one at each tick without a newer COMMAND, holds the
last, and moves the watchdog deadline to the end of the horizon. Every entry is clamped like
the main setpoint, and ARM, DISARM, HELLO, faults and reset drop the horizon.

Times are integer microseconds on the caller's clock (``now_us``).
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from cobs import cobs

from .protocol import (
    CRC,
    DELIMITER,
    DEVICE_TO_HOST,
    HEADER,
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    Ack,
    AckStatus,
    Arm,
    ClearFault,
    Command,
    Disarm,
    EncoderCounts,
    EncoderScaling,
    HORIZON_LIMIT,
    Fault,
    ForeignVersion,
    Frame,
    FrameDecoder,
    Hello,
    Ident,
    SeqTracker,
    SeqVerdict,
    Telemetry,
    TelemetryFlags,
    UnknownMessage,
    amps_to_mA,
    crc16,
    encode_frame,
    mA_to_amps,
    si_to_counts,
)

U32 = 1 << 32
# Ticks of telemetry seqs the device remembers to align a late COMMAND (§5a); more than any
# horizon (60), so a command older than this has no entry left to play anyway.
SEQ_RING = 64
_NOT_SENT = -1


@dataclass(frozen=True)
class RawSample:
    """What the device's sensors read at one tick, already in wire units.

    ``faults`` holds the fault conditions active right now (e.g. ``Fault.ESTOP`` while the
    button is pressed, ``Fault.ENCODER`` on a read error); the device latches them.
    """

    counts: EncoderCounts
    i_leg_mA: int = 0
    i_hip_mA: int = 0
    contact: bool = False
    faults: int = 0

    @classmethod
    def from_si(
        cls, scaling: EncoderScaling, *, L: float, La: float, theta: float, x: float, y: float,
        i_leg_A: float = 0.0, i_hip_A: float = 0.0, contact: bool = False, faults: int = 0,
    ) -> "RawSample":
        """Quantise SI readings exactly as a real device's encoders and ADCs would."""
        return cls(si_to_counts(scaling, L, La, theta, x, y), amps_to_mA(i_leg_A), amps_to_mA(i_hip_A),
                   contact, faults)


@runtime_checkable
class Plant(Protocol):
    """The robot as the device firmware sees it. The emulator plugs its simulator in here."""

    def read_raw(self) -> RawSample:
        """Sample the sensors (called once per tick, before telemetry is built)."""
        ...

    def apply_current(self, u_leg_A: float, u_hip_A: float) -> None:
        """Set the motor current setpoints [A], held until the next call.

        Called whenever the setpoint changes and again every tick; must be cheap and
        idempotent. Values are always multiples of 1 mA within +-u_max.
        """
        ...


@dataclass(frozen=True)
class DeviceConfig:
    """Identity and limits the device announces in IDENT and enforces."""

    device_id: int = 0x4B4E5246  # b"FRNK" little-endian
    firmware: tuple[int, int, int] = (1, 0, 0)
    protocol_major: int = PROTOCOL_MAJOR  # overridable to emulate an incompatible device
    protocol_minor: int = PROTOCOL_MINOR
    tick_rate_hz: int = 1000
    watchdog_ms: int = 5
    u_max_A: float = 15.0
    # Measured-current trip level; above the command clamp so ripple on a saturated command
    # does not trip it, low enough to catch a runaway driver.
    overcurrent_A: float = 20.0
    scaling: EncoderScaling = field(default_factory=EncoderScaling)
    # Horizon entries stored per COMMAND (1.1; a device of minor version 0 stores none).
    horizon_max: int = HORIZON_LIMIT

    def __post_init__(self):
        if not 0 < self.watchdog_ms <= 0xFFFF:
            raise ValueError("watchdog_ms must be in 1..65535")
        if not 0 < self.u_max_A <= 32.767:
            raise ValueError("u_max_A must be in (0, 32.767] (int16 mA on the wire)")
        if not (0 <= self.protocol_major <= 255 and 0 <= self.protocol_minor <= 255):
            raise ValueError("protocol_major and protocol_minor must be in 0..255 (u8 on the wire)")
        if len(self.firmware) != 3 or not all(0 <= x <= 255 for x in self.firmware):
            raise ValueError("firmware must be three numbers in 0..255 (u8 on the wire)")
        if not 0 < self.tick_rate_hz <= 0xFFFF:
            raise ValueError("tick_rate_hz must be in 1..65535 (u16 on the wire)")
        if not 0 <= self.horizon_max <= HORIZON_LIMIT:
            raise ValueError(f"horizon_max must be in 0..{HORIZON_LIMIT} (a COMMAND body holds at most that many)")

    @property
    def stored_horizon(self) -> int:
        """What IDENT announces and the device plays: nothing for a 1.0 device."""
        return self.horizon_max if self.protocol_minor >= 1 else 0


@dataclass
class FaultConfig:
    """Faults the emulator injects. Rates are per frame, drawn from a seeded RNG so a run
    repeats exactly; scheduled events are on the caller's clock and fire once each."""

    seed: int = 0
    drop_tx: float = 0.0      # share of outgoing frames lost on the wire
    corrupt_tx: float = 0.0   # share of outgoing frames with one byte changed
    forge_tx: float = 0.0     # share of outgoing frames with one payload byte changed and the CRC
                              # recomputed: the corruption CRC cannot catch (1 in 65536 of random ones)
    garbage_tx: float = 0.0   # share of outgoing frames preceded by 1..16 random bytes
    drop_rx: float = 0.0      # share of received (good) frames lost before the firmware sees them
    corrupt_rx: float = 0.0   # share of received byte chunks with one byte changed
    delay_tx_us: int = 0      # every outgoing frame leaves this much later (order kept)
    stall_at_us: int | None = None  # firmware stops communicating (the safety tick keeps running)
    stall_for_us: int = 0
    disconnect_at_us: int | None = None  # link gone for good: no bytes in or out
    reset_at_us: int | None = None       # device reboots


@dataclass
class DeviceStats:
    rx_lost: int = 0
    rx_reordered: int = 0
    rx_unexpected: int = 0        # good frames of device->host types
    hellos: int = 0               # sessions opened (HELLOs answered)
    commands_received: int = 0    # valid, in-order COMMANDs (they feed the watchdog)
    commands_applied: int = 0     # ... of which applied (armed, no fault)
    watchdog_trips: int = 0
    # Tick periods that ended without their own answer (a missed deadline, armed): run on an
    # entry of the active command's horizon, or past its end on the held last entry.
    horizon_ticks: int = 0
    held_ticks: int = 0
    late_commands: int = 0        # COMMANDs accepted armed with lag >= 1 (aligned into their horizon)
    expired_commands: int = 0     # ... of which the whole horizon had passed (lag > h)
    resets: int = 0
    ticks: int = 0
    tx_frames: int = 0
    tx_bytes: int = 0
    injected_tx_drops: int = 0
    injected_tx_corruptions: int = 0
    injected_rx_drops: int = 0
    injected_rx_corruptions: int = 0
    injected_tx_forgeries: int = 0


class WireRig:
    """The test rig on a device's wire: FaultConfig's injected faults (frames dropped, corrupted,
    forged under a valid CRC, prefixed with garbage or delayed; bytes corrupted on the way in;
    a stall, a disconnect and a reset at scheduled times). The Python device and the C
    firmware's POSIX port (cdevice.CDevice) share it so that both draw the same seeded faults in
    the same order and their byte streams can be compared. The owner provides ``_rig_counts``
    (the DeviceStats that counts injections and traffic) and ``reset(now_us)``."""

    _rig_counts: DeviceStats

    def _init_rig(self, faults: FaultConfig | None) -> None:
        self.fault_config = faults or FaultConfig()
        self._rng = random.Random(self.fault_config.seed)
        self._events = {
            "stall": self.fault_config.stall_at_us,
            "disconnect": self.fault_config.disconnect_at_us,
            "reset": self.fault_config.reset_at_us,
        }
        self._tx_queue: list[tuple[int, bytes]] = []
        self._one_shot = {"drop_tx": 0, "corrupt_tx": 0, "drop_rx": 0}
        self._stall_until_us: int | None = None
        self._rx_pending = bytearray()
        self.disconnected = False

    def stalled(self, now_us: int) -> bool:
        return self._stall_until_us is not None and now_us < self._stall_until_us

    @property
    def next_output_us(self) -> int | None:
        return self._tx_queue[0][0] if self._tx_queue else None

    def inject_drop_tx(self, n: int = 1) -> None:
        self._one_shot["drop_tx"] += n

    def inject_corrupt_tx(self, n: int = 1) -> None:
        self._one_shot["corrupt_tx"] += n

    def inject_drop_rx(self, n: int = 1) -> None:
        self._one_shot["drop_rx"] += n

    def inject_stall(self, now_us: int, duration_us: int) -> None:
        self._stall_until_us = now_us + duration_us

    def disconnect(self) -> None:
        """The link is gone for good: no bytes in or out from now on. Only communication
        stops; the tick (sensors, fault latching, the watchdog) keeps running."""
        self.disconnected = True
        self._tx_queue.clear()
        self._rx_pending.clear()

    def _receive(self, data: bytes, now_us: int) -> None:
        """Bytes from the host onto the device's input buffer, through the rig's faults."""
        self._scheduled(now_us)
        if self.disconnected:
            data = b""  # nothing arrives over a pulled cable
        if data and self._chance("corrupt_rx", self.fault_config.corrupt_rx):
            b = bytearray(data)
            b[self._rng.randrange(len(b))] ^= self._rng.randrange(1, 256)
            data = bytes(b)
            self._rig_counts.injected_rx_corruptions += 1
        self._rx_pending += data

    def _scheduled(self, now_us: int) -> None:
        ev = self._events
        if ev["reset"] is not None and now_us >= ev["reset"]:
            ev["reset"] = None
            self.reset(now_us)
        if ev["stall"] is not None and now_us >= ev["stall"]:
            self.inject_stall(ev["stall"], self.fault_config.stall_for_us)
            ev["stall"] = None
        if ev["disconnect"] is not None and now_us >= ev["disconnect"]:
            ev["disconnect"] = None
            self.disconnect()

    def _chance(self, kind: str, rate: float) -> bool:
        if self._one_shot.get(kind, 0) > 0:
            self._one_shot[kind] -= 1
            return True
        return rate > 0 and self._rng.random() < rate

    def _send_wire(self, wire: bytes, now_us: int) -> None:
        """Queue one encoded frame for the wire, through the rig's faults."""
        fc, counts = self.fault_config, self._rig_counts
        if self._chance("drop_tx", fc.drop_tx):
            counts.injected_tx_drops += 1
            return
        if fc.forge_tx and self._rng.random() < fc.forge_tx:
            wire = self._forge(wire)
            counts.injected_tx_forgeries += 1
        if self._chance("corrupt_tx", fc.corrupt_tx):
            b = bytearray(wire)
            b[self._rng.randrange(1, len(b) - 1)] ^= self._rng.randrange(1, 256)  # inside the delimiters
            wire = bytes(b)
            counts.injected_tx_corruptions += 1
        if fc.garbage_tx and self._rng.random() < fc.garbage_tx:
            wire = bytes(self._rng.randrange(1, 256) for _ in range(self._rng.randint(1, 16))) + wire
        due = now_us + fc.delay_tx_us
        if self._tx_queue:
            due = max(due, self._tx_queue[-1][0])
        self._tx_queue.append((due, wire))

    def _forge(self, wire: bytes) -> bytes:
        """The frame with one payload byte changed under a valid CRC (its seq unchanged)."""
        body = bytearray(cobs.decode(wire.strip(DELIMITER))[:-CRC.size])
        if len(body) > HEADER.size:
            body[self._rng.randrange(HEADER.size, len(body))] ^= self._rng.randrange(1, 256)
        body += CRC.pack(crc16(bytes(body)))
        return DELIMITER + cobs.encode(bytes(body)) + DELIMITER

    def _flush(self, now_us: int) -> bytes:
        n = 0
        while n < len(self._tx_queue) and self._tx_queue[n][0] <= now_us:
            n += 1
        if not n:
            return b""
        out = b"".join(w for _, w in self._tx_queue[:n])
        del self._tx_queue[:n]
        self._rig_counts.tx_frames += n
        self._rig_counts.tx_bytes += len(out)
        return out


class DeviceProtocol(WireRig):
    """FRANK's firmware protocol logic. Drive it with :meth:`on_bytes` and :meth:`tick`.

    Every public method returns the bytes due for transmission at ``now_us`` (possibly
    empty); when ``delay_tx_us`` holds frames back, call :meth:`service` to collect them
    (``next_output_us`` says when). Once :attr:`disconnected` is true the caller should close
    its transport but keep calling :meth:`tick`: the link is gone, the firmware is not, and its
    watchdog must still zero the current and latch WATCHDOG (a host that vanished sends no
    more commands).
    """

    def __init__(self, plant: Plant, config: DeviceConfig | None = None,
                 faults: FaultConfig | None = None, now_us: int = 0):
        self.plant = plant
        self.config = config or DeviceConfig()
        self.stats = self._rig_counts = DeviceStats()
        self._init_rig(faults)
        self.decoder = FrameDecoder()
        self.rx_seq = SeqTracker()
        self._u_max_mA = amps_to_mA(self.config.u_max_A)
        self._overcurrent_mA = amps_to_mA(min(self.config.overcurrent_A, 32.767))
        self._boot(now_us)
        self.stats.resets = 0  # power-on is not counted as a reset

    # -- state ------------------------------------------------------------------------------

    def _boot(self, now_us: int) -> None:
        self.boot_us = now_us
        self.armed = False
        self.session = False
        self.faults = int(Fault.RESET)  # every boot reports itself until CLEAR_FAULT
        self._active_faults = 0
        self.setpoint_mA = (0, 0)
        self.last_cmd_us = now_us
        self.deadline_us = now_us + self.watchdog_us
        self.last_cmd_seq = 0
        self.tx_seq = 0
        self.tick_n = 0
        self._tel_seqs = [_NOT_SENT] * SEQ_RING
        self._clear_horizon()
        self._rx_pending = bytearray()
        self._tx_queue.clear()
        self.decoder.reset()
        self.rx_seq.resync()
        self.stats.resets += 1
        self.plant.apply_current(0.0, 0.0)

    @property
    def watchdog_us(self) -> int:
        return self.config.watchdog_ms * 1000

    @property
    def tick_us(self) -> int:
        return 1_000_000 // self.config.tick_rate_hz

    @property
    def setpoint_A(self) -> tuple[float, float]:
        return mA_to_amps(self.setpoint_mA[0]), mA_to_amps(self.setpoint_mA[1])

    def ident(self, nonce: int = 0) -> Ident:
        c = self.config
        return Ident(c.protocol_major, c.protocol_minor, tuple(c.firmware), c.device_id, nonce,
                     c.tick_rate_hz, c.watchdog_ms, self._u_max_mA, c.scaling, c.stored_horizon)

    def reset(self, now_us: int) -> bytes:
        """Reboot: disarmed, zero current, RESET latched, sequence numbers from 0."""
        self._boot(now_us)
        return b""

    # -- driving ------------------------------------------------------------------------------

    def on_bytes(self, data: bytes, now_us: int) -> bytes:
        """Bytes received from the host. Commands take effect immediately."""
        self._receive(data, now_us)
        return self.service(now_us)

    def service(self, now_us: int) -> bytes:
        """Everything but the tick: scheduled faults, watchdog, buffered input, due output."""
        self._scheduled(now_us)
        self._check_watchdog(now_us)  # before anything else, connected or not
        if self.disconnected:
            return b""
        if not self.stalled(now_us) and self._rx_pending:
            data = bytes(self._rx_pending)
            self._rx_pending.clear()
            for frame in self.decoder.feed(data):
                self._handle(frame, now_us)
        return self._flush(now_us)

    def tick(self, now_us: int, send: bool = True) -> bytes:
        """One device control tick: watchdog, horizon playback, sensors, fault latching, TELEMETRY.

        ``send=False``: a tick whose TELEMETRY is not sent (the emulator catching up on ticks it
        overslept); everything else happens, so the horizon advances one entry per tick.
        """
        out = self.service(now_us)
        self.stats.ticks += 1
        self.tick_n += 1
        self._play_next()
        sample = self.plant.read_raw()
        active = int(sample.faults)
        if max(abs(sample.i_leg_mA), abs(sample.i_hip_mA)) > self._overcurrent_mA:
            active |= Fault.OVERCURRENT
        self._active_faults = active
        if active:
            self.faults |= active
        if self.faults and self.armed:
            self._disarm()
        self.plant.apply_current(*self.setpoint_A)
        slot = self.tick_n % SEQ_RING
        self._tel_seqs[slot] = _NOT_SENT
        if self.stalled(now_us) or self.disconnected or not send:
            return out  # no telemetry, but the safety work above has run
        flags = (TelemetryFlags.ARMED if self.armed else 0) | (TelemetryFlags.CONTACT if sample.contact else 0) \
            | (TelemetryFlags.SESSION if self.session else 0)
        c = sample.counts
        st = self.decoder.stats
        tel = Telemetry(
            (now_us - self.boot_us) % U32, c.L, c.La, c.theta, c.x, c.y, sample.i_leg_mA, sample.i_hip_mA,
            int(flags), self.faults, self.last_cmd_seq, (st.crc_errors + st.malformed) & 0xFFFF,
        )
        self._tel_seqs[slot] = self.tx_seq
        self._send(tel, now_us)
        return out + self._flush(now_us)

    # -- internals ----------------------------------------------------------------------------

    def _disarm(self) -> None:
        self.armed = False
        self._clear_horizon()
        self.setpoint_mA = (0, 0)
        self.plant.apply_current(0.0, 0.0)

    def _clear_horizon(self) -> None:
        # E[0..h] of the active command (docs/protocol.md §5a) and the index playing now
        self._entries: list[tuple[int, int]] = []
        self._since = 0  # ticks since the TELEMETRY the active command answers (its lag now)

    def _clamped(self, entry: tuple[int, int]) -> tuple[int, int]:
        lim = self._u_max_mA
        return max(-lim, min(lim, entry[0])), max(-lim, min(lim, entry[1]))

    def _play_next(self) -> None:
        """At a tick: the next entry of the active command, the last one held (§5a item 2)."""
        if not (self.armed and self._entries):
            return
        h = len(self._entries) - 1
        if self._since >= 1:  # the period that just ended got no answer of its own: entry _since ran it
            if self._since <= h:
                self.stats.horizon_ticks += 1
            else:
                self.stats.held_ticks += 1
        self._since = min(self._since + 1, SEQ_RING)
        self.setpoint_mA = self._entries[min(self._since, h)]

    def _lag(self, answers_seq: int) -> int | None:
        """Ticks since the TELEMETRY ``answers_seq`` was sent; None if not among the last SEQ_RING."""
        ring, n = self._tel_seqs, self.tick_n
        for j in range(SEQ_RING):
            if ring[(n - j) % SEQ_RING] == answers_seq:
                return j
        return None

    def trip_watchdog(self) -> None:
        """Zero the current, disarm and latch WATCHDOG now, whatever the clock says: for a
        caller whose own clock is not the device's (the lockstep emulator's wall-clock watchdog,
        docs/protocol.md §8)."""
        if self.armed:
            self.faults |= Fault.WATCHDOG
            self.stats.watchdog_trips += 1
            self._disarm()

    def _check_watchdog(self, now_us: int) -> None:
        if self.armed and now_us > self.deadline_us:
            self.faults |= Fault.WATCHDOG
            self.stats.watchdog_trips += 1
            self._disarm()

    def _send(self, msg, now_us: int) -> None:
        wire = encode_frame(msg, self.tx_seq)
        self.tx_seq = (self.tx_seq + 1) & 0xFFFF
        self._send_wire(wire, now_us)

    def _ack(self, req_type: int, req_seq: int, status: AckStatus, now_us: int) -> None:
        self._send(Ack(req_type, req_seq, int(status), self.faults, self.armed), now_us)

    def _handle(self, frame: Frame, now_us: int) -> None:
        msg = frame.msg
        if frame.msg_type in DEVICE_TO_HOST:
            self.stats.rx_unexpected += 1
            return
        if self._chance("drop_rx", self.fault_config.drop_rx):
            self.stats.injected_rx_drops += 1
            return
        if isinstance(msg, (Hello, ForeignVersion)):
            # A new session: whoever was driving before is gone, so nothing keeps moving.
            self.rx_seq.resync(frame.seq)
            self._disarm()
            self.session = isinstance(msg, Hello) and msg.proto_major == self.config.protocol_major
            self._send(self.ident(msg.nonce), now_us)
            self.stats.hellos += 1
            return
        verdict = self.rx_seq.observe(frame.seq)
        self.stats.rx_lost, self.stats.rx_reordered = self.rx_seq.lost, self.rx_seq.reordered
        if verdict is SeqVerdict.STALE:
            return
        if isinstance(msg, Command):
            self._on_command(msg, frame.seq, now_us)
        elif isinstance(msg, Arm):
            if not self.session:
                self._ack(frame.msg_type, frame.seq, AckStatus.REFUSED_NO_SESSION, now_us)
            elif self.faults:
                self._ack(frame.msg_type, frame.seq, AckStatus.REFUSED_FAULT, now_us)
            else:
                if not self.armed:
                    self.armed = True
                    self._clear_horizon()
                    self.setpoint_mA = (0, 0)
                    self.last_cmd_us = now_us
                    # The current is zero until the first COMMAND, so the host may take as long
                    # for it as for any tick: a watchdog period, plus the horizon it could have
                    # sent (docs/protocol.md §7). A busy host's first answer is often its slowest.
                    self.deadline_us = now_us + self.watchdog_us + self.config.stored_horizon * self.tick_us
                self._ack(frame.msg_type, frame.seq, AckStatus.OK, now_us)
        elif isinstance(msg, Disarm):
            self._disarm()
            self._ack(frame.msg_type, frame.seq, AckStatus.OK, now_us)
        elif isinstance(msg, ClearFault):
            self.faults = self._active_faults
            status = AckStatus.REFUSED_FAULT if self.faults else AckStatus.OK
            self._ack(frame.msg_type, frame.seq, status, now_us)
        elif isinstance(msg, UnknownMessage):
            self._ack(msg.msg_type, frame.seq, AckStatus.UNSUPPORTED, now_us)

    def _on_command(self, cmd: Command, seq: int, now_us: int) -> None:
        self._check_watchdog(now_us)  # a command arriving after the deadline must not move anything
        self.stats.commands_received += 1
        self.last_cmd_us = now_us
        self.last_cmd_seq = seq
        self.deadline_us = now_us + self.watchdog_us
        if not self.armed:
            return  # not stored: nothing from before an ARM is played after it
        h_max = self.config.stored_horizon
        entries = [(cmd.u_leg_mA, cmd.u_hip_mA)] + list((cmd.horizon or ())[:h_max])
        self._entries = [self._clamped(e) for e in entries]
        h = len(self._entries) - 1
        lag = self._lag(cmd.answers_seq)
        if lag is None or lag > h:
            # the whole horizon has passed: hold the last entry, deadline as in 1.0
            self._since = SEQ_RING if lag is None else lag
            self.stats.expired_commands += 1
        else:
            self._since = lag
            self.deadline_us += (h - lag) * self.tick_us
        if lag != 0:
            self.stats.late_commands += 1
        self.setpoint_mA = self._entries[min(self._since, h)]
        self.stats.commands_applied += 1
        self.plant.apply_current(*self.setpoint_A)
