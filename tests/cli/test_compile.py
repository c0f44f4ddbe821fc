"""`frankctl compile` and a cold run's compile progress (issue 26: minutes of compiling in silence).

The counter listens to numba's own compile event, so these tests compile small functions of
their own (cache off, fresh each test) rather than the simulator: what they check is that a
compile is seen, named and counted, and that a cache hit is not counted as one.
"""
import numpy as np
from numba import njit
from typer.testing import CliRunner

from frankctl.cli.main import app
from frankctl.experiments import compile as comp


def _fresh():
    # a new dispatcher each call, so each test compiles it again
    @njit(cache=False)
    def twice(x):
        return 2.0 * x

    return twice


def test_the_counter_counts_and_names_what_numba_compiles():
    f = _fresh()
    seen = []
    with comp.CompileCounter(lambda name, done, elapsed: seen.append((name, done))) as c:
        f(1.0)
        f(2.0)              # same signature: no compile
        f(np.arange(3.0))   # a second specialisation: a second compile
    assert c.done == 2
    # numba's own helper for the array result compiles too, and is not counted
    assert len(seen) == 2 and all(n.endswith("test_compile._fresh.<locals>.twice") for n, _ in seen), seen
    assert [d for _, d in seen] == [0, 1]  # n done before each one starts
    g = _fresh()
    g(1.0)  # after the block: no longer listened to
    assert c.done == 2


def test_a_run_that_compiles_says_what_and_how_many():
    lines = []
    with comp.compile_status(lines.append, every_s=0.0):
        _fresh()(1.0)
    assert any("compiling" in s and "twice" in s for s in lines), lines
    assert lines[-1].startswith("  compiled 1 function in ") and "frankctl compile" in lines[-1]
    quiet = []
    f = _fresh()
    f(1.0)
    with comp.compile_status(quiet.append):
        f(1.0)  # nothing compiles: nothing said
    assert quiet == []


def test_compile_command_reports_each_stage(monkeypatch):
    calls = []

    def fake_stage(stage, on_function=None):
        calls.append(stage.config)
        if on_function:
            on_function("control.reference.ref_eval", 0, 0.0)
        return comp.StageResult(stage, 3 if stage is comp.STAGES[0] else 0, 1.0, 1.0)

    monkeypatch.setattr(comp, "run_stage", fake_stage)
    r = CliRunner().invoke(app, ["compile", "--every", "0"])
    assert r.exit_code == 0, r.output
    n = len(comp.STAGES)
    assert calls == [s.config for s in comp.STAGES]
    assert f"[1/{n}] apex height (apex_height.yaml): 3 functions compiled" in r.output
    assert f"[{n}/{n}] " in r.output and "loaded from the cache" in r.output
    assert "compiling control.reference.ref_eval" in r.output
    assert r.output.strip().splitlines()[-1].startswith("compile done: 3 functions compiled")


def test_every_stage_config_exists_and_loads():
    from frankctl.config.load import load_experiment

    kinds = set()
    for st in comp.STAGES:
        cfg, _ = load_experiment(comp.CONFIGS / st.config, [])
        kinds.add(cfg.kind)
    assert kinds == {"apex_height", "step_length"}
