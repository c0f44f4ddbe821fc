"""Host side of the FRANK serial link: transport, handshake, arming, commands (the session).

Any pyserial URL works as the port (``/dev/ttyACM0``, a pty path, ``socket://host:port``,
``loop://``), so the same code drives the robot and the emulator. The host trusts nothing
the device says about safety: it clamps every current to u_max before it leaves the host,
refuses NaN, and checks position bounds and deadline misses itself
(frankctl.hardware.safety.SafetyMonitor, the policy; the emulator's pty is frankctl.hardware.pty).
"""
from __future__ import annotations

import math
import random
import select
import socket
import time
from collections import deque
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np
import serial

from .protocol import (
    HOST_TO_DEVICE,
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    Ack,
    AckStatus,
    Arm,
    ClearFault,
    Command,
    CommandFlags,
    Disarm,
    EncoderScaling,
    Fault,
    ForeignVersion,
    FrameDecoder,
    HORIZON_LIMIT,
    MA_PER_A,
    Hello,
    Ident,
    SensorSI,
    SeqTracker,
    SeqVerdict,
    Telemetry,
    UnknownMessage,
    amps_to_mA,
    mA_to_amps,
    counts_to_si,
    encode_frame,
    fault_names,
)

if TYPE_CHECKING:
    pass

# 43 bytes of telemetry per ms is ~430 kbit/s on an 8N1 UART; USB CDC and ptys ignore the rate.
DEFAULT_BAUD = 921_600
U32 = 1 << 32


class LinkError(RuntimeError):
    """Anything that ends a session: the run must stop with zero current and disarm."""


class LinkTimeout(LinkError):
    pass


class LinkDisconnected(LinkError):
    pass


class ProtocolMismatch(LinkError):
    """Protocol major version or device identity is not what the host accepts."""


class ArmRefused(LinkError):
    def __init__(self, message: str, ack: Ack | None = None):
        super().__init__(message)
        self.ack = ack


class UnsafeCommand(ValueError):
    """A non-finite current was asked for; nothing was sent."""


@dataclass
class LinkStats:
    bytes_rx: int = 0
    bytes_tx: int = 0
    frames_rx: int = 0
    frames_tx: int = 0
    crc_errors: int = 0
    malformed: int = 0
    lost_frames: int = 0
    reordered: int = 0
    seq_discontinuities: int = 0
    unexpected: int = 0            # good frames the host does not expect (host->device types, unknown)
    telemetry_superseded: int = 0  # received but skipped by poll_telemetry for a newer one
    telemetry_overflow: int = 0    # dropped from the receive queue because nobody polled
    clamped_commands: int = 0
    commands_sent: int = 0
    arm_acked_by_telemetry: int = 0  # ARMs whose ACK was lost, confirmed by an ARMED telemetry frame

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass(frozen=True)
class TelemetrySample:
    """One TELEMETRY frame as received: raw, in SI, and when."""

    seq: int               # the frame's seq: pass it to send_command(answering_seq=...)
    tel: Telemetry
    si: SensorSI           # L [m], La [m], theta [rad], x [m], y [m]
    t_device_s: float      # device time, unwrapped across the u32 wrap; restarts on device reset
    host_rx_s: float       # time.perf_counter() when the frame was decoded

    @property
    def i_leg_A(self) -> float:
        return self.tel.i_leg_A

    @property
    def i_hip_A(self) -> float:
        return self.tel.i_hip_A

    @property
    def faults(self) -> int:
        return self.tel.faults

    @property
    def armed(self) -> bool:
        return self.tel.armed

    @property
    def contact(self) -> bool:
        return self.tel.contact


