"""Shared by the CLI tests: an in-process lockstep emulator and a command on a pseudo-terminal."""
from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import CONFIGS

ROOT = Path(__file__).resolve().parents[2]
APEX = str(CONFIGS / "apex_height.yaml")


@pytest.fixture()
def emulator():
    """A lockstep emulator in this process, on a pty another process can open."""
    from frankctl.config.load import load_experiment
    from frankctl.experiments.hardware import warm_host
    from frankctl.hardware.emulated_plant import warm_plant
    from frankctl.hardware.emulator import Emulator

    cfg, _ = load_experiment(APEX, ["commands.hops=1"])
    warm_host(cfg)
    warm_plant(cfg)
    em = Emulator(cfg, clock="lockstep").__enter__()
    yield em
    em.stop()


def run_on_a_terminal(args: list[str], answer: bytes, timeout_s: float = 90.0) -> tuple[int, str]:
    """run-hardware with its stdin on a pseudo-terminal; ``answer`` is typed at the prompt."""
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "frankctl.cli.hardware_cmd", "run-hardware", *args], cwd=ROOT,
                         stdin=slave, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    os.close(slave)
    fd, buf, end = p.stdout.fileno(), b"", time.monotonic() + timeout_s

    def read_some() -> bytes:
        ready, _, _ = select.select([fd], [], [], 0.2)
        return os.read(fd, 65536) if ready else b""

    try:
        while b"[y/N]" not in buf and time.monotonic() < end and p.poll() is None:
            buf += read_some()
        assert b"[y/N]" in buf, buf.decode(errors="replace")
        os.write(master, answer)
        while time.monotonic() < end:
            chunk = read_some()
            buf += chunk
            if p.poll() is not None and not chunk:
                break
    finally:
        if p.poll() is None:
            p.kill()
        p.wait()
        os.close(master)
    out = buf.decode(errors="replace")
    return p.returncode, out




class Terminal:
    """A command with stdin, stdout and stderr on one pseudo-terminal (80x24), as in a shell."""

    def __init__(self, cmd: list[str], cols: int = 100, rows: int = 40):
        import fcntl
        import struct
        import termios

        self.master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        env = dict(os.environ, TERM="xterm-256color", COLUMNS=str(cols), LINES=str(rows))
        env.pop("NO_COLOR", None)
        env.pop("CI", None)  # rich treats CI as "not interactive"; this is a terminal
        self.proc = subprocess.Popen(cmd, cwd=ROOT, stdin=slave, stdout=slave, stderr=slave, env=env,
                                     start_new_session=True)
        os.close(slave)
        self.out = b""

    def read(self, until: bytes | None = None, timeout_s: float = 60.0) -> str:
        """Read until ``until`` appears (or the command ends, or the time is up)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if until is not None and until in self.out:
                break
            ready, _, _ = select.select([self.master], [], [], 0.2)
            if ready:
                try:
                    self.out += os.read(self.master, 65536)
                except OSError:  # EIO: the command closed the terminal
                    break
            elif self.proc.poll() is not None:
                break
        return self.out.decode(errors="replace")

    def close(self) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.read(timeout_s=10)
            self.proc.wait(timeout=20)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            os.close(self.master)
        return self.proc.returncode
