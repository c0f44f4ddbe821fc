"""Simulation speed: this tree's loop beside the previous code path and two slower references.

    .venv/bin/python benchmarks/bench_simulate.py [--hops 100] [--ref-hops 10] [--repeat 3]
                                                 [--rounds 2] [--baseline 6be09a3]

100 hops of the nominal config (configs/apex_height.yaml). Printed: wall time and real-time
factor (simulated seconds per wall second) without output, with trace.csv + steps.csv, with
trace.arrows + steps.csv (--trace-format arrow), and the whole run as ``frankctl simulate``
makes it (run_simulation with write=True: run directory, git metadata, config, summary and
status files besides the trace), each warm (numba compiled or loaded from its cache first)
and best of --repeat, for

- this tree and the *previous code path*: frankctl at --baseline (default: the commit the
  speed work of issue 15 started from), run from its own ``git archive`` in a fresh
  interpreter; the two alternate --rounds times, so a busy machine slows both alike;
- the *Python tick loop* (frankctl.sim.reference.ReferenceRobot's loop with each tick
  integrated by the same compiled RK4): what compiling the loop buys;
- the *solve_ivp reference*: the same Python tick loop with each tick integrated by scipy's
  solve_ivp (DOP853): what the fixed-step compiled integrator buys on top.
The slow references run fewer hops (--ref-hops). The times with output include closing the run's
files (a writer thread finishes there). Last, the trace.csv writer alone on this run's trace:
Python's %-formatting against frankctl/gformat.py, in ns per number and MB/s.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _baseline  # noqa: E402

from frankctl.config.load import load_experiment  # noqa: E402
from frankctl.experiments.loop import NullSink, run_hops  # noqa: E402
from frankctl.build import make_sim_robot  # noqa: E402
from frankctl.sim import plant as pl  # noqa: E402
from frankctl.sim.reference import ReferenceRobot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "apex_height.yaml"

# Runs in either tree (only APIs the baseline has, plus trace_format where it exists).
TIMING = r'''
import inspect, json, math, shutil, tempfile, time
from pathlib import Path
from frankctl.config.load import load_experiment
from frankctl.experiments.loop import NullSink, run_hops
from frankctl.experiments.simulate import RunDirSink, warm_up
from frankctl.runs.rundir import RunWriter
try:
    from frankctl.build import make_sim_robot
except ImportError:  # a baseline from before frankctl/build.py
    from frankctl.experiments.simulate import make_sim_robot
cfg, _ = load_experiment("configs/apex_height.yaml", ["commands.hops=%(hops)d"])
warm_up(cfg)
arrow = "trace_format" in inspect.signature(RunDirSink).parameters
out = {}
for fmt in ("none", "csv", "arrow"):
    if fmt == "arrow" and not arrow:
        continue
    best, size, plan = math.inf, 0.0, 0.0
    for _ in range(%(repeat)d):
        tmp = tempfile.mkdtemp()
        run = None
        sink = NullSink()
        if fmt != "none":
            run = RunWriter.create(Path(tmp) / "run", Path(tmp), "bench", cfg.seed)
            sink = RunDirSink(run, cfg, True, fmt) if fmt == "arrow" else RunDirSink(run, cfg, True)
        t0 = time.perf_counter()
        r = run_hops(cfg, make_sim_robot(cfg), sink)
        if run is not None:
            run.close()  # inside the timing: a writer thread finishes its rows here
        w = time.perf_counter() - t0
        if run is not None:
            name = "trace.arrows" if fmt == "arrow" else "trace.csv"
            size = (run.path / name).stat().st_size / 1e6
        shutil.rmtree(tmp)
        if w < best:
            best = w
            plan = sum(s["plan_ms"] + s["replan_ms"] for s in r.steps) / 1e3
    out[fmt] = dict(wall=best, sim=r.sim_time_s, hops=len(r.steps), mb=size, plan=plan)
# What `frankctl simulate` pays beyond the loop and its files: the run directory, git metadata,
# config, overrides, summary and status writes: the whole run_simulation, write=True.
try:
    from frankctl.experiments.simulate import run_simulation
except ImportError:
    run_simulation = None
if run_simulation is not None and "out" in inspect.signature(run_simulation).parameters:
    best = math.inf
    for _ in range(%(repeat)d):
        tmp = tempfile.mkdtemp()
        t0 = time.perf_counter()
        rr = run_simulation(cfg, out=Path(tmp) / "run", write=True, trace=True)
        w = time.perf_counter() - t0
        size = (Path(tmp) / "run" / "trace.csv").stat().st_size / 1e6
        shutil.rmtree(tmp)
        best = min(best, w)
    out["whole"] = dict(wall=best, sim=rr.summary["sim_time_s"], hops=len(rr.steps), mb=size, plan=0.0)
print(json.dumps(out))
'''


def _cfg(hops: int):
    cfg, _ = load_experiment(CONFIG, [f"commands.hops={hops}"])
    return cfg


class PythonLoopRobot(ReferenceRobot):
    """ReferenceRobot's Python tick loop, each tick integrated by the compiled RK4 tick."""

    def _integrate_tick(self, u_leg: float, u_hip: float) -> bool:
        return pl.integrate_tick(self.ps, u_leg, u_hip, self.sg, self.p, self.hs) == 1