class HostLink:
    """A session with one FRANK device over a pyserial URL.

    Typical use::

        with HostLink(url, u_max_A=p.u_max) as link:
            link.connect()            # raises ProtocolMismatch before anything can move
            link.clear_fault()        # a freshly booted device reports RESET
            link.arm()
            s = link.poll_telemetry(0.1)
            link.send_command(u_leg, u_hip, s.seq)
        # close(): zero current + DISARM, always attempted
    """

    def __init__(
        self,
        url: str,
        baudrate: int = DEFAULT_BAUD,
        *,
        u_max_A: float,
        dry_run: bool = False,
        expect_device_id: int | None = None,
        min_firmware: tuple[int, int, int] | None = None,
        telemetry_queue: int = 10_000,
        horizon: int = 0,
    ):
        if not (math.isfinite(u_max_A) and u_max_A > 0):
            raise ValueError(f"u_max_A must be a positive number, got {u_max_A!r}")
        if not 0 <= horizon <= HORIZON_LIMIT:
            raise ValueError(f"horizon must be in 0..{HORIZON_LIMIT} ticks, got {horizon!r}")
        # Entries per COMMAND the host is willing to send (protocol 1.1); the device may allow fewer.
        self.host_horizon = int(horizon)
        self.url = url
        self.host_u_max_A = float(u_max_A)
        self.dry_run = dry_run
        self.expect_device_id = expect_device_id
        self.min_firmware = tuple(min_firmware) if min_firmware is not None else None
        try:
            self._ser = serial.serial_for_url(url, baudrate=baudrate, timeout=0)
        except (serial.SerialException, OSError, ValueError) as e:
            raise LinkDisconnected(f"cannot open {url}: {e}") from e
        self._set_nodelay()
        self._fd = self._fileno()
        self.decoder = FrameDecoder()
        self.rx_seq = SeqTracker()
        self.stats = LinkStats()
        self.ident: Ident | None = None
        self.scaling = EncoderScaling()
        self.tx_seq = random.getrandbits(16)  # a restarted host does not look like a replay
        self._telemetry: deque[TelemetrySample] = deque(maxlen=telemetry_queue)
        self._telemetry_rx = 0  # TELEMETRY frames ingested, ever (tells "after this request")
        self._acks: deque[Ack] = deque(maxlen=64)
        self._idents: deque[Ident | ForeignVersion] = deque(maxlen=16)
        self._pending_nonce: int | None = None
        self._t_base_us = 0
        self._t_last_us: int | None = None
        self.last_telemetry: TelemetrySample | None = None
        self.closed = False
        self.close_command = None  # set by close()

    def __enter__(self) -> "HostLink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- limits ---------------------------------------------------------------------------

    @property
    def u_max_A(self) -> float:
        """The clamp applied to every command: the smaller of host and device limits."""
        if self.ident is None:
            return self.host_u_max_A
        return min(self.host_u_max_A, self.ident.u_max_A)

    @property
    def u_max_mA(self) -> int:
        return int(math.floor(self.u_max_A * 1000.0 + 1e-9))

    @property
    def horizon(self) -> int:
        """Horizon entries per COMMAND in this session: ``min(host horizon, IDENT horizon_max)``,
        0 for a 1.0 device (docs/protocol.md §9) or before connect()."""
        if self.ident is None or self.ident.proto_minor < 1:
            return 0
        return min(self.host_horizon, self.ident.horizon_max)

    def wire_A(self, u_A: float) -> float:
        """The current [A] a COMMAND carries for a request of ``u_A``: clamped to u_max, whole mA,
        zero in a dry run. What the device will apply, so what a prediction must assume."""
        if self.dry_run:
            return 0.0
        lim_A, lim_mA = self.u_max_A, self.u_max_mA
        return mA_to_amps(max(-lim_mA, min(lim_mA, amps_to_mA(max(-lim_A, min(lim_A, u_A))))))

    # -- session ----------------------------------------------------------------------------

    def connect(self, timeout_s: float = 2.0, hello_interval_s: float = 0.2) -> Ident:
        """HELLO -> IDENT; checks protocol major and identity. Does not arm.

        Starts a new session: :attr:`stats` and sequence tracking restart here.
        """
        try:
            self._ser.reset_input_buffer()  # stale telemetry from before we opened
        except (serial.SerialException, OSError, AttributeError):
            pass
        self.decoder = FrameDecoder()
        self.rx_seq = SeqTracker()
        self.stats = LinkStats()
        self._telemetry.clear()
        self._acks.clear()
        self._idents.clear()
        self.ident = None
        self.last_telemetry = None
        self._t_last_us, self._t_base_us = None, 0
        nonce = self._pending_nonce = random.getrandbits(32)
        deadline = time.perf_counter() + timeout_s
        next_hello = 0.0
        try:
            while True:
                now = time.perf_counter()
                if now >= next_hello:
                    self._send(Hello(PROTOCOL_MAJOR, PROTOCOL_MINOR, nonce))
                    next_hello = now + hello_interval_s
                while self._idents:
                    ident = self._idents.popleft()
                    if isinstance(ident, ForeignVersion):
                        raise ProtocolMismatch(
                            f"device at {self.url} speaks protocol {ident.proto_major}.{ident.proto_minor}, "
                            f"host speaks {PROTOCOL_MAJOR}.{PROTOCOL_MINOR}: major versions must match"
                        )
                    if ident.nonce != nonce:
                        continue  # an answer to an earlier session's HELLO
                    self._check_identity(ident)
                    self.ident = ident
                    self.scaling = ident.scaling
                    return ident
                now = time.perf_counter()
                if now >= deadline:
                    raise LinkTimeout(f"no IDENT from {self.url} within {timeout_s:.3g} s")
                self._wait_and_pump(min(deadline, next_hello) - now)
        finally:
            self._pending_nonce = None

    def _check_identity(self, ident: Ident) -> None:
        if ident.proto_major != PROTOCOL_MAJOR:
            raise ProtocolMismatch(f"device protocol {ident.proto_major}.{ident.proto_minor}, host {PROTOCOL_MAJOR}.x")
        if self.expect_device_id is not None and ident.device_id != self.expect_device_id:
            raise ProtocolMismatch(
                f"device id 0x{ident.device_id:08X} is not the expected 0x{self.expect_device_id:08X}"
            )
        if self.min_firmware is not None and tuple(ident.firmware) < self.min_firmware:
            raise ProtocolMismatch(
                f"device firmware {ident.firmware_str} is older than the required "
                f"{'.'.join(map(str, self.min_firmware))}"
            )
        if ident.tick_rate_hz <= 0 or ident.u_max_mA <= 0:
            raise ProtocolMismatch(f"device announces tick rate {ident.tick_rate_hz} Hz, u_max {ident.u_max_mA} mA")

    def clear_fault(self, timeout_s: float = 1.0) -> Ack:
        """Clear latched faults; the ACK's status is REFUSED_FAULT if a cause persists."""
        return self._request(ClearFault(), timeout_s)

    def arm(self, timeout_s: float = 1.0, retry_s: float = 0.1) -> Ack:
        """Allow currents. The caller must send commands within the device watchdog time after this returns.

        The acknowledgement is the ACK, or (if that was lost) the first TELEMETRY frame received
        after the ARM with the ARMED flag set: the device is armed, and its watchdog (5 ms by
        default) would trip long before a retry after ``retry_s``. Such a frame is answered at
        once with a zero COMMAND, which feeds the watchdog, and is left in the telemetry queue
        for the caller; the returned ACK is then synthesised from it (status OK). Only if
        neither arrives within ``retry_s`` is ARM sent again (with a new seq).
        """
        if self.ident is None:
            raise ArmRefused("not connected: arm only after a successful connect()")
        deadline = time.perf_counter() + timeout_s
        sent: set[int] = set()  # an ACK to an earlier ARM of this call counts too
        rx_before = self._telemetry_rx
        while True:
            seq = self._send(Arm())
            sent.add(seq)
            retry_at = min(deadline, time.perf_counter() + retry_s)
            ack = None
            while True:
                ack = self._take_ack(int(Arm.TYPE), sent)
                s = self.last_telemetry  # the newest: an armed frame followed by an unarmed one is not armed
                if ack is None and self._telemetry_rx > rx_before and s is not None and s.armed:
                    self.send_command(0.0, 0.0, s.seq)  # feed the watchdog now, not after a retry
                    self.stats.arm_acked_by_telemetry += 1
                    ack = Ack(int(Arm.TYPE), seq, int(AckStatus.OK), s.faults, True)
                now = time.perf_counter()
                if ack is not None or now >= retry_at:
                    break
                self._wait_and_pump(retry_at - now)
            if ack is not None:
                break
            if time.perf_counter() >= deadline:
                raise LinkTimeout(f"no ACK to ARM from {self.url} within {timeout_s:.3g} s")
        if ack.status != AckStatus.OK:
            why = {AckStatus.REFUSED_FAULT: f"latched faults {fault_names(ack.faults)}",
                   AckStatus.REFUSED_NO_SESSION: "no session (HELLO not accepted)"}.get(ack.status, f"status {ack.status}")
            raise ArmRefused(f"device refused to arm: {why}", ack)
        return ack

    def disarm(self, timeout_s: float = 1.0) -> Ack:
        return self._request(Disarm(), timeout_s)

    def close(self, timeout_s: float = 0.2) -> bool:
        """Zero current and DISARM (best effort, never raises), then close the port.

        Returns True if the device acknowledged the DISARM.
        """
        if self.closed:
            return False
        acked = False
        last = self.last_telemetry.seq if self.last_telemetry else 0
        zero = Command(0, 0, int(CommandFlags.DRY_RUN) if self.dry_run else 0, last)
        # (time, seq, command, sent): what the final zero command did, for the run's commands.csv
        self.close_command = (time.perf_counter(), self.tx_seq, zero, False)
        try:
            self._send(zero)
            self.close_command = self.close_command[:3] + (True,)
            acked = self._request(Disarm(), timeout_s, retry_s=timeout_s / 2).status == AckStatus.OK
        except Exception:  # noqa: BLE001 - closing must go on whatever the link does
            pass
        finally:
            self.closed = True
            try:
                self._ser.close()
            except Exception:  # noqa: BLE001
                pass
        return acked

    # -- the control-loop path ------------------------------------------------------------------

    def poll_telemetry(self, timeout_s: float) -> TelemetrySample | None:
        """The newest telemetry received since the last poll (None on timeout); older frames
        received in the meantime are skipped and counted in ``stats.telemetry_superseded``."""
        samples = self.poll_telemetry_all(timeout_s)
        if not samples:
            return None
        self.stats.telemetry_superseded += len(samples) - 1
        return samples[-1]

    def poll_telemetry_all(self, timeout_s: float) -> list[TelemetrySample]:
        """Every telemetry frame received since the last poll, oldest first; waits up to
        ``timeout_s`` for at least one."""
        self._pump()
        if not self._telemetry and timeout_s > 0:
            deadline = time.perf_counter() + timeout_s
            while not self._telemetry:
                remaining = deadline - time.perf_counter()
                if remaining <= 0:
                    break
                self._wait_and_pump(remaining)
        out = list(self._telemetry)
        self._telemetry.clear()
        return out

    def send_command(self, u_leg_A: float, u_hip_A: float, answering_seq: int, flags: int = 0,
                     horizon_A=None) -> Command:
        """Send motor currents [A], clamped here to +-u_max; returns what was actually sent.

        ``horizon_A``: predicted (u_leg, u_hip) [A] pairs for the following ticks (protocol 1.1),
        clamped the same way and cut to :attr:`horizon` entries; a 1.0 device gets none.
        Raises :class:`UnsafeCommand` (sending nothing) for NaN or infinite currents, in the
        main setpoint or any entry.
        """
        if not (math.isfinite(u_leg_A) and math.isfinite(u_hip_A)):
            raise UnsafeCommand(f"refusing non-finite currents u_leg={u_leg_A!r}, u_hip={u_hip_A!r}")
        n = self.horizon if horizon_A is not None else 0
        h = np.asarray(horizon_A, dtype=float).reshape(-1, 2)[:n] if n else None
        if h is not None and not np.isfinite(h).all():
            raise UnsafeCommand(f"refusing non-finite horizon currents {h[~np.isfinite(h).all(axis=1)][0].tolist()}")
        if self.dry_run:
            u_leg_A = u_hip_A = 0.0
            flags |= CommandFlags.DRY_RUN
        lim_A, lim_mA = self.u_max_A, self.u_max_mA
        clamped = abs(u_leg_A) > lim_A or abs(u_hip_A) > lim_A
        # Clamp in A and again in mA so rounding can never step over the limit.
        u_leg_mA = max(-lim_mA, min(lim_mA, amps_to_mA(max(-lim_A, min(lim_A, u_leg_A)))))
        u_hip_mA = max(-lim_mA, min(lim_mA, amps_to_mA(max(-lim_A, min(lim_A, u_hip_A)))))
        if clamped:
            self.stats.clamped_commands += 1
        # The main setpoint's clamp and rounding (ties to even), vectorised: this is on the
        # deadline's path, and per-entry Python cost 150 us for 25 entries.
        horizon: tuple = ()
        if h is not None and len(h):
            if self.dry_run:
                h = np.zeros_like(h)
            h_mA = np.clip(np.rint(np.clip(h, -lim_A, lim_A) * MA_PER_A), -lim_mA, lim_mA).astype(np.int64)
            horizon = tuple(map(tuple, h_mA.tolist()))
        cmd = Command(u_leg_mA, u_hip_mA, int(flags) & 0xFF, answering_seq & 0xFFFF, horizon)
        self._send(cmd)
        self.stats.commands_sent += 1
        return cmd

    # -- internals ----------------------------------------------------------------------------

    def _fileno(self) -> int | None:
        try:
            return self._ser.fileno()
        except (AttributeError, NotImplementedError, OSError, ValueError, serial.SerialException):
            return None  # loop:// and friends: poll instead of select

    def _send(self, msg) -> int:
        seq = self.tx_seq
        wire = encode_frame(msg, seq)
        self.tx_seq = (seq + 1) & 0xFFFF
        try:
            self._ser.write(wire)
        except (serial.SerialException, OSError) as e:
            raise LinkDisconnected(f"write to {self.url} failed: {e}") from e
        self.stats.bytes_tx += len(wire)
        self.stats.frames_tx += 1
        return seq

    def _request(self, msg, timeout_s: float, retry_s: float = 0.1) -> Ack:
        deadline = time.perf_counter() + timeout_s
        while True:
            seq = self._send(msg)
            retry_at = min(deadline, time.perf_counter() + retry_s)
            while True:
                ack = self._take_ack(int(msg.TYPE), {seq})
                if ack is not None:
                    return ack
                now = time.perf_counter()
                if now >= retry_at:
                    break
                self._wait_and_pump(retry_at - now)
            if time.perf_counter() >= deadline:
                raise LinkTimeout(f"no ACK to {msg.TYPE.name} from {self.url} within {timeout_s:.3g} s")

    def _take_ack(self, msg_type: int, seqs: set[int]) -> Ack | None:
        for ack in self._acks:
            if ack.acked_type == msg_type and ack.acked_seq in seqs:
                self._acks.remove(ack)
                return ack
        return None

    def _set_nodelay(self) -> None:
        """TCP_NODELAY on ``socket://`` ports: with Nagle on, a 15-byte COMMAND can wait for
        the ACK of the previous segment (up to a delayed-ACK timeout, tens of ms), far past
        the 1 ms deadline. Nothing on a serial port corresponds to it.

        pyserial (3.5) has no public option for this, neither in the URL nor on the object,
        so this reaches into its ``socket://`` handler's ``_socket`` attribute. If a future
        pyserial renames it, nothing breaks; the link is only slower.
        """
        sock = getattr(self._ser, "_socket", None)
        if isinstance(sock, socket.socket) and sock.family in (socket.AF_INET, socket.AF_INET6):
            try:
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            except OSError:
                pass

    def _wait_and_pump(self, timeout_s: float) -> None:
        # callers pass what is left of a deadline, which a loaded host can overrun between their
        # check and this call: select() refuses a negative timeout, and that is no disconnect
        timeout_s = max(0.0, timeout_s)
        if self._fd is not None:
            try:
                select.select([self._fd], [], [], timeout_s)
            except (OSError, ValueError) as e:
                raise LinkDisconnected(f"{self.url}: {e}") from e
        else:
            time.sleep(min(timeout_s, 2e-4))
        self._pump()

    def _read(self) -> bytes:
        try:
            return self._ser.read(65536)
        except (serial.SerialException, OSError) as e:
            raise LinkDisconnected(f"read from {self.url} failed: {e}") from e

    def _pump(self) -> None:
        while True:
            data = self._read()
            if not data:
                break
            self._ingest(data)

    def _ingest(self, data: bytes) -> None:
        now = time.perf_counter()
        self.stats.bytes_rx += len(data)
        frames = self.decoder.feed(data)
        st = self.decoder.stats
        self.stats.crc_errors, self.stats.malformed = st.crc_errors, st.malformed
        for fr in frames:
            msg = fr.msg
            if fr.msg_type in HOST_TO_DEVICE or isinstance(msg, UnknownMessage):
                self.stats.unexpected += 1
                continue
            self.stats.frames_rx += 1
            # A reboot resets the device's seq to 0: its first telemetry says so via RESET.
            restarted = (isinstance(msg, Telemetry) and bool(msg.faults & Fault.RESET)
                         and self.last_telemetry is not None and not self.last_telemetry.faults & Fault.RESET)
            verdict = self.rx_seq.observe(fr.seq, restarted)
            self.stats.lost_frames = self.rx_seq.lost
            self.stats.reordered = self.rx_seq.reordered
            self.stats.seq_discontinuities = self.rx_seq.discontinuities
            if verdict is SeqVerdict.STALE:
                continue  # older than what we already acted on
            if isinstance(msg, Telemetry):
                self._telemetry_rx += 1
                if len(self._telemetry) == self._telemetry.maxlen:
                    self.stats.telemetry_overflow += 1
                sample = TelemetrySample(fr.seq, msg, counts_to_si(self.scaling, msg.counts),
                                         self._unwrap_us(msg.t_us) / 1e6, now)
                self._telemetry.append(sample)
                self.last_telemetry = sample
            elif isinstance(msg, Ack):
                self._acks.append(msg)
            elif isinstance(msg, (Ident, ForeignVersion)):
                if isinstance(msg, Ident) and msg.nonce == self._pending_nonce and msg.nonce is not None:
                    # Telemetry before our IDENT belongs to no session of ours; what follows
                    # it in this same chunk must already use the announced scaling.
                    self._telemetry.clear()
                    self.last_telemetry = None
                    self.scaling = msg.scaling
                self._idents.append(msg)

    def _unwrap_us(self, t_us: int) -> int:
        last = self._t_last_us
        if last is not None and t_us < last:
            if last - t_us > U32 // 2:
                self._t_base_us += U32
            else:
                self._t_base_us = 0  # device clock went back: it rebooted
        self._t_last_us = t_us
        return self._t_base_us + t_us
