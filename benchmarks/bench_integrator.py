"""Integrator accuracy per cost: the plant's fixed-step RK4 against solve_ivp at rtol 1e-12.

    .venv/bin/python benchmarks/bench_integrator.py [--hops 8] [--substeps 1 2 4 8]

The closed loop of the nominal config (configs/apex_height.yaml) runs with the plant
integrated per control tick (1 ms) by RK4 at each substep count, and by solve_ivp (DOP853,
rtol 1e-12, atol 1e-14) with the same event handling (frankctl.sim.reference.ReferenceRobot):
the same controller, sensors and planners see each plant. Printed per substep count: the
largest apex-height and take-off-time difference from the reference over the hops, and the
wall time of the fast loop per simulated second (warm, best of 3). The acceptance bound is
|apex - reference| <= 1e-7 m (issue 15); the cheapest count within it is the default
(config sim.substeps; docs/model.md, "Integrator").
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from frankctl.config.load import load_experiment
from frankctl.experiments.loop import NullSink, run_hops
from frankctl.build import make_sim_robot
from frankctl.experiments.simulate import warm_up
from frankctl.sim.reference import ReferenceRobot

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "apex_height.yaml"
BOUND_M = 1e-7


def _cfg(hops, substeps):
    return load_experiment(CONFIG, [f"commands.hops={hops}", f"sim.substeps={substeps}"])[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hops", type=int, default=8)
    ap.add_argument("--substeps", type=int, nargs="+", default=[1, 2, 4, 8])
    a = ap.parse_args()

    rcfg = _cfg(a.hops, 1)
    base = make_sim_robot(rcfg)
    print(f"reference: solve_ivp DOP853 rtol 1e-12 per 1 ms tick, {a.hops} hops ...", flush=True)
    t0 = time.perf_counter()
    ref = run_hops(rcfg, ReferenceRobot(base.p, base.sc, base.sg, base.ground, base.rng, rtol=1e-12, atol=1e-14),
                   NullSink())
    print(f"  {ref.sim_time_s:.2f} s simulated in {time.perf_counter() - t0:.1f} s wall")
    print("| substeps / tick | RK4 step [ms] | max apex-height error [m] | max take-off time error [s] "
          "| wall per simulated s [ms] | within 1e-7 m |")
    print("|---|---|---|---|---|---|")
    for n in a.substeps:
        cfg = _cfg(a.hops, n)
        warm_up(cfg)
        best = float("inf")
        for _ in range(3):
            robot = make_sim_robot(cfg)
            t0 = time.perf_counter()
            r = run_hops(cfg, robot, NullSink())
            best = min(best, time.perf_counter() - t0)
        k = min(len(r.steps), len(ref.steps))
        dh = max(abs(r.steps[i]["h_apex"] - ref.steps[i]["h_apex"]) for i in range(k))
        dt = max(abs(r.steps[i]["t_to"] - ref.steps[i]["t_to"]) for i in range(k))
        print(f"| {n} | {1.0 / n:.3f} | {dh:.2e} | {dt:.2e} | {1e3 * best / r.sim_time_s:.2f} | "
              f"{'yes' if dh <= BOUND_M else 'no'} |", flush=True)


if __name__ == "__main__":
    main()
