"""A run on a full disk still says how it ended (issue 28 item 3): status.json keeps a reserve
that an in-place rewrite can use when the atomic write has no room for its new file."""
from __future__ import annotations

import errno
import json
import os
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from frankctl.runs import rundir as runs
from frankctl.cli.main import app
from tests.cli.conftest import emulator  # noqa: F401 - the in-process lockstep emulator fixture

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def test_status_is_rewritten_in_place_when_no_new_file_fits(tmp_path, monkeypatch):
    run = runs.RunWriter.create(tmp_path / "r", None, "x", 0)
    run.write_status("running", "", 0)
    assert (run.path / "status.json").stat().st_size == runs.STATUS_RESERVE
    real = runs.open_new

    def full(path, text=False):
        if Path(path).name == "status.json.tmp":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, text)

    monkeypatch.setattr(runs, "open_new", full)
    run.write_status("error", "writing trace.csv failed: [Errno 28] No space left on device " + "x" * 9000, 7)
    st = json.loads((run.path / "status.json").read_text())
    assert st["status"] == "error" and st["hops"] == 7 and st["reason"].startswith("writing trace.csv failed")
    assert st["reason"].endswith("...")  # cut to the reserve, never grown past it
    assert (run.path / "status.json").stat().st_size == runs.STATUS_RESERVE
    assert not (run.path / "status.json.tmp").exists()
    # any other error is not hidden
    monkeypatch.setattr(runs, "open_new", lambda p, text=False: (_ for _ in ()).throw(OSError(errno.EIO, "I/O")))
    with pytest.raises(OSError, match="I/O"):
        run.write_status("completed", "", 7)


@pytest.mark.skipif(os.geteuid() != 0, reason="a small tmpfs needs root")
def test_simulate_on_a_full_disk_ends_error_in_one_line(tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mount failed")
    try:
        r = CliRunner().invoke(app, ["simulate", str(CONFIGS / "apex_height.yaml"), "--out", str(mnt / "run"), "-q",
                                     "--set", "commands.hops=30"])
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.exit_code == 2 and len(lines) == 1 and "No space left" in lines[0], r.output
        assert "Traceback" not in r.output
        st = json.loads((mnt / "run" / "status.json").read_text())
        assert st["status"] == "error" and "No space left" in st["reason"], st
        assert not (mnt / "run" / "status.json.tmp").exists()
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)  # -l: even with a file left open


@pytest.fixture
def small_disk(tmp_path):
    """A 200 kB tmpfs (root), or None where none can be mounted."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)],
                                           capture_output=True).returncode:
        yield None
        return
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)  # -l: even with a file left open


def test_run_hardware_on_a_full_disk_ends_error_in_one_line(emulator, small_disk, tmp_path, monkeypatch):  # noqa: F811
    """Issue 28: run-hardware on a full disk left status.json "running" and no word of why. Now
    the device is disarmed first, status.json (its reserve) says error and which file, and the
    command one line, exit 2, as simulate. Without root the log files fail as a full disk would."""
    if small_disk is None:
        from frankctl.experiments import hardware as H

        room = {"bytes": 150_000}  # for the raw link logs, shared as on one disk

        class FillsUp:
            def __init__(self, fh):
                self.fh = fh

            def write(self, text):
                room["bytes"] -= len(text)
                if room["bytes"] < 0:
                    raise OSError(errno.ENOSPC, "No space left on device")  # no file name, as write() says it
                return self.fh.write(text)

            def __getattr__(self, name):  # flush, close, closed
                return getattr(self.fh, name)

        real_open = H.open_new
        monkeypatch.setattr(H, "open_new", lambda path, text=False: FillsUp(real_open(path, text)))
    out = (small_disk or tmp_path) / "run"
    r = CliRunner().invoke(app, ["run-hardware", str(CONFIGS / "apex_height.yaml"), "--port", emulator.url, "--yes",
                                 "--out", str(out), "--set", "commands.hops=30"])
    # progress lines aside (connected to ..., hop N: apex ...: how far it got before the disk
    # filled depends on when the buffered logs are written), one error line
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith("connected to FRANK")
             and not (ln.startswith("hop ") and ": apex " in ln)]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert "No space left" in lines[0] and str(out) in lines[0], lines  # names the file that failed
    assert "Traceback" not in r.output
    st = json.loads((out / "status.json").read_text())
    assert st["status"] == "error" and "No space left" in st["reason"] and str(out) in st["reason"], st
    assert not (out / "status.json.tmp").exists()
    kinds = [e["kind"] for e in emulator.stats()["events"]]
    assert "armed" in kinds and kinds[-1] == "disarmed", kinds  # zero current and DISARM went out first
