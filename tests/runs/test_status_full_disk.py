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
        subprocess.run(["umount", str(mnt)], capture_output=True)
