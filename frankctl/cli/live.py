"""`--live`: a terminal dashboard for `run-hardware` and `emulate`, drawn beside a 1 kHz loop.

The loop never waits for the screen, and the screen never takes the loop's CPU or its GIL:

- the loop only appends each finished hop's row to a deque (at hop rate, a few per second);
- a sampler thread in the loop's process wakes :data:`REFRESH_PER_S` times a second, reads the
  counters the loop already keeps (the robot's latency list, missed-deadline counter, last
  command; the emulator's plant and device counters: plain attributes, no locks, so a snapshot
  may be one tick stale but never waits), and sends that small dict down a pipe (tens of
  microseconds of Python a wake-up);
- a separate process (a plain interpreter, niced, unpinned) builds and draws the rich table
  from the snapshots.

A first version drew in a thread of the loop's process: on a loaded 2-core machine the loop's
median latency rose from 0.14 to 0.20 ms and missed deadlines from 14 % to 22 %, because the
render thread held the GIL and shared the loop's CPU. ``benchmarks/bench_link.py --live both``
measures this version against no dashboard (docs/hardware.md, Latency).
"""
from __future__ import annotations

import math
import os
import threading
import time
from collections import deque
from typing import Any, Callable

REFRESH_PER_S = 4.0
HOP_ROWS = 8                # hops shown
SHOWN_STEP_KEYS = ("h_apex", "h_cmd", "apex_error_pct", "u_peak")


def _f(v: Any, fmt: str) -> str:
    try:
        return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)
    except (TypeError, ValueError):
        return "–"


