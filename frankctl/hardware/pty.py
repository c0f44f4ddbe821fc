"""The pseudo-terminal the emulator serves the link on (``frankctl emulate``, the tests): the
plumbing, apart from the link's session (frankctl.hardware.link)."""
from __future__ import annotations

import os
import tty


def open_raw_pty() -> tuple[int, int, str]:
    """A pseudo-terminal for the emulator: ``(master_fd, slave_fd, slave_path)``.

    The slave is put in raw mode at once: until the host opens it, a cooked line discipline
    would echo the device's frames back to it and rewrite 0x0D bytes. Keep ``slave_fd`` open
    for the emulator's lifetime (reads on the master fail with EIO while no slave is open).
    """
    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)
