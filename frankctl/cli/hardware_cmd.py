"""`frankctl run-hardware CONFIG --port URL` and `frankctl emulate CONFIG`.

Also runnable on its own (``python -m frankctl.cli.hardware_cmd run-hardware|emulate ...``),
which the tests and the benchmark use to get separate processes.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from frankctl.cli.common import (EXIT_DEGRADED, ROBOT_HELP, error_line, interruptible, status_text, user_errors,
                                 out_path, warn_implausible, with_robot)
from frankctl.hardware.protocol import DEFAULT_HORIZON  # light (struct, cobs): an option's default

console = Console()
err = Console(stderr=True)


def _fmt(v, fmt="{:.3f}") -> str:
    return "–" if v is None or v != v else fmt.format(v)


def short_reason(summary: dict) -> str:
    """The reason without its "Try: ..." advice, which is printed as lines under the table."""
    from frankctl.experiments.hardware import advice_suffix

    reason, tail = summary.get("reason") or "", advice_suffix(summary.get("advice") or [])
    return reason[:-len(tail)] if tail and reason.endswith(tail) else reason


def print_outcome(summary: dict, out: Console = err) -> None:
    """What the table cannot hold: a degraded run's verdict and the advice, one item a line."""
    if summary.get("status") == "completed_degraded":
        out.print(f"[bold yellow]degraded:[/] {escape(short_reason(summary))}", highlight=False, soft_wrap=True)
    advice = summary.get("advice") or []
    if advice:
        out.print("what to try:", highlight=False)
        for a in advice:
            out.print(f"  - {escape(a)}", highlight=False, soft_wrap=True)


def hardware_table(summary: dict, run_dir: Path | None) -> Table:
    """The console table `frankctl run-hardware` prints from a run's summary.json."""
    t = Table(title=f"run {run_dir}" if run_dir else "run", show_header=True)
    t.add_column("metric")
    t.add_column("value", justify="right")
    rows = [
        # a degraded run's reason is long and printed under the table whole
        ("status", summary["status"] if summary["status"] == "completed_degraded"
         else status_text(summary["status"], short_reason(summary))),
        ("hops", f"{summary['hops']}/{summary['hops_requested']}"),
        ("apex error mean ± std [%]", f"{_fmt(summary['apex_error_pct_mean'])} ± {_fmt(summary['apex_error_pct_std'])}"),
        ("latency p50 / p99 / max [ms]", " / ".join(_fmt(summary.get(k)) for k in
                                                     ("latency_ms_p50", "latency_ms_p99", "latency_ms_max"))),
        ("missed deadlines", f"{summary.get('missed_deadlines', 0)} ({_fmt(summary.get('missed_deadline_share'), '{:.3%}')})"),
        ("CRC errors / malformed / lost frames",
         f"{summary.get('crc_errors', 0)} / {summary.get('malformed_frames', 0)} / {summary.get('lost_frames', 0)}"),
        ("disarm acknowledged", str(summary.get("disarm_acked"))),
    ]
    if not summary.get("armed", True):
        # Nothing ran: link counters of the connect (or of a wait at the prompt) are not the
        # run's, and a "684 lost frames" line would read as a fault.
        rows = rows[:2] + [("armed", "no: nothing was sent to the motors")]
    for k, v in rows:
        t.add_row(escape(k), escape(v))
    return t


DRY_RUN_NOTE = ("note: --dry-run sends zero current, so nothing holds the robot up and the run stops at the "
                "first safety limit; against `frankctl emulate` (a free robot) a dry run checks the port, "
                "arming and loop timing, not hopping. On FRANK, hold the robot in its fixture.")


