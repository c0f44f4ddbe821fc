"""Simulation speed: the compiled loop against two slower ways to run the same closed loop.

    python benchmarks/bench_simulate.py [--hops 100] [--ref-hops 10] [--repeat 3]

Prints wall time and real-time factor (simulated seconds per wall second) of 100 hops of the
nominal config (configs/apex_height.yaml) without trace output, the planner's share of it, the
cost of writing trace.csv/steps.csv measured separately, and per simulated second the ratio
against
- the *Python tick loop*: frankctl.sim.reference.ReferenceRobot's loop (sensors, controller and
  hop loop called from Python once per 1 ms tick) with each tick integrated by the same compiled
  RK4 the fast loop uses: what compiling the loop itself buys;
- the *solve_ivp reference*: the same Python tick loop with each tick integrated by scipy's
  solve_ivp (DOP853): what the fixed-step compiled integrator buys on top.
Every side is timed warm (one untimed run first, so numba compilation and scipy's first-call
costs are outside) and best of --repeat. The slow sides run fewer hops (--ref-hops).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from frankctl.config import load_experiment
from frankctl.experiments.loop import NullSink, run_hops
from frankctl.experiments.simulate import RunDirSink, make_sim_robot, warm_up
from frankctl.runs import RunDir
from frankctl.sim import plant as pl
from frankctl.sim.reference import ReferenceRobot

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "apex_height.yaml"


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hops", type=int, default=100)
    ap.add_argument("--ref-hops", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ref-rtol", type=float, default=1e-8)
    a = ap.parse_args()

    cfg = _cfg(a.hops)
    warm_up(cfg)
    best, res = float("inf"), None
    for _ in range(a.repeat):
        robot = make_sim_robot(cfg)
        t0 = time.perf_counter()
        r = run_hops(cfg, robot, NullSink())
        w = time.perf_counter() - t0
        if w < best:
            best, res = w, r
    plan_s = sum(s["plan_ms"] + s["replan_ms"] for s in res.steps) / 1e3
    print(f"fast loop: {len(res.steps)} hops, {res.sim_time_s:.2f} s simulated in {best:.3f} s wall "
          f"(best of {a.repeat}) -> real-time factor {res.sim_time_s / best:.0f}x")
    print(f"  of which planning {plan_s:.3f} s ({100 * plan_s / best:.0f} %); "
          f"without planning {res.sim_time_s / (best - plan_s):.0f}x real time")

    with tempfile.TemporaryDirectory() as tmp:
        run = RunDir.create(Path(tmp) / "run", Path(tmp), "bench", cfg.seed)
        sink = RunDirSink(run, cfg, trace=True)
        t0 = time.perf_counter()
        r2 = run_hops(cfg, make_sim_robot(cfg), sink)
        w2 = time.perf_counter() - t0
        run.close()
        size = (run.path / "trace.csv").stat().st_size / 1e6
    print(f"with trace.csv + steps.csv written: {w2:.3f} s wall ({res.sim_time_s / w2:.0f}x real time); "
          f"writing costs {w2 - best:.3f} s for {size:.1f} MB")

    rcfg = _cfg(a.ref_hops)

    def slow(cls, **kw):
        def make():
            base = make_sim_robot(rcfg)
            return cls(base.p, base.sc, base.sg, base.ground, base.rng, **kw)
        return make

    fast_per_s = best / res.sim_time_s
    wp, rp = _best(rcfg, slow(PythonLoopRobot), a.repeat)
    print(f"Python tick loop, compiled RK4 per tick: {len(rp.steps)} hops, {rp.sim_time_s:.2f} s simulated "
          f"in {wp:.3f} s wall (best of {a.repeat}) -> {rp.sim_time_s / wp:.1f}x real time; "
          f"the compiled loop is {wp / rp.sim_time_s / fast_per_s:.1f}x faster")
    wr, rr = _best(rcfg, slow(ReferenceRobot, rtol=a.ref_rtol, atol=a.ref_rtol * 1e-2), a.repeat)
    print(f"Python tick loop, solve_ivp per tick (DOP853, rtol {a.ref_rtol:g}): {len(rr.steps)} hops, "
          f"{rr.sim_time_s:.2f} s simulated in {wr:.2f} s wall (best of {a.repeat}) -> "
          f"{rr.sim_time_s / wr:.1f}x real time; the compiled loop is {wr / rr.sim_time_s / fast_per_s:.0f}x faster, "
          f"the Python loop with compiled RK4 {wr / rr.sim_time_s / (wp / rp.sim_time_s):.1f}x")
    n = min(len(rr.steps), len(res.steps))
    dh = max(abs(rr.steps[i]["h_apex"] - res.steps[i]["h_apex"]) for i in range(n))
    dp = max(abs(rp.steps[i]["h_apex"] - res.steps[i]["h_apex"]) for i in range(min(n, len(rp.steps))))
    print(f"max apex-height difference over the first {n} hops: solve_ivp {dh:.2e} m, Python loop {dp:.2e} m")


if __name__ == "__main__":
    main()
