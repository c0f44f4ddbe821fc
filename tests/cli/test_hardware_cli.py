"""`run-hardware` as an operator meets it: bad ports, the arm prompt, the link: section, dry runs."""
from __future__ import annotations

import json
from pathlib import Path

import yaml
from typer.testing import CliRunner

from frankctl.cli.main import app
from tests.cli.conftest import run_on_a_terminal
from tests.conftest import CONFIGS

ROOT = Path(__file__).resolve().parents[2]
APEX = str(CONFIGS / "apex_height.yaml")
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def one_error_line(r, *needles):
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1, r.output
    for n in needles:
        assert n in lines[0], r.output


def test_a_bad_port_fails_before_any_run_directory(tmp_path, monkeypatch):
    out = tmp_path / "run"
    one_error_line(invoke("run-hardware", APEX, "--port", tmp_path / "ttyNOPE", "--yes", "--out", out),
                   "--port", "ttyNOPE", "cannot open it", "No such file or directory")
    assert not out.exists()
    one_error_line(invoke("run-hardware", APEX, "--yes", "--out", out), "no port", "link.port")
    assert not out.exists()
    # nor under results/ when no --out is given, and an existing empty --out stays as it was
    monkeypatch.chdir(tmp_path)
    one_error_line(invoke("run-hardware", APEX, "--port", tmp_path / "ttyNOPE", "--yes"), "ttyNOPE")
    assert not any((tmp_path / "results").glob("*")) if (tmp_path / "results").exists() else True
    (tmp_path / "empty").mkdir()
    one_error_line(invoke("run-hardware", APEX, "--port", tmp_path / "ttyNOPE", "--yes", "--out", tmp_path / "empty"),
                   "ttyNOPE")
    assert (tmp_path / "empty").is_dir() and not any((tmp_path / "empty").iterdir())


def test_link_section_is_the_port_profile_and_options_override_it(tmp_path):
    cfg = tmp_path / "lab.yaml"
    data = yaml.safe_load(Path(APEX).read_text())
    data["robot"] = str(CONFIGS / "frank.yaml")
    data["link"] = {"port": str(tmp_path / "ttyLAB"), "baud": 115200, "timeout_s": 0.5, "device_id": 0x4B4E5246}
    cfg.write_text(yaml.safe_dump(data))
    one_error_line(invoke("run-hardware", cfg, "--yes"), "ttyLAB")
    one_error_line(invoke("run-hardware", cfg, "--yes", "--port", tmp_path / "ttyCLI"), "ttyCLI")
    shown = yaml.safe_load(invoke("config", "show", cfg, "--set", "link.min_firmware=1.2.0").output)
    assert shown["link"] == {"port": str(tmp_path / "ttyLAB"), "baud": 115200, "timeout_s": 0.5,
                             "device_id": "0x4B4E5246", "min_firmware": "1.2.0"}
    r = invoke("run-hardware", cfg, "--yes", "--device-id", "zz")
    assert r.exit_code == 2 and "link.device_id = 'zz'" in r.output
    r = invoke("run-hardware", cfg, "--yes", "--min-firmware", "1.2")
    assert r.exit_code == 2 and "link.min_firmware" in r.output and "MAJOR.MINOR.PATCH" in r.output


def test_the_link_settings_reach_the_run(emulator, tmp_path):
    out = tmp_path / "run"
    r = invoke("run-hardware", APEX, "--port", emulator.url, "--yes", "--set", "commands.hops=1", "--out", out,
               "--device-id", "0x12345678", "--timeout", "1.5", "--no-trace")
    assert r.exit_code == 1, r.output  # aborted: the emulator is another device
    assert json.loads((out / "status.json").read_text())["status"] == "aborted"
    assert "0x12345678" in json.loads((out / "status.json").read_text())["reason"]
    link = yaml.safe_load((out / "config.yaml").read_text())["link"]
    assert link["port"] == emulator.url and link["timeout_s"] == 1.5 and link["device_id"] == "0x12345678"
    assert "armed" in r.output and "lost frames" not in r.output  # never armed: no link-counter noise


def test_eof_at_the_arm_prompt_is_a_clean_abort(emulator, tmp_path):
    out = tmp_path / "run"
    code, text = run_on_a_terminal([APEX, "--port", emulator.url, "--set", "commands.hops=1", "--out", str(out)],
                                    b"\x04")  # Ctrl-D on an empty line: EOF
    assert code == 1, text
    assert "Traceback" not in text and "Abort" not in text
    assert json.loads((out / "status.json").read_text()) == {"status": "aborted", "reason": "not armed: EOF at prompt",
                                                             "hops": 0}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["armed"] is False and summary["end"] == "eof_at_prompt"
    assert "lost frames" not in text and "not armed: EOF at prompt" in text
    assert "armed" not in [e["kind"] for e in emulator.stats()["events"]]


def test_dry_run_against_the_emulator_explains_itself(emulator, tmp_path):
    r = invoke("run-hardware", APEX, "--port", emulator.url, "--yes", "--dry-run", "--set", "commands.hops=1",
               "--out", tmp_path / "run", "--no-trace")
    assert "Traceback" not in r.output
    if json.loads((tmp_path / "run" / "status.json").read_text())["status"] != "completed":
        assert "--dry-run sends zero current, so nothing holds the robot up" in r.output.replace("\n", " "), r.output


def test_yes_at_the_arm_prompt_arms(emulator, tmp_path):
    out = tmp_path / "run"
    code, text = run_on_a_terminal([APEX, "--port", emulator.url, "--set", "commands.hops=1", "--out", str(out),
                                     "--no-trace"], b"y\n")
    assert "Traceback" not in text
    assert json.loads((out / "summary.json").read_text())["armed"] is True, text
    assert "armed" in [e["kind"] for e in emulator.stats()["events"]]
