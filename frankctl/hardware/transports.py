"""The emulated device's two links, a raw pty or a TCP socket on 127.0.0.1: bytes in and out,
never blocking the device's tick (a full buffer drops, as an overrun UART would)."""
from __future__ import annotations

import errno
import os
import socket

from .pty import open_raw_pty


class PtyTransport:
    """A raw pseudo-terminal: the host opens its slave path as it opens FRANK's serial port."""

    def __init__(self):
        self.master, self.slave, self.path = open_raw_pty()
        os.set_blocking(self.master, False)
        self.open = True
        self.tx_overflow = 0

    @property
    def url(self) -> str:
        return self.path

    def rlist(self) -> list:
        return [self.master] if self.open else []

    def read(self, ready: list) -> bytes:
        if not self.open or self.master not in ready:
            return b""
        try:
            return os.read(self.master, 65536)
        except BlockingIOError:
            return b""
        except OSError as e:
            if e.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes) -> None:
        if not (data and self.open):
            return
        try:
            os.write(self.master, data)  # a partial write tears a frame, as an overrun UART would
        except BlockingIOError:
            self.tx_overflow += 1  # nobody reading: drop, never delay the tick
        except OSError:
            self.tx_overflow += 1

    def pull_cable(self) -> None:
        # Closing the master hangs up the slave: the host's next read fails like a pulled cable.
        if self.open:
            self.open = False
            os.close(self.master)
            os.close(self.slave)

    def close(self) -> None:
        self.pull_cable()


class TcpTransport:
    """One host at a time on 127.0.0.1; the device keeps ticking with nobody connected."""

    def __init__(self, port: int):
        self.server = socket.create_server(("127.0.0.1", port))
        self.server.setblocking(False)
        self.port = self.server.getsockname()[1]
        self.conn: socket.socket | None = None
        self.open = True
        self.tx_overflow = 0
        self.connections = 0

    @property
    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    def rlist(self) -> list:
        if not self.open:
            return []
        return [self.server] + ([self.conn] if self.conn is not None else [])

    def _drop_conn(self) -> None:
        if self.conn is not None:
            try:
                self.conn.close()
            finally:
                self.conn = None

    def read(self, ready: list) -> bytes:
        if not self.open:
            return b""
        if self.server in ready:
            try:
                c, _ = self.server.accept()
            except BlockingIOError:
                c = None
            if c is not None:
                if self.conn is not None:
                    c.close()  # a second host would fight the first for the robot
                else:
                    c.setblocking(False)
                    c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # 43-byte frames must not wait
                    self.conn = c
                    self.connections += 1
        if self.conn is not None and self.conn in ready:
            try:
                data = self.conn.recv(65536)
            except BlockingIOError:
                return b""
            except OSError:
                data = b""
            if not data:
                self._drop_conn()
            return data
        return b""

    def write(self, data: bytes) -> None:
        if not (data and self.conn is not None):
            return
        try:
            self.conn.send(data)
        except BlockingIOError:
            self.tx_overflow += 1
        except OSError:
            self._drop_conn()

    def pull_cable(self) -> None:
        self._drop_conn()
        if self.open:
            self.open = False
            self.server.close()

    def close(self) -> None:
        self.pull_cable()