def _best(cfg, make, repeat: int):
    """Warm-up run, then the best of ``repeat`` timed runs: (wall [s], result)."""
    run_hops(cfg, make(), NullSink())
    best, res = float("inf"), None
    for _ in range(repeat):
        robot = make()
        t0 = time.perf_counter()
        r = run_hops(cfg, robot, NullSink())
        w = time.perf_counter() - t0
        if w < best:
            best, res = w, r
    return best, res


def _merge(best: dict | None, new: dict) -> dict:
    if best is None:
        return new
    return {k: (new[k] if new[k]["wall"] < best[k]["wall"] else best[k]) for k in new}


def writer_only(hops: int, repeat: int) -> None:
    """trace.csv's formatting alone, on this run's trace: Python's ``%`` per block (what
    CsvStream.write_array did before frankctl/gformat.py) against the compiled formatter."""
    import tempfile

    from frankctl import gformat
    from frankctl.experiments.loop import MemorySink
    from frankctl.runs.writers import BackgroundCsvStream
    from frankctl.sim.plant import TRACE_COLUMNS

    mem = MemorySink()
    run_hops(_cfg(hops), make_sim_robot(_cfg(hops)), mem)
    rows = mem.trace_array
    gformat.warm()
    line = ",".join(["%.9g"] * rows.shape[1]) + "\n"

    def best(f):
        out = float("inf")
        for _ in range(repeat):
            t0 = time.perf_counter()
            f()
            out = min(out, time.perf_counter() - t0)
        return out

    handover = [float("inf")]

    def background():
        with tempfile.TemporaryDirectory() as d:
            s = BackgroundCsvStream(Path(d) / "trace.csv", TRACE_COLUMNS)
            t0 = time.perf_counter()
            for c in mem.rows:
                s.write_array(c)
            handover[0] = min(handover[0], time.perf_counter() - t0)
            s.close()

    fmt = gformat.BlockFormatter(9)
    mb = len(fmt.format(rows)) / 1e6
    t_py = best(lambda: (line * len(rows)) % tuple(rows.ravel().tolist()))
    t_c = best(lambda: [fmt.format(c) for c in mem.rows])
    t_bg = best(background)
    n = rows.size
    print(f"trace.csv writer alone ({len(rows)} rows x {rows.shape[1]} columns, {mb:.1f} MB, best of {repeat}): "
          f"Python %-formatting {t_py * 1e3:.0f} ms ({t_py / n * 1e9:.0f} ns/number, {mb / t_py:.0f} MB/s); "
          f"frankctl/gformat.py {t_c * 1e3:.1f} ms ({t_c / n * 1e9:.1f} ns/number, {mb / t_c:.0f} MB/s, "
          f"{t_py / t_c:.0f}x); the writer thread, {len(mem.rows)} blocks handed over by the caller in "
          f"{handover[0] * 1e3:.1f} ms, all formatted and written {t_bg * 1e3:.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hops", type=int, default=100)
    ap.add_argument("--ref-hops", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--ref-rtol", type=float, default=1e-8)
    ap.add_argument("--baseline", default=_baseline.BEFORE, help="git revision of the previous code path")
    a = ap.parse_args()

    code = TIMING % dict(hops=a.hops, repeat=a.repeat)
    print(f"previous code path: frankctl at {a.baseline} (git archive; first use compiles its numba cache)",
          flush=True)
    old_tree = _baseline.export(a.baseline)
    new, old = None, None
    for i in range(a.rounds):
        print(f"  round {i + 1}/{a.rounds}: previous, then this tree ...", flush=True)
        old = _merge(old, _baseline.run(old_tree, code))
        new = _merge(new, _baseline.run(ROOT, code))
    sim = new["none"]["sim"]
    print(f"{new['none']['hops']} hops, {sim:.2f} s simulated; wall best of {a.repeat} x {a.rounds} rounds:")
    print("| output | previous code path | this tree | speed-up |")
    print("|---|---|---|---|")
    labels = {"none": "none", "csv": "trace.csv + steps.csv", "arrow": "trace.arrows + steps.csv",
              "whole": "the whole run_simulation (write=True, trace.csv): what `frankctl simulate` pays"}
    for k in ("none", "csv", "arrow", "whole"):
        if k not in new:
            continue
        n = new[k]
        o = old.get(k)
        left = f"{o['wall']:.3f} s ({sim / o['wall']:.0f}x real time)" if o else "(no such format)"
        ratio = f"{o['wall'] / n['wall']:.2f}x" if o else ""
        size = f", {n['mb']:.1f} MB" if k != "none" else ""
        print(f"| {labels[k]}{size} | {left} | {n['wall']:.3f} s ({sim / n['wall']:.0f}x real time) | {ratio} |")
    n = new["none"]
    print(f"  this tree without output: planning {n['plan']:.3f} s ({100 * n['plan'] / n['wall']:.0f} %); "
          f"the rest {sim / (n['wall'] - n['plan']):.0f}x real time")
    fast_per_s = n["wall"] / sim
    writer_only(a.hops, a.repeat)

    rcfg = _cfg(a.ref_hops)

    def slow(cls, **kw):
        def make():
            base = make_sim_robot(rcfg)
            return cls(base.p, base.sc, base.sg, base.ground, base.rng, **kw)
        return make

    res = run_hops(rcfg, make_sim_robot(rcfg), NullSink())
    wp, rp = _best(rcfg, slow(PythonLoopRobot), a.repeat)
    print(f"Python tick loop, compiled RK4 per tick: {len(rp.steps)} hops, {rp.sim_time_s:.2f} s simulated "
          f"in {wp:.3f} s wall -> {rp.sim_time_s / wp:.1f}x real time; this tree's loop is "
          f"{wp / rp.sim_time_s / fast_per_s:.1f}x faster")
    wr, rr = _best(rcfg, slow(ReferenceRobot, rtol=a.ref_rtol, atol=a.ref_rtol * 1e-2), a.repeat)
    print(f"Python tick loop, solve_ivp per tick (DOP853, rtol {a.ref_rtol:g}): {len(rr.steps)} hops, "
          f"{rr.sim_time_s:.2f} s simulated in {wr:.2f} s wall -> {rr.sim_time_s / wr:.1f}x real time; "
          f"this tree's loop is {wr / rr.sim_time_s / fast_per_s:.0f}x faster")
    k = min(len(rr.steps), len(res.steps))
    dh = max(abs(rr.steps[i]["h_apex"] - res.steps[i]["h_apex"]) for i in range(k))
    print(f"max apex-height difference over the first {k} hops, solve_ivp against this tree: {dh:.2e} m")


if __name__ == "__main__":
    main()
