"""Simulation speed: the compiled loop against a plain solve_ivp implementation, same process.

    python benchmarks/bench_simulate.py [--hops 100] [--ref-hops 10] [--repeat 3]

Prints wall time and real-time factor (simulated seconds per wall second) of 100 hops of the
nominal config (configs/apex_height.yaml) without trace output, the planner's share of it, the
cost of writing trace.csv/steps.csv measured separately, and the ratio against
frankctl.sim.reference.ReferenceRobot (the same plant, sensors, controller and hop loop, each
control period integrated by scipy's solve_ivp, DOP853), compared per simulated second. The
reference runs fewer hops (--ref-hops) because it is slow; both run at the rtol stated.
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
from frankctl.sim.reference import ReferenceRobot

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "apex_height.yaml"


def _cfg(hops: int):
    cfg, _ = load_experiment(CONFIG, [f"commands.hops={hops}"])
    return cfg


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
    base = make_sim_robot(rcfg)
    ref_robot = ReferenceRobot(base.p, base.sc, base.sg, base.ground, base.rng, rtol=a.ref_rtol,
                               atol=a.ref_rtol * 1e-2)
    t0 = time.perf_counter()
    rr = run_hops(rcfg, ref_robot, NullSink())
    wr = time.perf_counter() - t0
    fast_per_s = best / res.sim_time_s
    ref_per_s = wr / rr.sim_time_s
    print(f"solve_ivp reference (DOP853, rtol {a.ref_rtol:g}): {len(rr.steps)} hops, {rr.sim_time_s:.2f} s "
          f"simulated in {wr:.2f} s wall -> {rr.sim_time_s / wr:.1f}x real time")
    print(f"speed-up of the fast loop over solve_ivp: {ref_per_s / fast_per_s:.0f}x (per simulated second)")
    n = min(len(rr.steps), len(res.steps))
    dh = max(abs(rr.steps[i]["h_apex"] - res.steps[i]["h_apex"]) for i in range(n))
    print(f"max apex-height difference over the first {n} hops: {dh:.2e} m")


if __name__ == "__main__":
    main()
