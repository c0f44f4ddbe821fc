"""Issue 26 item 1: `frankctl --version` and `--help` answer at once, because importing the CLI
imports no command's heavy dependencies (numba's compiler, matplotlib, scipy, pydantic, numpy):
the command modules import them inside the commands; `config keys|show` need pydantic, not numpy. Checked by module, not by the clock."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numba", "matplotlib", "scipy", "sympy", "numpy", "pydantic", "frankctl.config", "frankctl.report")

_PROBE = """
import json, sys
args = sys.argv[1:]
from frankctl.cli.main import app
if args:
    try:
        app(args)
    except SystemExit:
        pass
print(json.dumps([m for m in {heavy!r} if m in sys.modules]), file=sys.stderr)
"""


@pytest.mark.parametrize("args", [[], ["--version"], ["--help"], ["simulate", "--help"], ["run-hardware", "--help"]])
def test_the_cli_answers_without_importing_heavy_modules(args):
    # a command's own --help has typer build its options, and typer looks at pydantic for that
    heavy = HEAVY if len(args) < 2 else tuple(m for m in HEAVY if m != "pydantic")
    p = subprocess.run([sys.executable, "-c", _PROBE.format(heavy=heavy), *args], capture_output=True, text=True,
                       timeout=120)
    loaded = json.loads(p.stderr.strip().splitlines()[-1])
    assert loaded == [], f"{' '.join(args) or 'import frankctl.cli.main'} imported {loaded}"
    if args == ["--version"]:
        assert p.stdout.startswith("frankctl ")


@pytest.mark.parametrize("args, shown", [(["config", "keys", "poles"], "controller.poles"),
                                          (["config", "show", "configs/apex_height.yaml"], "controller:")])
def test_config_commands_need_the_schema_but_not_numpy_or_the_simulator(args, shown):
    p = subprocess.run([sys.executable, "-c", _PROBE.format(heavy=("numba", "matplotlib", "scipy", "sympy", "numpy")),
                        *args], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert shown in p.stdout, p.stderr
    assert json.loads(p.stderr.strip().splitlines()[-1]) == []