def _confirm(prompt: str) -> bool:
    """y/N on the terminal. Read by hand, not with typer.confirm: click turns Ctrl-D and Ctrl-C
    alike into Abort, and they mean different things here (EOF: the operator closed the input,
    a clean "not armed"; Ctrl-C: an interruption)."""
    from frankctl.hardware.robot import RunAborted

    if not sys.stdin.isatty():
        error_line("arming needs a confirmation on a terminal; pass --yes to skip it", prefix="not armed")
        return False
    err.print(escape(f"{prompt} [y/N]: "), end="", highlight=False, soft_wrap=True)
    line = sys.stdin.readline()
    if not line:
        err.print("")
        raise RunAborted("eof_at_prompt", "not armed: EOF at prompt")
    return line.strip().lower() in ("y", "yes")


def run_hardware(
    config: Path = typer.Argument(..., help="experiment config YAML, e.g. configs/apex_height.yaml"),
    port: Optional[str] = typer.Option(None, "--port", help="pyserial URL: /dev/ttyACM0, a pty path, "
                                       "socket://127.0.0.1:PORT (default: link.port of the config)", show_default=False),
    baud: Optional[int] = typer.Option(None, "--baud", help="UART baud rate, ignored by USB CDC, ptys and sockets "
                                       "(default: link.baud, 921600)", show_default=False),
    timeout: Optional[float] = typer.Option(None, "--timeout", help="seconds to wait for the device's IDENT "
                                            "(default: link.timeout_s, 2)", show_default=False),
    device_id: Optional[str] = typer.Option(None, "--device-id", metavar="ID", help="refuse any other device, "
                                            "e.g. 0x4B4E5246 (default: link.device_id)", show_default=False),
    min_firmware: Optional[str] = typer.Option(None, "--min-firmware", metavar="X.Y.Z", help="refuse older firmware "
                                               "(default: link.min_firmware)", show_default=False),
    dry_run: bool = typer.Option(False, "--dry-run", help="run the whole loop with every current forced to zero"),
    yes: bool = typer.Option(False, "--yes", "-y", help="arm without asking"),
    set_: List[str] = typer.Option([], "--set", metavar="KEY=VALUE",
                                   help="override a config value: dotted.key=value (repeatable)"),
    robot: Optional[Path] = typer.Option(None, "--robot", metavar="FILE", help=ROBOT_HELP),
    seed: Optional[int] = typer.Option(None, "--seed", help="random seed (recorded; the robot has its own noise)"),
    out: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="run directory (default: a new one under results/)"),
    no_trace: bool = typer.Option(False, "--no-trace", help="skip trace.csv"),
    max_missed: int = typer.Option(10, "--max-missed", help="consecutive missed deadlines that abort the run"),
    rt_priority: int = typer.Option(0, "--rt-priority", min=0, max=99, help="run the loop at SCHED_FIFO priority N (1-99; 0: off)"),
    horizon: int = typer.Option(DEFAULT_HORIZON, "--horizon", min=0, max=60,
                                help="predicted ticks per COMMAND the device plays when the host is late "
                                     "(protocol 1.1; 0: 1.0 behaviour; over a 921600-baud UART use 8 or less)"),
    live: bool = typer.Option(False, "--live", help="terminal dashboard while the loop runs: hops, apex error, "
                              "current, link latency, missed deadlines (refreshed 4 times a second)"),
) -> None:
    """Run an experiment on FRANK over the serial link (or on `frankctl emulate`)."""
    from frankctl.config.load import load_experiment
    from frankctl.experiments.hardware import HardwareOptions, run_hardware as _run
    from frankctl.experiments.loop import clamp_warning
    from frankctl.hardware.safety import SafetyLimits
    from frankctl.runs import FINAL_STATUSES

    with user_errors(), interruptible() as stop:
        overrides = with_robot(set_, robot)
        # The link options are the config's link: section overridden, so they are validated and
        # recorded (config.yaml, overrides.yaml) like any other key.
        cli_link = {"port": port, "baud": baud, "timeout_s": timeout, "device_id": device_id,
                    "min_firmware": min_firmware}
        overrides += [f"link.{k}={json.dumps(v)}" for k, v in cli_link.items() if v is not None]
        cfg, _ = load_experiment(config, overrides, seed)
        warn_implausible(cfg)
        if cfg.link.port is None:
            error_line(f"{config}: no port: pass --port URL or set link.port in the config")
            raise typer.Exit(2)
        port = cfg.link.port
        if max_missed < 1:
            error_line("--max-missed must be at least 1")
            raise typer.Exit(2)

        def on_connect(meta: dict) -> None:
            d = meta.get("device", {})
            err.print(f"connected to FRANK {d.get('device_id')} firmware {d.get('firmware')} protocol "
                      f"{d.get('protocol')} at {port}", highlight=False)

        holder: dict = {}
        view = None
        if live:
            from frankctl.cli.live import LiveView, hardware_snapshot

            view = LiveView(f"run-hardware {config.name} at {port}", hardware_snapshot(holder))

        def on_start(robot) -> None:
            holder["robot"] = robot
            if view is not None:
                view.__enter__()  # after the arm prompt: the dashboard would hide it

        def on_hop(i: int, row: dict) -> None:
            if view is not None:
                view.on_hop(i, row)
                return
            err.print(f"hop {i}: apex {row['h_apex']:.4f} m (cmd {row['h_cmd']:.3f}), error "
                      f"{row['apex_error_pct']:.2f} %", highlight=False)
            if row.get("clamped") == 1:
                err.print(f"[yellow]{escape(clamp_warning(cfg, i, row))}[/]", highlight=False)

        # the command line as an equivalent argv, so a run records how to reproduce it
        argv = ["frankctl", "run-hardware", str(config), "--port", port, "--baud", str(cfg.link.baud)]
        argv += ["--robot", str(robot)] if robot else []
        argv += ["--timeout", f"{cfg.link.timeout_s:g}"]
        argv += ["--device-id", cfg.link.device_id] if cfg.link.device_id else []
        argv += ["--min-firmware", cfg.link.min_firmware] if cfg.link.min_firmware else []
        for s in set_:
            argv += ["--set", s]
        argv += (["--seed", str(seed)] if seed is not None else []) + (["--out", str(out)] if out else [])
        argv += (["--dry-run"] if dry_run else []) + (["--yes"] if yes else []) + (["--no-trace"] if no_trace else [])
        argv += ["--max-missed", str(max_missed)] + (["--rt-priority", str(rt_priority)] if rt_priority else [])
        argv += ["--horizon", str(horizon)] + (["--live"] if live else [])
        from frankctl.experiments.simulate import COMPILE_NOTE, compile_cache_cold

        if compile_cache_cold():  # the host loop is the simulator's compiled controller
            err.print(f"{COMPILE_NOTE} ...", highlight=False)
        try:
            res = _run(cfg, cfg.link, HardwareOptions(
                dry_run=dry_run, assume_yes=yes, confirm=_confirm, out=out, overrides=overrides, stem=config.stem,
                argv=argv, trace=not no_trace, on_hop=on_hop, on_connect=on_connect,
                limits=SafetyLimits.from_params(cfg.robot, max_missed_deadlines=max_missed),
                rt_priority=rt_priority, horizon=horizon, on_start=on_start))
        finally:
            if view is not None:
                view.__exit__(None, None, None) if "robot" in holder else view.close()
    console.print(hardware_table(res.summary, res.run_dir))
    print_outcome(res.summary)
    if dry_run and res.summary.get("armed") and res.status != "completed":
        err.print(DRY_RUN_NOTE, highlight=False)
    if res.status == "interrupted":
        raise typer.Exit(stop.exit_code)
    if res.status == "completed_degraded":
        raise typer.Exit(EXIT_DEGRADED)
    if res.status not in FINAL_STATUSES:
        raise typer.Exit(1)


