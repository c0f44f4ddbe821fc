"""Every command's error message is one line whatever the terminal's width (issue 28: exit 2, one
line naming the key, the value and the rule). rich wraps a printed line at the console's width
unless told not to; cli.common.error_line is the one place that says so. Found when a long
temporary path under two pytest-xdist workers wrapped `emulate --device c`'s message."""
from __future__ import annotations

import re
from pathlib import Path

from typer.testing import CliRunner

from frankctl.cli.main import app

ROOT = Path(__file__).resolve().parents[2]


def test_error_messages_go_through_error_line():
    offenders = []
    for f in sorted((ROOT / "frankctl" / "cli").glob("*.py")):
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if re.search(r'\.print\(f?"\[bold red\]error:', line):
                offenders.append(f"{f.name}:{i}")
    assert not offenders, f"print errors with cli.common.error_line (never wrapped): {offenders}"


def test_a_long_error_stays_on_one_line(tmp_path):
    long_dir = tmp_path / ("d" * 120)
    long_dir.mkdir()
    r = CliRunner().invoke(app, ["emulate", str(ROOT / "configs" / "apex_height.yaml"), "--quiet",
                                 "--stats", str(long_dir / "missing" / "stats.json")])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--stats" in lines[0] and "d" * 120 in lines[0], r.output