def render_dashboard(title: str, snap: dict, hops: list[tuple[int, dict]], n_hops: int, show_hops: bool):
    """The dashboard as a rich renderable (in the render process)."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    head = Table.grid(padding=(0, 2))
    head.add_column(style="bold")
    head.add_column()
    for k, v in snap.items():
        head.add_row(Text(k), Text(str(v)))
    if not show_hops:
        return Group(Text(f"{title} (live)", style="bold"), head)
    if hops:
        i, row = hops[-1]
        head.add_row("latest apex error", f"{_f(row.get('apex_error_pct'), '{:.2f}')} % (hop {i})")
    table = Table(title="last hops", show_header=True, header_style="bold", expand=False)
    for c in ("hop", "apex [m]", "cmd [m]", "apex error [%]", "peak |u_leg| [A]"):
        table.add_column(Text(c), justify="right")
    for i, row in hops:
        table.add_row(str(i), _f(row.get("h_apex"), "{:.4f}"), _f(row.get("h_cmd"), "{:.3f}"),
                      _f(row.get("apex_error_pct"), "{:.2f}"), _f(row.get("u_peak"), "{:.1f}"))
    return Group(Text(f"{title} (live, {n_hops} hops)", style="bold"), head, table)


def _read_messages(stream):
    """Length-prefixed pickles from the parent (the pipe is private to this pair of processes)."""
    import pickle
    import struct

    while True:
        head = stream.read(4)
        if len(head) < 4:
            return
        body = stream.read(struct.unpack("<I", head)[0])
        msg = pickle.loads(body)  # noqa: S301 - written by our own parent over an inherited pipe
        if msg is None:
            return
        yield msg


def render_main(title: str, refresh_per_s: float, show_hops: bool, to_devnull: bool) -> None:
    """The render process (``python -c``): draw the latest snapshot read from stdin until it ends."""
    import sys

    from rich.console import Console
    from rich.live import Live

    try:
        os.nice(10)  # drawing yields to the loop and to anything else that is timed
        os.sched_setaffinity(0, range(os.cpu_count() or 1))  # the loop may be pinned (bench_link.py)
    except (AttributeError, OSError):
        pass
    console = (Console(file=open(os.devnull, "w"), force_terminal=True, width=100) if to_devnull
               else Console(stderr=True))
    messages = _read_messages(sys.stdin.buffer)
    first = next(messages, None)  # the start signal: nothing is drawn before the loop starts
    if first is None:
        return
    state = dict(first)
    view = lambda: render_dashboard(title, state["snap"], state["hops"], state["n"], show_hops)  # noqa: E731
    with Live(get_renderable=view, console=console, refresh_per_second=refresh_per_s, transient=False,
              redirect_stdout=False, redirect_stderr=False) as live:
        for msg in messages:
            state.update(msg)
        live.refresh()  # the final state stays on screen


class LiveView:
    """The dashboard of a loop: ``on_hop`` rows and ``snapshot()`` counters, drawn elsewhere.

    ``snapshot`` runs on the sampler thread: it must only read attributes, never lock or wait.
    The render process is started at construction (its interpreter start-up overlaps the
    connect and the arm question) and draws from :meth:`__enter__` to :meth:`__exit__`."""

    def __init__(self, title: str, snapshot: Callable[[], dict], refresh_per_s: float = REFRESH_PER_S,
                 hop_rows: int = HOP_ROWS, to_devnull: bool = False):
        import subprocess
        import sys

        self.snapshot = snapshot
        self.refresh_s = 1.0 / refresh_per_s
        self.hops: deque[tuple[int, dict]] = deque(maxlen=max(hop_rows, 1))
        self.n_hops = 0
        self.frames = 0  # snapshots sent
        self.sample_s = 0.0  # CPU time spent sampling and sending, in the loop's process [s]
        self.t0 = time.monotonic()
        # A plain interpreter that imports this module only (not multiprocessing's re-import of
        # the caller's __main__, which would load the compiled core beside the running loop).
        code = (f"from frankctl.cli.live import render_main; "
                f"render_main({title!r}, {refresh_per_s!r}, {hop_rows > 0!r}, {to_devnull!r})")
        self._proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- fed by the loop (cheap) -------------------------------------------------------------

    def on_hop(self, i: int, row: dict) -> None:
        # only what the table shows: a snapshot then pickles 8 small dicts, not 8 full step rows
        self.hops.append((i, {k: row.get(k) for k in SHOWN_STEP_KEYS}))
        self.n_hops = i + 1

    # -- the sampler thread ------------------------------------------------------------------

    def _message(self) -> dict:
        try:
            snap = {"elapsed": f"{time.monotonic() - self.t0:.1f} s", **self.snapshot()}
        except Exception as exc:  # noqa: BLE001 - a torn read must not end the run, only this frame
            snap = {"snapshot": f"unavailable ({type(exc).__name__})"}
        return {"snap": snap, "hops": list(self.hops), "n": self.n_hops}

    def _post(self, msg) -> None:
        import pickle
        import struct

        body = pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            self._proc.stdin.write(struct.pack("<I", len(body)) + body)
            self._proc.stdin.flush()
            self.frames += msg is not None
        except (BrokenPipeError, OSError, ValueError):  # the render process is gone: the run goes on
            self._stop.set()

    def _sample(self) -> None:
        while not self._stop.wait(self.refresh_s):
            t = time.thread_time()  # this thread's CPU only: waits for the GIL are not its cost
            self._post(self._message())
            self.sample_s += time.thread_time() - t  # the loop process's whole share of the view

    def __enter__(self) -> "LiveView":
        self.t0 = time.monotonic()
        self._post(self._message())
        self._thread = threading.Thread(target=self._sample, name="frankctl-live-sampler", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._post(self._message())  # the final state
        self.close()

    def close(self) -> None:
        """Stop the render process (also when the view was never entered: the run ended first)."""
        import subprocess

        self._stop.set()
        self._post(None)
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        try:
            self._proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


def hardware_snapshot(holder: dict) -> Callable[[], dict]:
    """What the dashboard shows of a run-hardware loop; ``holder['robot']`` is set once it exists."""

    def snap() -> dict:
        robot = holder.get("robot")
        if robot is None:
            return {"state": holder.get("state", "connecting")}
        lat = robot.latencies_s
        n = len(lat)
        last = lat[n - 1] * 1e3 if n else math.nan
        worst = max(lat[max(0, n - 500):n]) * 1e3 if n else math.nan  # last ~0.5 s; a slice copies 500 floats
        cmd = getattr(robot, "_last_cmd", None)
        ticks = robot.device_ticks
        return {
            "state": "armed" if robot.armed_at_s is not None else "arming",
            "run time": f"{robot.t:.2f} s",
            "current leg / hip": f"{_f(cmd[0] if cmd else None, '{:+.2f}')} / {_f(cmd[1] if cmd else None, '{:+.2f}')} A",
            "link latency last / worst 0.5 s": f"{_f(last, '{:.3f}')} / {_f(worst, '{:.3f}')} ms",
            "commands": str(n),
            "missed deadlines": f"{robot.missed} of {ticks} ticks" + (f" ({robot.missed / ticks:.3%})" if ticks else ""),
        }

    return snap


def emulator_snapshot(holder: dict) -> Callable[[], dict]:
    """What the dashboard shows of `frankctl emulate`; reads counters, never the device lock."""

    def snap() -> dict:
        em = holder.get("emulator")
        if em is None:
            return {"state": "starting"}
        dev, plant = em.dev, em.plant
        st = dev.stats
        return {
            "port": em.url,
            "state": ("ARMED" if dev.armed else "disarmed") + (f", fell ({plant.fallen})" if plant.fallen else ""),
            "run time": f"{plant.t:.2f} s",
            "hops": str(plant.hop),
            "current leg / hip": f"{plant.u[0]:+.2f} / {plant.u[1]:+.2f} A",
            "commands received": str(st.commands_received),
            "watchdog trips": str(st.watchdog_trips),
            "ticks overslept": str(em.overruns),
            "events": str(len(em.events)) + (f", last: {em.events[-1]['message']}" if em.events else ""),
        }

    return snap