def emulate(
    config: Path = typer.Argument(..., help="experiment config YAML: plant, sensors, ground and seed"),
    clock: str = typer.Option("realtime", "--clock", help="realtime (ticks at 1 kHz wall) | lockstep (one tick per command)"),
    device_kind: str = typer.Option("python", "--device", help="device firmware: python (frankctl/hardware/device.py) | "
                                    "c (the reference C firmware in firmware/, compiled on first use)"),
    fault: List[str] = typer.Option([], "--fault", help="inject a fault (repeatable): drop:P corrupt:P forge:P garbage:P "
                                    "drop-rx:P corrupt-rx:P delay:MS stall:T,DUR disconnect:T reset:T (T in s of run time)"),
    tcp: Optional[int] = typer.Option(None, "--tcp", min=0, max=65535, help="serve on 127.0.0.1:PORT instead of a pty (0: any free port)"),
    set_: List[str] = typer.Option([], "--set", help="override a config value: dotted.key=value (repeatable)"),
    seed: Optional[int] = typer.Option(None, "--seed", help="random seed (sensor noise, rough ground, fault draws)"),
    watchdog_ms: int = typer.Option(5, "--watchdog-ms", min=1, max=65535, help="device command watchdog [ms]"),
    u_max: Optional[float] = typer.Option(None, "--u-max", help="device current clamp [A] (default: the robot's u_max)"),
    scaling: str = typer.Option("fine", "--scaling", help="encoder scaling in IDENT: fine (1e8 counts/unit) | default (docs/protocol.md §6)"),
    firmware: str = typer.Option("1.0.0", "--firmware", help="firmware version to announce"),
    protocol_major: Optional[int] = typer.Option(None, "--protocol-major", min=0, max=255, help="announce another protocol major (to test refusal)"),
    protocol_minor: Optional[int] = typer.Option(None, "--protocol-minor", min=0, max=255,
                                                 help="announce another protocol minor (0: a 1.0 device, no horizon)"),
    horizon_max: int = typer.Option(60, "--horizon-max", min=0, max=60, help="horizon entries per COMMAND the device stores"),
    lockstep_watchdog_ms: int = typer.Option(
        1000, "--lockstep-watchdog-ms", min=1, max=600_000,
        help="lockstep clock: wall-clock time without a COMMAND after which the armed device trips WATCHDOG [ms]"),
    stats: Optional[Path] = typer.Option(None, "--stats", help="write the device's counters and events as JSON at exit"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no event log on stderr"),
    rt_priority: int = typer.Option(0, "--rt-priority", min=0, max=99, help="tick at SCHED_FIFO priority N (1-99; 0: off)"),
    live: bool = typer.Option(False, "--live", help="terminal dashboard: armed state, run time, hops, current, "
                              "commands, watchdog trips, events (instead of the event log)"),
) -> None:
    """Emulate FRANK behind a pseudo-terminal (its path is printed) or a TCP port."""
    from frankctl.config.load import load_experiment
    from frankctl.hardware.cdevice import DEVICE_KINDS, FirmwareBuildError, load_library
    from frankctl.hardware.device import DeviceConfig
    from frankctl.hardware.emulated_plant import FINE_SCALING
    from frankctl.hardware.emulator import CLOCKS, run_emulator
    from frankctl.hardware.emulator_faults import FaultSpecError
    from frankctl.hardware.protocol import PROTOCOL_MAJOR, PROTOCOL_MINOR, EncoderScaling

    with user_errors():
        cfg, _ = load_experiment(config, set_, seed)
        warn_implausible(cfg)
        if clock not in CLOCKS:
            error_line(f"--clock must be one of {', '.join(CLOCKS)}")
            raise typer.Exit(2)
        if device_kind not in DEVICE_KINDS:
            error_line(f"--device {device_kind!r}: must be one of {', '.join(DEVICE_KINDS)}")
            raise typer.Exit(2)
        if device_kind == "c":
            try:
                load_library(log=lambda m: err.print(m, highlight=False))
            except FirmwareBuildError as e:
                error_line(f"--device c: {e}")
                raise typer.Exit(2)
        if scaling not in ("fine", "default"):
            error_line("--scaling must be fine or default")
            raise typer.Exit(2)
        try:
            fw = tuple(int(x) for x in firmware.split("."))
            assert len(fw) == 3 and all(0 <= x < 256 for x in fw)
        except (ValueError, AssertionError):
            error_line(f"--firmware {firmware!r}: expected MAJOR.MINOR.PATCH")
            raise typer.Exit(2)
        if stats is not None and (stats.is_dir() or not stats.parent.is_dir()):
            error_line(f"--stats {stats}: must be a file in an existing directory")
            raise typer.Exit(2)
        if u_max is not None and not 0 < u_max <= cfg.robot.u_max:
            # The device's clamp stands for the robot's drivers: a clamp above the robot's own
            # limit would let the emulated device pass currents the robot cannot (docs/limits.md).
            error_line(f"--u-max {u_max:g}: must be in (0, robot.u_max = {cfg.robot.u_max:g}] A")
            raise typer.Exit(2)
        umax = min(u_max if u_max is not None else cfg.robot.u_max, 32.767)
        try:
            device = DeviceConfig(firmware=fw, watchdog_ms=watchdog_ms, u_max_A=umax,
                                  overcurrent_A=min(umax * 4 / 3, 32.767),
                                  protocol_major=PROTOCOL_MAJOR if protocol_major is None else protocol_major,
                                  protocol_minor=PROTOCOL_MINOR if protocol_minor is None else protocol_minor,
                                  horizon_max=horizon_max)
        except ValueError as e:
            error_line(str(e))
            raise typer.Exit(2)

        def announce(url: str) -> None:
            print(url, flush=True)  # the first stdout line is the port, for scripts
            err.print(f"FRANK emulator ({device_kind} device, {clock} clock, {config.name}, seed {cfg.seed}) on {url}; Ctrl-C to stop",
                      highlight=False)

        from frankctl.experiments.simulate import COMPILE_NOTE, compile_cache_cold

        if compile_cache_cold():  # the emulated plant is the simulator's compiled one
            err.print(f"{COMPILE_NOTE} ...", highlight=False)
        log = None if quiet or live else (lambda msg: err.print(msg, highlight=False))
        holder: dict = {}
        view = None
        if live:
            from frankctl.cli.live import LiveView, emulator_snapshot

            view = LiveView(f"FRANK emulator ({clock} clock, {config.name})", emulator_snapshot(holder),
                            hop_rows=0)  # its hops are in the snapshot; apex errors are the host's

        def on_serving(em) -> None:
            holder["emulator"] = em
            if view is not None:
                view.__enter__()

        try:
            result = run_emulator(cfg, clock=clock, faults=fault, tcp_port=tcp, device=device,
                                  scaling=FINE_SCALING if scaling == "fine" else EncoderScaling(),
                                  stats_path=stats, announce=announce, log=log, rt_priority=rt_priority,
                                  wall_watchdog_ms=lockstep_watchdog_ms, device_kind=device_kind,
                                  on_serving=on_serving)
        except FaultSpecError as e:
            error_line(str(e))
            raise typer.Exit(2)
        except OSError as e:
            error_line(str(e))
            raise typer.Exit(2)
        finally:
            if view is not None:
                view.__exit__(None, None, None) if "emulator" in holder else view.close()
    d = result["device"]
    err.print(f"emulator stopped: {d['ticks']} ticks, {d['commands_received']} commands, "
              f"{d['watchdog_trips']} watchdog trips, faults {result['faults'] or 'none'}", highlight=False)


app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="FRANK over the serial link, and its emulator.")
app.command("run-hardware")(run_hardware)
app.command("emulate")(emulate)

if __name__ == "__main__":  # pragma: no cover
    app()
