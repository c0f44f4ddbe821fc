"""Sweep throughput on the robustness sweep: hops per second per core, batched and one point per
task, on 1 and 2 local Dask workers, and the scaling ratio, in one run.

    .venv/bin/python benchmarks/bench_sweep.py [--sweep configs/sweep_robustness.yaml]
                                               [--points 240] [--workers 1 2] [--no-single]

Each worker count gets a fresh LocalCluster; cluster start and numba warm-up are outside the
timing (run_sweep warms every worker before the first point), so the figures are steady-state
throughput of the sweep machinery plus simulation. "one point per task" (batch=1) is how
sweeps were submitted before issue 15; the in-process loop over the same points is the no-Dask
baseline. Hops per second per core = simulated hops (points x the sweep's hops) / wall / workers.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", type=Path, default=ROOT / "configs" / "sweep_robustness.yaml")
    ap.add_argument("--points", type=int, default=0, help="first N points only (0: all)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--no-single", action="store_true", help="skip the one-point-per-task runs")
    args = ap.parse_args()

    from frankctl.experiments.simulate import run_simulation, warm_up
    from frankctl.sweep.run import batch_size, dask_client, run_sweep
    from frankctl.sweep.spec import load_sweep

    plan = load_sweep(args.sweep)
    if args.points:
        plan.points[:] = plan.points[:args.points]
        plan.configs[:] = plan.configs[:args.points]
    hops = sum(cfg.n_hops for cfg in plan.configs)
    print(f"{args.sweep.name}: {len(plan.points)} points, {hops} hops", flush=True)
    warm_up(plan.configs[0])  # compiles once here; workers then load numba's cache
    t0 = time.perf_counter()
    n_run = min(len(plan.configs), 60)
    for cfg in plan.configs[:n_run]:
        run_simulation(cfg, write=False, keep_trace=False)  # as run_point: no trace kept
    w = time.perf_counter() - t0
    per_core = sum(c.n_hops for c in plan.configs[:n_run]) / w
    print(f"  in-process, no Dask ({n_run} points): {per_core:7.0f} hops/s on one core", flush=True)

    rates: dict[tuple[int, int], float] = {}
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        for n in args.workers:
            t_start = time.perf_counter()
            with dask_client(workers=n) as client:
                started = time.perf_counter() - t_start
                for nb in ([1] if not args.no_single else []) + [batch_size(len(plan.points), n)]:
                    res = run_sweep(plan, tmp / f"w{n}b{nb}", client=client, batch=nb)
                    assert res.complete and len(res.ran) == len(plan.points)
                    rates[n, nb] = hops / res.wall_s
                    print(f"  {n} worker{'s' if n > 1 else ' '}, {nb:2d} point{'s' if nb > 1 else ' '}/task: "
                          f"{hops / res.wall_s:7.0f} hops/s = {hops / res.wall_s / n:6.0f} hops/s per core "
                          f"({res.wall_s:.2f} s; cluster start {started:.1f} s and warm-up not timed)", flush=True)
    for nb in sorted({k[1] for k in rates}):
        r = {n: v for (n, b), v in rates.items() if b == nb}
        if 1 in r:
            for n in sorted(r):
                if n > 1:
                    print(f"  scaling {n}/1 workers at {nb} point(s)/task: {r[n] / r[1]:.2f}x "
                          f"(efficiency {r[n] / r[1] / n:.0%})")


if __name__ == "__main__":  # spawned Dask workers import this file; they must not run it
    main()
