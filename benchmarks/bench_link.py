"""Loop latency of run-hardware against the real-time emulator, at 1 kHz for 30 s or more.

    .venv/bin/python benchmarks/bench_link.py                 # default scheduling, then SCHED_FIFO
    .venv/bin/python benchmarks/bench_link.py --mode fifo --seconds 60
    .venv/bin/python benchmarks/bench_link.py --load          # idle vs `stress-ng --cpu 2`, horizon on

``--load`` (issue 12): two 30 s runs of configs/apex_height.yaml over a pty with the protocol's
own 5 ms watchdog and the default command horizon, host at default scheduling: one on the
machine as it is, one while ``stress-ng --cpu 2`` (started here, bounded by its own --timeout,
stopped by its pid afterwards) keeps both CPUs busy. The emulator stands in for FRANK's
firmware, which has a microcontroller to itself, so it runs at SCHED_FIFO on its own CPU; the
host, what the issue is about, gets no help. Prints watchdog trips, missed deadlines, ticks
played from the horizon, latency and apex error, idle against loaded. ``--baseline`` adds a
loaded run with ``--horizon 0`` (protocol 1.0 behaviour) for comparison.
    .venv/bin/python benchmarks/bench_link.py --mode default --transport pty --live both   # --live's cost

The emulator runs in its own process (as FRANK's firmware runs on its own board), ticking on wall
time behind a pseudo-terminal; this process is the host. For each mode it prints the
telemetry-to-command latency on the host (frame decoded -> COMMAND written), the share of
device ticks that ran on an old command (missed deadlines, judged by the cmd_seq the device
echoes), skipped telemetry, and the machine's load average, which on a shared 2-core machine
decides the tail more than the code does.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from frankctl.config.load import load_experiment  # noqa: E402
from frankctl.experiments.hardware import HardwareOptions, run_hardware, warm_host  # noqa: E402
from frankctl.hardware.safety import SafetyLimits  # noqa: E402

CONFIG = ROOT / "configs" / "apex_height.yaml"
HOP_S = 0.455  # one hop of configs/apex_height.yaml in simulated (= wall) time


def start_emulator(rt_priority: int, pin: int | None, stats: Path, watchdog_ms: int,
                   tcp: bool = False, extra: list[str] | None = None) -> tuple[subprocess.Popen, str]:
    def pre():
        if pin is not None:
            os.sched_setaffinity(0, {pin})

    args = [sys.executable, "-m", "frankctl.cli.hardware_cmd", "emulate", str(CONFIG), "--quiet",
            "--stats", str(stats), "--watchdog-ms", str(watchdog_ms)]
    if rt_priority:
        args += ["--rt-priority", str(rt_priority)]
    if tcp:
        args += ["--tcp", "0"]
    args += extra or []
    p = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=pre)
    url = p.stdout.readline().strip()
    if not url:
        raise SystemExit(f"emulator did not start: {p.stderr.read()}")
    return p, url


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()


def bench(mode: str, seconds: float, pin: bool, watchdog_ms: int, max_missed: int, tcp: bool = False,
          live: bool = False) -> dict:
    hops = max(1, math.ceil(seconds / HOP_S))
    cfg, _ = load_experiment(CONFIG, [f"commands.hops={hops}"])
    warm_host(cfg)
    prio = 50 if mode == "fifo" else 0
    tmp = Path(tempfile.mkdtemp(prefix="bench_link_"))
    em, url = start_emulator(prio, 1 if pin else None, tmp / "emulator.json", watchdog_ms, tcp)
    old_aff = os.sched_getaffinity(0)
    if pin:
        os.sched_setaffinity(0, {0})
    load0 = os.getloadavg()
    hooks, view = {}, None
    if live:
        # run-hardware --live's dashboard, drawn as on a 100-column terminal into /dev/null: the
        # sampling and rendering work is the same, the screen is not part of the measurement
        from frankctl.cli.live import LiveView, hardware_snapshot

        holder: dict = {}
        view = LiveView("bench", hardware_snapshot(holder), to_devnull=True)

        def on_start(robot) -> None:
            holder["robot"] = robot
            view.__enter__()

        hooks = {"on_start": on_start, "on_hop": view.on_hop}
    try:
        res = run_hardware(cfg, cfg.link.with_port(url), HardwareOptions(
            assume_yes=True, out=tmp / "run", rt_priority=prio + 10 if prio else 0,
            limits=SafetyLimits.from_params(cfg.robot, max_missed_deadlines=max_missed), **hooks))
    finally:
        if view is not None:
            view.__exit__(None, None, None)
        load1 = os.getloadavg()
        os.sched_setaffinity(0, old_aff)
        stop(em)
    em_stats = json.loads((tmp / "emulator.json").read_text()) if (tmp / "emulator.json").exists() else {}
    cmds = np.genfromtxt(tmp / "run" / "commands.csv", delimiter=",", names=True, dtype=None, encoding=None)
    lat = np.array([c["latency_ms"] for c in cmds if c["kind"] == "control"], dtype=float)
    tel = np.genfromtxt(tmp / "run" / "telemetry.csv", delimiter=",", names=True)
    tel = tel[np.argmax(tel["used"] == 1):]  # from the run's first sample: before it nobody was reading
    # Both processes read CLOCK_MONOTONIC; the telemetry stamp is the device's nominal tick time,
    # so rx - stamp is delivery delay plus a constant: take the fastest frame as zero.
    d = tel["rx_ms"] * 1e3 - tel["t_us"]
    s = res.summary
    return {"mode": mode + (" tcp" if tcp else " pty") + (f" --live ({view.frames} snapshots, {1e6 * view.sample_s / max(view.frames, 1):.0f} us "
                                               "CPU each in the loop's process)" if live else ""),
            "status": s["status"], "reason": s["reason"],
            "hops": s["hops"], "sim_s": s["sim_time_s"], "wall_s": s["wall_s"], "latency_ms": lat, "summary": s,
            "load": (load0, load1), "emulator": em_stats, "delivery_us": d - d.min(),
            "late_runs_5": _runs_at_least(tel["late"].astype(int), 5), "run_dir": tmp / "run"}


def start_stress(seconds: float) -> subprocess.Popen:
    """``stress-ng --cpu 2`` for at most ``seconds`` (its own timeout bounds it if we die)."""
    try:
        return subprocess.Popen(["stress-ng", "--cpu", "2", "--timeout", f"{int(seconds)}s", "--quiet"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    except FileNotFoundError:
        raise SystemExit("bench_link --load needs stress-ng (Debian package stress-ng: apt-get install stress-ng)")


def stop_stress(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)  # its own session: the workers it forked, nothing else
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)


def bench_load(seconds: float, stressed: bool, horizon: int) -> dict:
    """One --load run: pty, protocol watchdog (5 ms), host at default scheduling."""
    import time

    hops = max(1, math.ceil(seconds / HOP_S))
    cfg, _ = load_experiment(CONFIG, [f"commands.hops={hops}"])
    warm_host(cfg)
    tmp = Path(tempfile.mkdtemp(prefix="bench_link_load_"))
    print(f"-- {'stress-ng --cpu 2' if stressed else 'idle'}, --horizon {horizon}: {hops} hops (~{seconds:g} s) ...",
          flush=True)
    em, url = start_emulator(50, 1, tmp / "emulator.json", 5)
    stress = None
    load0 = os.getloadavg()
    try:
        if stressed:
            stress = start_stress(seconds * 3 + 60)
            time.sleep(1.0)  # let the workers take the CPUs before the run starts
        res = run_hardware(cfg, cfg.link.with_port(url), HardwareOptions(assume_yes=True, out=tmp / "run", horizon=horizon))
    finally:
        load1 = os.getloadavg()
        if stress is not None:
            stop_stress(stress)
        stop(em)
    em_stats = json.loads((tmp / "emulator.json").read_text()) if (tmp / "emulator.json").exists() else {}
    return {"label": ("stress-ng --cpu 2" if stressed else "idle") + f", horizon {horizon}", "summary": res.summary,
            "emulator": em_stats, "load": (load0, load1), "run_dir": tmp / "run", "seconds": seconds}


def report_load(runs: list[dict]) -> None:
    cols = [("status", lambda s, e: s["status"]),
            ("end", lambda s, e: s["end"]),
            ("hops", lambda s, e: f"{s['hops']}"),
            ("run time [s]", lambda s, e: f"{s['sim_time_s']:.1f}"),
            ("watchdog trips (device)", lambda s, e: f"{e.get('device', {}).get('watchdog_trips', 'n/a')}"),
            ("missed deadlines", lambda s, e: f"{s['missed_deadlines']} ({s['missed_deadline_share']:.2%})"),
            ("ticks played from the horizon", lambda s, e: f"{s.get('horizon_ticks_played', 0)}"),
            ("longest run on the horizon [ticks]", lambda s, e: f"{s.get('horizon_max_run', 0)}"),
            ("ticks past the horizon (held)", lambda s, e: f"{s.get('horizon_held_ticks', 0)}"),
            ("mean horizon sent [entries]", lambda s, e: f"{s.get('horizon_mean_sent', math.nan):.1f}"),
            ("latency p50 / p99 / max [ms]",
             lambda s, e: f"{s['latency_ms_p50']:.3f} / {s['latency_ms_p99']:.3f} / {s['latency_ms_max']:.1f}"),
            ("longest gap between commands [ms]", lambda s, e: f"{s.get('max_command_gap_ms', math.nan):.1f}"),
            ("apex error mean / max [%]",
             lambda s, e: f"{s['apex_error_pct_mean']:.3f} / {s['apex_error_pct_max']:.3f}"),
            ("emulator ticks late p99 / max [us]",
             lambda s, e: f"{(e.get('tick_late_us') or {}).get('p99', math.nan):.0f} / "
                          f"{(e.get('tick_late_us') or {}).get('max', math.nan):.0f}")]
    w = max(len(c) for c, _ in cols)
    print("\n" + " " * (w + 2) + "  ".join(f"{r['label']:>30}" for r in runs))
    for name, f in cols:
        print(f"{name:<{w}}  " + "  ".join(f"{f(r['summary'], r['emulator']):>30}" for r in runs))
    print(f"{'load average before/after':<{w}}  " + "  ".join(
        f"{r['load'][0][0]:>13.2f} / {r['load'][1][0]:<14.2f}" for r in runs))
    for r in runs:
        print(f"   {r['label']}: {r['run_dir']}")
    idle, loaded = runs[0]["summary"], runs[1]["summary"]
    d = loaded["apex_error_pct_mean"] - idle["apex_error_pct_mean"]
    trips = runs[1]["emulator"].get("device", {}).get("watchdog_trips")
    print(f"\nloaded - idle apex error: {d:+.3f} percentage points (must be within +-0.2); watchdog trips under "
          f"load: {trips} (must be 0); both runs {runs[0]['seconds']:g} s.")


def _runs_at_least(late: np.ndarray, n: int) -> int:
    """Stretches of >= n consecutive late ticks: each would have tripped an n-ms watchdog."""
    runs, cur = 0, 0
    for v in late:
        cur = cur + 1 if v else 0
        runs += cur == n
    return runs


def report(r: dict) -> None:
    s, lat = r["summary"], r["latency_ms"]
    print(f"\n== {r['mode']}: {r['status']} {r['reason']}  ({r['hops']} hops, {r['sim_s']:.1f} s at "
          f"{s['device_ticks'] / max(r['wall_s'], 1e-9):.0f} ticks/s wall)")
    print(f"   load average before/after: {r['load'][0][0]:.2f} / {r['load'][1][0]:.2f} (2 cores)")
    if lat.size:
        qs = (50, 90, 99, 99.9)
        print("   telemetry->command latency [ms]: " + "  ".join(f"p{q:g} {np.percentile(lat, q):.3f}" for q in qs)
              + f"  max {lat.max():.3f}  mean {lat.mean():.3f}")
        edges = [0, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, math.inf]
        hist, _ = np.histogram(lat, bins=edges)
        print("   distribution: " + "  ".join(
            f"[{a:g},{b:g}) {n / lat.size:.3%}" if b != math.inf else f">={a:g} {n / lat.size:.3%}"
            for a, b, n in zip(edges, edges[1:], hist)))
    dl = r["delivery_us"]
    print("   telemetry delivery, device tick -> host decode, above the fastest frame [us]: "
          + "  ".join(f"p{q:g} {np.percentile(dl, q):.0f}" for q in (50, 99, 99.9)) + f"  max {dl.max():.0f}")
    print(f"   missed deadlines: {s['missed_deadlines']} of {s['device_ticks']} ticks "
          f"({s['missed_deadline_share']:.4%}), longest run {s['max_consecutive_missed']}; "
          f"telemetry skipped {s['telemetry_skipped']}, lost frames {s['lost_frames']}, "
          f"CRC errors {s['crc_errors']}")
    print(f"   stretches of >= 5 consecutive misses (each a trip of the protocol's default 5 ms watchdog): "
          f"{r['late_runs_5']}")
    em = r["emulator"]
    if em:
        late = em.get("tick_late_us") or {}
        print(f"   emulator: ticks run late by p50 {late.get('p50', math.nan):.0f} / p99 {late.get('p99', math.nan):.0f} / "
              f"max {late.get('max', math.nan):.0f} us, {em['overruns']} ticks overslept, "
              f"{em['tx_overflow']} writes dropped, watchdog trips {em['device']['watchdog_trips']}")
    print(f"   run directory: {r['run_dir']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=None,
                    help="run length (>= 30 for the figure of merit; default 32, with --load 30)")
    ap.add_argument("--mode", choices=("default", "fifo", "both"), default="both",
                    help="default scheduling, SCHED_FIFO for host and emulator, or both in turn")
    ap.add_argument("--no-pin", action="store_true", help="do not pin host and emulator to separate CPUs")
    ap.add_argument("--watchdog-ms", type=int, default=50,
                    help="device watchdog; the protocol default is 5, but a trip would end the measurement, so the "
                         "benchmark counts would-be 5 ms trips instead")
    ap.add_argument("--transport", choices=("pty", "tcp", "both"), default="both",
                    help="pseudo-terminal (as a serial port), TCP on loopback, or both in turn")
    ap.add_argument("--max-missed", type=int, default=1000,
                    help="consecutive misses that abort (high: measure the tail instead of stopping at it)")
    ap.add_argument("--load", action="store_true",
                    help="idle vs stress-ng --cpu 2, pty, 5 ms watchdog, default horizon (issue 12's figures)")
    ap.add_argument("--horizon", type=int, default=None, help="--load: host horizon (default: run-hardware's)")
    ap.add_argument("--baseline", action="store_true", help="--load: also a loaded run with --horizon 0")
    ap.add_argument("--live", choices=("off", "on", "both"), default="off",
                    help="with run-hardware --live's dashboard drawn 4 times a second, or both in turn")
    args = ap.parse_args()
    if args.load:
        from frankctl.hardware.protocol import DEFAULT_HORIZON

        h = DEFAULT_HORIZON if args.horizon is None else args.horizon
        secs = 30.0 if args.seconds is None else args.seconds
        print(f"bench_link --load: run-hardware vs emulate --clock realtime over a pty, {secs:g} s of "
              f"configs/apex_height.yaml each, watchdog 5 ms, {os.cpu_count()} CPUs")
        runs = [bench_load(secs, False, h), bench_load(secs, True, h)]
        if args.baseline:
            runs.append(bench_load(secs, True, 0))
        report_load(runs)
        return
    args.seconds = 32.0 if args.seconds is None else args.seconds
    modes = ("default", "fifo") if args.mode == "both" else (args.mode,)
    transports = ("pty", "tcp") if args.transport == "both" else (args.transport,)
    print(f"bench_link: run-hardware vs emulate --clock realtime, {args.seconds:g} s at 1 kHz, "
          f"{os.cpu_count()} CPUs, pinned={not args.no_pin}")
    lives = {"off": (False,), "on": (True,), "both": (False, True)}[args.live]
    for transport in transports:
        for mode in modes:
            for live in lives:
                report(bench(mode, args.seconds, not args.no_pin, args.watchdog_ms, args.max_missed,
                             transport == "tcp", live))
    print("\ntarget: p99 < 1 ms and < 0.1 % missed deadlines. A missed deadline is a device tick that ran on an "
          "older command; with the host's own latency near 0.1 ms they come from frames delivered late "
          "(see docs/hardware.md).")


if __name__ == "__main__":
    main()
