"""`run-hardware` against `emulate` over real pseudo-terminals: the run, equivalence, safety."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from frankctl.control.controller import controller_command, controller_estimate
from frankctl.layout import C_LEN, C_UHIP, C_ULEG, E_UHIP, E_ULEG, M_LEN
from frankctl.experiments.hardware import HardwareOptions, run_hardware
from frankctl.experiments.loop import NullSink, run_hops
from frankctl.build import make_sim_robot
from frankctl.experiments.simulate import run_simulation
from frankctl.hardware.device import DeviceConfig
from frankctl.hardware.safety import SafetyLimits
from frankctl.hardware.protocol import DEFAULT_HORIZON
from frankctl.model.hybrid import STANCE, stance_grf
from frankctl.sim import plant as pl

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "frankctl.cli.hardware_cmd"]
RUN_FILES = {"config.yaml", "overrides.yaml", "metadata.json", "status.json", "steps.csv", "trace.csv",
             "summary.json", "telemetry.csv", "commands.csv"}


def hw_config(*overrides: str, name: str = "apex_height.yaml"):
    from frankctl.config.load import load_experiment

    cfg, _ = load_experiment(ROOT / "configs" / name, list(overrides))
    return cfg


def rows(path: Path) -> list[dict]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def status(run_dir: Path) -> dict:
    return json.loads((run_dir / "status.json").read_text())


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


def relaxed(cfg, n: int = 1000) -> SafetyLimits:
    # On a loaded machine a realtime test run must not abort on scheduling: a starved host holds
    # stale currents on a plant that runs on wall time, and the leg wanders a few millimetres
    # past the tight limits (those and the deadline rule have their own tests). Lockstep runs
    # never starve; these limits only keep the realtime ones about what they test.
    r = cfg.robot
    return SafetyLimits(0.3 * r.L0, r.L0 + 0.05, r.La_min - 0.1, r.La_max + 0.1, 1.2, max_missed_deadlines=n)


def assert_completed_or_stopped_by_limits(res) -> None:
    """A realtime run on a starved host may be stopped by the host's safety limits (stale
    currents on a wall-clock plant): that is the safety layer working, not a failure of what a
    realtime protocol test checks; so may its fall detector (a host starved through a stance
    gives a hop without its thrust: the hip drops below its floor, and the run ends there with
    zero current, as under load with stress-ng --cpu 2). Anything else (exceptions, device
    faults, timeouts) is."""
    assert res.status in ("completed", "completed_degraded", "fell") or (
        res.status == "aborted" and res.summary["end"] in ("sea", "leg_length", "angle")), (res.status, res.reason)


def wait_for(pred, timeout_s: float = 30.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def patient(cfg) -> dict:
    """hw() options for a lockstep run that injects no loss: simulated time only moves with
    commands, so a slow answer is scheduling, not a fault. The defaults (resend after 50 ms,
    give up after 250 ms, abort after 10 missed deadlines) are for a real device; on a loaded
    machine they resend into a lockstep device that was merely slow (one tick too many) or
    abort the run."""
    return dict(robot_options={"resend_after_s": 10.0, "no_answer_s": 60.0},
                limits=SafetyLimits.from_params(cfg.robot, max_missed_deadlines=10**9))


def hw(cfg, url, out: Path, **kw):
    kw.setdefault("assume_yes", True)
    return run_hardware(cfg, cfg.link.with_port(url), HardwareOptions(out=out, **kw))


def assert_rows_kept(run_dir: Path) -> None:
    """Every commanded tick has its trace row; the last thing sent was zero current."""
    cmds = rows(run_dir / "commands.csv")
    control = [c for c in cmds if c["kind"] == "control"]
    trace = rows(run_dir / "trace.csv")
    tel = rows(run_dir / "telemetry.csv")
    assert len(trace) == len(control) > 0
    assert sum(int(t["used"]) for t in tel) >= len(control)
    # close: the zero command was written; close_unsent: the link was gone (logged after the try)
    assert cmds[-1]["kind"] in ("close", "close_unsent") and cmds[-1]["u_leg_mA"] == "0" and cmds[-1]["u_hip_mA"] == "0"
    # the trace ends with the last sample a command answered
    t_us = {t["seq"]: int(t["t_us"]) for t in tel}
    first, last = t_us[control[0]["answers_seq"]], t_us[control[-1]["answers_seq"]]
    assert float(trace[-1]["t"]) == pytest.approx((last - first) / 1e6, abs=1e-9)


def assert_safe_end(stats: dict) -> None:
    assert not stats["armed"] and stats["setpoint_mA"] == [0, 0] and stats["plant_current_A"] == [0.0, 0.0]


# ---------------------------------------------------------------------------------------------
# The whole path


def test_end_to_end_cli_over_pty(emulator_process, tmp_path):
    em = emulator_process("configs/apex_height.yaml", "--clock", "lockstep")
    assert em.url.startswith("/dev/pts/")
    out = tmp_path / "run"
    p = subprocess.run(CLI + ["run-hardware", "configs/apex_height.yaml", "--port", em.url, "--yes",
                              "--set", "commands.hops=3", "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert RUN_FILES <= {f.name for f in out.iterdir()}
    assert status(out) == {"status": "completed", "reason": "", "hops": 3}
    s = summary(out)
    for k in ("latency_ms_p50", "latency_ms_p99", "latency_ms_max", "missed_deadlines", "crc_errors",
              "lost_frames", "end", "disarm_acked"):
        assert k in s
    # missed_deadlines is a timing figure (a loaded machine misses some even in lockstep)
    assert s["end"] == "completed" and s["disarm_acked"] is True and s["missed_deadlines"] >= 0
    assert 0 < s["latency_ms_p50"] <= s["latency_ms_p99"] <= s["latency_ms_max"]
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["hardware"]["device"]["device_id"] == "0x4B4E5246" and meta["kind"] == "apex_height"
    assert "run-hardware" in meta["command"]
    assert len(rows(out / "steps.csv")) == 3
    assert_rows_kept(out)
    stats = em.stop()
    assert_safe_end(stats)
    assert [e["kind"] for e in stats["events"]][:1] == ["armed"] and stats["events"][-1]["kind"] == "disarmed"
    assert stats["device"]["watchdog_trips"] == 0 and stats["faults"] == []


def test_realtime_run_completes_and_reports_latency(emulator, tmp_path):
    cfg = hw_config("commands.hops=2")
    # What must hold however busy the machine is: the run ends either completed or stopped by
    # the host's safety monitor (a starved host loop holds stale currents on a plant that runs
    # on wall time, and the leg drifts until a limit trips: the safety layer doing its job);
    # commands answer telemetry, the latency figures are reported, every row is kept and the
    # end is safe. Whether it keeps up with 1 kHz is a performance figure, measured by
    # benchmarks/bench_link.py; completing a run exactly is test_lockstep_run_hardware_matches_simulate.
    # The watchdog is long so that a descheduled host is not a device fault here (the watchdog
    # has its own tests).
    em = emulator(cfg, clock="realtime", device=DeviceConfig(watchdog_ms=2000))
    res = hw(cfg, em.url, tmp_path / "rt", limits=relaxed(cfg, n=10**9))
    s = res.summary
    assert_completed_or_stopped_by_limits(res)
    # one command per telemetry frame at most; device_ticks counts the frames after the first
    # answer (deadline accounting starts there), so a host that answered every frame has one more
    assert s["device_ticks"] > 0 and 0 < s["commands"] <= s["device_ticks"] + 1
    assert 0 < s["latency_ms_p50"] <= s["latency_ms_p99"] <= s["latency_ms_max"]
    assert s["wall_s"] > 0.9 * s["sim_time_s"]  # real time: it cannot run ahead of the device
    assert_rows_kept(tmp_path / "rt")
    assert_safe_end(em.stats())


# ---------------------------------------------------------------------------------------------
# Lockstep equivalence with `simulate`

# Measured on the first 5 hops of configs/apex_height.yaml (docs/hardware.md has these and the
# 32-hop figures): run-hardware's steps differ from simulate's only through the wire's 1 mA
# current step (dominant) and its 10 nm encoder step, plus the estimate standing in for plant
# truth. Bounds here are about twice the measured differences.
STEP_BOUNDS = {
    # the height reading is the clearance one scaled by (h - L0)/h <= 0.18 on these commands
    "h_apex": 1.5e-6, "apex_error_pct": 2e-3, "apex_error_height_pct": 3.6e-4, "theta_td_cmd": 1e-4, "theta_td": 1e-4, "theta_to": 1e-4,
    "xdot_apex": 2.5e-4, "xdot_error_pct": 0.015, "h_plan": 7e-7, "xdot_plan": 4e-5, "xdot_pred": 4e-5, "foot_x": 1.5e-4, "ground_y": 2e-8, "step_length": 1.5e-4, "ld_to_des": 7e-5,
    "ld_to_actual": 7e-5, "L_rms_mm": 4e-4, "grf_min": 0.03, "t_td": 1.2e-5, "t_to": 1.2e-5, "t_apex": 1.2e-5,
}
EXACT = ("step", "h_cmd", "xdot_cmd", "clamped", "u_peak", "sat_share", "slip", "plan_status")


def test_lockstep_run_hardware_matches_simulate(emulator, tmp_path):
    cfg = hw_config("commands.hops=5")
    sim = run_simulation(cfg, out=tmp_path / "sim")
    em = emulator(cfg, clock="lockstep")
    res = hw(cfg, em.url, tmp_path / "hw", **patient(cfg))
    assert res.status == sim.summary["status"] == "completed"
    # with the default command horizon on the wire: lockstep never plays it (docs/protocol.md §5a)
    assert res.summary["horizon"] == DEFAULT_HORIZON and res.summary["horizon_mean_sent"] == DEFAULT_HORIZON
    a, b = rows(tmp_path / "hw" / "steps.csv"), rows(tmp_path / "sim" / "steps.csv")
    assert list(a[0]) == list(b[0]) and len(a) == len(b) == 5
    for col in a[0]:
        if col.endswith("_ms"):
            continue
        if col in EXACT:
            assert [r[col] for r in a] == [r[col] for r in b], col
            continue
        d = [abs(float(x[col]) - float(y[col])) for x, y in zip(a, b)]
        d = [v for v in d if not math.isnan(v)]
        assert max(d, default=0.0) <= STEP_BOUNDS[col], (col, max(d))
    # same ticks: the trace has one row per control tick in both (run-hardware sees the last
    # apex one tick later, from the estimate)
    ta, tb = rows(tmp_path / "hw" / "trace.csv"), rows(tmp_path / "sim" / "trace.csv")
    assert len(ta) - len(tb) in (0, 1)
    assert [r["t"] for r in ta[:len(tb)]] == [r["t"] for r in tb]


def test_lockstep_step_length_experiment(emulator, tmp_path):
    cfg = hw_config("commands.hops=3", name="step_length.yaml")
    sim = run_simulation(cfg, out=tmp_path / "sim")
    em = emulator(cfg, clock="lockstep")
    res = hw(cfg, em.url, tmp_path / "hw", **patient(cfg))
    assert res.status == sim.summary["status"] == "completed"
    a, b = rows(tmp_path / "hw" / "steps.csv"), rows(tmp_path / "sim" / "steps.csv")
    assert list(a[0]) == list(b[0]) and "step_length_error" in a[0]
    for x, y in zip(a, b):
        assert x["step_length_cmd"] == y["step_length_cmd"] and x["feasible"] == y["feasible"]
        # the planner's grid amplifies the wire's 1 mA step more than the apex planner does
        assert float(x["step_length_error"]) == pytest.approx(float(y["step_length_error"]), abs=2e-5, nan_ok=True)


class WireSimRobot:
    """The simulator's tick (frankctl.sim.plant.run_ticks) in Python, with the two things the
    serial link does to it: currents in whole mA and positions in the emulator's 1e8 counts."""

    def __init__(self, cfg):
        self.r = make_sim_robot(cfg)
        self.meas = np.zeros(M_LEN)
        self.cout = np.zeros(C_LEN)
        self.resume = False
        self.log: list[tuple] = []

    t = property(lambda self: self.r.t)
    hs = property(lambda self: self.r.hs)

    def reset(self, X, t0=0.0):
        self.r.reset(X, t0)

    def new_hop(self, hop):
        self.r.new_hop(hop)

    def advance(self, ctrl, step):
        r, ps, m = self.r, self.r.ps, self.meas
        zero = np.zeros(pl.N_CH)
        while True:
            if not self.resume:
                pl.sample_sensors(ps, r.sc, r.ring, zero, r.p, m)
                for i in range(1, 6):
                    m[i] = round(m[i] * 1e8) / 1e8
                if controller_estimate(ctrl.est, m, ctrl.cg, ctrl.p) == 1:
                    self.resume = True
                    return pl.EXIT_CONTACT, np.zeros((0, pl.N_TRACE))
            self.resume = False
            controller_command(ctrl.est, ctrl.ref, ctrl.cg, ctrl.p, self.cout)
            u, uh = round(self.cout[C_ULEG] * 1000) / 1000, round(self.cout[C_UHIP] * 1000) / 1000
            ctrl.est[E_ULEG], ctrl.est[E_UHIP] = u, uh
            self.log.append((*m[1:], u, uh))
            if int(ps[pl.PS_PHASE]) == STANCE:
                _, gn = stance_grf(ps[pl.PS_XS:pl.PS_XS + 6], u, uh, r.p)
                ps[pl.PS_NEG_GRF] = ps[pl.PS_NEG_GRF] + 1 if gn < 0 else 0
            apex = pl.integrate_tick(ps, u, uh, r.sg, r.p, r.hs)
            if pl.fall_check(ps, r.sg, r.p):
                return pl.EXIT_FELL, np.zeros((0, pl.N_TRACE))
            if apex == 1 and r.hs[pl.HS_T_TO] == r.hs[pl.HS_T_TO]:
                return pl.EXIT_APEX, np.zeros((0, pl.N_TRACE))


def test_lockstep_is_the_simulator_plus_the_wire_exactly(emulator, tmp_path):
    """What the bounds above hide: the loop itself is identical. With the wire's quantisation
    applied to the simulator, every sample, every current and every plan match bit for bit."""
    cfg = hw_config("commands.hops=3")
    wire = WireSimRobot(cfg)
    ref = run_hops(cfg, wire, NullSink())
    em = emulator(cfg, clock="lockstep")
    res = hw(cfg, em.url, tmp_path / "hw", **patient(cfg))
    for col in ("theta_td_cmd", "ld_to_des", "plan_status", "h_cmd"):
        assert [s[col] for s in res.steps] == [s[col] for s in ref.steps], col
    tr = np.genfromtxt(tmp_path / "hw" / "trace.csv", delimiter=",", names=True)
    got = np.column_stack([tr[c] for c in ("m_theta", "m_L", "m_La", "m_x", "m_y", "m_contact", "u_leg", "u_hip")])
    want = np.array(wire.log)
    n = len(want)
    assert len(got) in (n, n + 1)
    # trace.csv holds 9 significant digits, so compare at that precision
    assert np.allclose(got[:n], want, rtol=2e-9, atol=1e-12)
    cmds = rows(tmp_path / "hw" / "commands.csv")
    sent = [(int(c["u_leg_mA"]), int(c["u_hip_mA"])) for c in cmds if c["kind"] == "control"][:n]
    assert sent == [(round(u * 1000), round(uh * 1000)) for *_, u, uh in wire.log]


def test_lockstep_replays_the_simulators_sensor_noise(emulator, tmp_path, monkeypatch):
    # Noise, filter, mismatch and rough ground; no quantisation (a 1 mA difference would flip an
    # encoder step within tens of ticks and the runs would become two realisations).
    # The serial link has no sample before it is armed, so its estimate starts from the nominal
    # release (docs/model.md); the simulator, told the same, must then replay it.
    from frankctl.sim.robot import SimRobot
    monkeypatch.delattr(SimRobot, "first_sample")
    noisy = ["commands.hops=3", "seed=3", "sensors.theta.noise_std=2e-4", "sensors.L.noise_std=5e-5",
             "sensors.La.noise_std=5e-5", "sensors.x.noise_std=3e-4", "sensors.y.noise_std=3e-4",
             "estimator.kind=alpha_beta", "estimator.alpha=0.5", "estimator.beta=0.08", "plant.scale.k=1.04", "plant.scale.m_s=0.97",
             "ground.kind=random", "ground.std=0.01"]
    cfg = hw_config(*noisy)
    # with the shipped settled-foot re-plan (configs/apex_height.yaml), whose return to the loop
    # no device sees: the simulator's noise draws must not follow it
    assert cfg.planner.replan_settled_s > 0
    sim = run_simulation(cfg, out=tmp_path / "sim")
    em = emulator(cfg, clock="lockstep")
    res = hw(cfg, em.url, tmp_path / "hw", **patient(cfg))
    assert res.status == sim.summary["status"] == "completed"
    ta = np.genfromtxt(tmp_path / "hw" / "trace.csv", delimiter=",", names=True)
    tb = np.genfromtxt(tmp_path / "sim" / "trace.csv", delimiter=",", names=True)
    n = min(len(ta), len(tb))
    for c in ("m_theta", "m_L", "m_La", "m_x", "m_y"):
        # the same noise draws: differences far below the noise itself (2e-4 .. 3e-4 std);
        # 8.3e-6 measured (m_x), 0.029 when the simulator's draws followed the host's returns
        # (python tools/replay_gap.py [--per-call-noise])
        assert np.max(np.abs(ta[c][:n] - tb[c][:n])) < 2.5e-5, c
    for a, b in zip(res.steps, sim.steps):
        assert a["theta_td_cmd"] == pytest.approx(b["theta_td_cmd"], abs=1e-4)
        # the settled re-plan's thrust (4.6e-6 m/s measured; 0.013 m/s when the draws parted)
        assert a["ld_to_des"] == pytest.approx(b["ld_to_des"], abs=1.5e-5)
        assert a["ground_y"] == pytest.approx(b["ground_y"], abs=3e-3)  # the same rough ground


# ---------------------------------------------------------------------------------------------
# Faults


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_corrupted_and_dropped_frames_are_counted_and_survived(emulator, tmp_path, clock):
    cfg = hw_config("commands.hops=1")
    # corrupt-rx is per received chunk: ~450 in a hop, so 0.02 makes "none at all" a 1e-4 event
    faults = ["drop:0.01", "corrupt:0.01", "garbage:0.005", "corrupt-rx:0.02", "drop-rx:0.005"]
    # realtime: a watchdog that a loaded test machine cannot trip; lockstep: time only moves with commands
    em = emulator(cfg, clock=clock, faults=faults, device=DeviceConfig(watchdog_ms=500 if clock == "realtime" else 5))
    res = hw(cfg, em.url, tmp_path / clock, limits=relaxed(cfg))
    if clock == "lockstep":
        assert res.status == "completed", res.reason
    else:
        assert_completed_or_stopped_by_limits(res)
    s = res.summary
    assert s["crc_errors"] + s["malformed_frames"] > 0
    assert s["lost_frames"] > 0
    assert s["device_rx_errors"] > 0  # our corrupted commands, dropped by the device
    dev = em.stats()["device"]
    # A realtime run on a loaded host may be cut short (limits, fall) after a few hundred frames:
    # 0.01 of 700 frames is "none" once in a thousand runs (seen in CI). Each count is asserted
    # where the frames the device sent make "none at all" a < 1e-5 event (expected >= 12).
    for key, rate in (("injected_tx_drops", 0.01), ("injected_tx_corruptions", 0.01)):
        if clock == "lockstep" or dev["tx_frames"] * rate >= 12:
            assert dev[key] > 0, (key, dev["tx_frames"])
    assert dev["injected_tx_drops"] + dev["injected_tx_corruptions"] > 0
    assert dev["injected_rx_corruptions"] > 0
    if clock == "lockstep":
        assert s["resends"] > 0  # what keeps a lockstep device going past a lost frame
    else:
        assert s["missed_deadlines"] > 0
    assert_rows_kept(tmp_path / clock)


def test_stalled_host_trips_the_device_watchdog(emulator, tmp_path, monkeypatch):
    from frankctl.hardware.link import HostLink

    cfg = hw_config("commands.hops=3")
    # The host stalls for 4 watchdog periods 50 ms into the run (in the first flight, before a
    # starved loop could have moved the leg anywhere); the watchdog is long enough that
    # scheduling on a loaded machine does not trip it first.
    em = emulator(cfg, clock="realtime", device=DeviceConfig(watchdog_ms=500))
    stall_at, stalled = time.perf_counter() + 0.05, []

    def stalling_send(self, *a, _orig=HostLink.send_command, **kw):
        if not stalled and time.perf_counter() > stall_at:
            stalled.append(True)
            time.sleep(2.0)
        return _orig(self, *a, **kw)

    monkeypatch.setattr(HostLink, "send_command", stalling_send)
    res = hw(cfg, em.url, tmp_path / "run", limits=relaxed(cfg))
    assert stalled
    assert res.status == "aborted" and res.summary["end"] == "device_fault", res.reason
    assert "WATCHDOG" in res.reason
    stats = em.stats()
    assert "WATCHDOG" in stats["faults"] and stats["device"]["watchdog_trips"] >= 1
    assert_safe_end(stats)
    tel = rows(tmp_path / "run" / "telemetry.csv")
    after = [t for t in tel if int(t["faults"]) & 1]
    assert after and all(t["i_leg_mA"] == "0" and t["i_hip_mA"] == "0" and int(t["flags"]) & 1 == 0 for t in after)
    assert len(rows(tmp_path / "run" / "steps.csv")) == 0
    assert_rows_kept(tmp_path / "run")
    # latched: only CLEAR_FAULT then ARM would move anything again (tests/hardware/test_hw_link_pty.py)


def test_device_that_stops_answering_ends_the_run(emulator, tmp_path):
    cfg = hw_config("commands.hops=3")
    # watchdog long enough not to trip on scheduling before the stall, short against the stall
    # stalls 50 ms in (the first flight), before a starved host loop could drift into a limit
    em = emulator(cfg, clock="realtime", faults=["stall:0.05,30"], device=DeviceConfig(watchdog_ms=500))
    res = hw(cfg, em.url, tmp_path / "run", limits=relaxed(cfg))
    assert res.status == "aborted" and res.summary["end"] == "no_answer", res.reason
    assert res.summary["disarm_acked"] is False  # sent, but nobody is listening
    assert wait_for(lambda: "WATCHDOG" in em.stats()["faults"])  # the device's own tick zeroes the current
    stats = em.stats()
    assert_safe_end(stats)
    assert_rows_kept(tmp_path / "run")
    assert status(tmp_path / "run")["status"] == "aborted"
    assert float(rows(tmp_path / "run" / "trace.csv")[-1]["t"]) == pytest.approx(0.05, abs=0.01)


def test_disconnect_mid_run(emulator, tmp_path):
    cfg = hw_config("commands.hops=3")
    # Pulled early (in the first flight): on a loaded machine a realtime run that lasts longer
    # may first be stopped by its safety limits (assert_completed_or_stopped_by_limits).
    em = emulator(cfg, clock="realtime", faults=["disconnect:0.1"], device=DeviceConfig(watchdog_ms=500))
    res = hw(cfg, em.url, tmp_path / "run", limits=relaxed(cfg))
    assert res.status == "aborted" and res.summary["end"] == "disconnected", res.reason
    st = status(tmp_path / "run")
    assert st["status"] == "aborted" and "link lost" in st["reason"] and st["hops"] == 0
    assert len(rows(tmp_path / "run" / "steps.csv")) == 0
    # the cable is out: only the device's watchdog can stop the motors
    assert wait_for(lambda: "WATCHDOG" in em.stats()["faults"])
    stats = em.stats()
    assert_safe_end(stats)
    assert_rows_kept(tmp_path / "run")
    assert rows(tmp_path / "run" / "commands.csv")[-1]["kind"] == "close_unsent"  # the write failed


def test_device_reset_mid_run(emulator, tmp_path):
    cfg = hw_config("commands.hops=3")
    em = emulator(cfg, clock="lockstep", faults=["reset:0.6"])
    res = hw(cfg, em.url, tmp_path / "run", **patient(cfg))
    assert res.status == "aborted" and res.summary["end"] == "device_reset", res.reason
    assert res.summary["disarm_acked"] is True
    assert res.summary["seq_discontinuities"] == 1
    assert len(res.steps) == 1 and status(tmp_path / "run")["reason"].startswith("device reset")
    stats = em.stats()
    assert stats["device"]["resets"] == 1
    assert_safe_end(stats)
    assert_rows_kept(tmp_path / "run")


def test_ctrl_c_ends_the_run_safely(emulator, tmp_path):
    # Ctrl-C is a KeyboardInterrupt in run-hardware's main thread; raised here from the hop
    # callback, in process, with a lockstep device that is allowed to be slow. (Through the CLI,
    # on a loaded machine, run-hardware's fixed 250 ms no-answer timeout can end a lockstep run
    # before the signal arrives.)
    cfg = hw_config()
    em = emulator(cfg, clock="lockstep")
    out = tmp_path / "run"

    def interrupt(i, row):
        if i == 1:
            raise KeyboardInterrupt

    res = hw(cfg, em.url, out, on_hop=interrupt, **patient(cfg))
    assert res.status == "interrupted"
    st = status(out)
    assert st["status"] == "interrupted" and st["hops"] == 2 and "interrupted" in st["reason"]
    s = summary(out)
    assert s["disarm_acked"] is True and s["end"] == "interrupted"
    assert len(rows(out / "steps.csv")) == st["hops"]
    assert_rows_kept(out)
    assert_safe_end(em.stats())


def test_protocol_or_firmware_mismatch_refuses_to_arm(emulator, tmp_path):
    cfg = hw_config("commands.hops=1")
    em = emulator(cfg, clock="lockstep", device=DeviceConfig(protocol_major=2))
    res = hw(cfg, em.url, tmp_path / "proto")
    assert res.status == "aborted" and res.summary["end"] == "protocol_mismatch"
    assert "major versions must match" in res.reason and "nothing was armed" in res.reason
    em2 = emulator(cfg, clock="lockstep", device=DeviceConfig(firmware=(1, 2, 0)))
    cfg2 = cfg.model_copy(update={"link": cfg.link.model_copy(update={"min_firmware": "2.0.0"})})
    res2 = hw(cfg2, em2.url, tmp_path / "fw")
    assert res2.status == "aborted" and "older than the required 2.0.0" in res2.reason
    for e in (em, em2):
        stats = e.stats()
        assert stats["device"]["commands_applied"] == 0 and not stats["released"]
        assert "armed" not in [ev["kind"] for ev in stats["events"]]
    assert status(tmp_path / "proto")["status"] == "aborted"


def test_no_arming_without_confirmation(emulator, tmp_path):
    cfg = hw_config("commands.hops=1")
    em = emulator(cfg, clock="lockstep")
    asked = []
    res = hw(cfg, em.url, tmp_path / "no", assume_yes=False, confirm=lambda q: asked.append(q) or False)
    assert res.status == "aborted" and res.summary["end"] == "not_confirmed"
    assert "0x4B4E5246" in asked[0] and "15 A" in asked[0]
    assert "armed" not in [ev["kind"] for ev in em.stats()["events"]]
    res = hw(cfg, em.url, tmp_path / "yes", assume_yes=False, confirm=lambda q: True, **patient(cfg))
    assert res.status == "completed"


def test_current_above_u_max_never_leaves_the_host(emulator, tmp_path):
    cfg = hw_config("commands.hops=1")
    # This device would apply up to 30 A: only the host's clamp keeps the 15 A stance demand at 5 A.
    em = emulator(cfg, clock="lockstep", device=DeviceConfig(u_max_A=30.0, overcurrent_A=32.0))
    res = hw(cfg, em.url, tmp_path / "run", u_max_A=5.0, **patient(cfg))
    assert res.status in ("completed", "fell"), res.reason
    cmds = [c for c in rows(tmp_path / "run" / "commands.csv") if c["kind"] == "control"]
    assert max(abs(float(c["u_leg_req"])) for c in cmds) > 10.0
    assert max(max(abs(int(c["u_leg_mA"])), abs(int(c["u_hip_mA"]))) for c in cmds) == 5000
    assert res.summary["clamped_commands"] > 0
    assert em.stats()["max_abs_current_A"] == 5.0


def test_dry_run_sends_only_zero_current(emulator, tmp_path):
    cfg = hw_config("commands.hops=1")
    em = emulator(cfg, clock="lockstep")
    res = hw(cfg, em.url, tmp_path / "run", dry_run=True, **patient(cfg))
    assert res.status in ("fell", "aborted")  # nothing holds it up
    cmds = rows(tmp_path / "run" / "commands.csv")
    assert cmds and all(c["u_leg_mA"] == "0" and c["u_hip_mA"] == "0" and c["flags"] == "1" for c in cmds)
    assert em.stats()["max_abs_current_A"] == 0.0
    assert json.loads((tmp_path / "run" / "metadata.json").read_text())["hardware"]["dry_run"] is True


def test_consecutive_missed_deadlines_abort(emulator, tmp_path, monkeypatch):
    from frankctl.hardware.link import HostLink

    cfg = hw_config("commands.hops=1")
    em = emulator(cfg, clock="realtime", device=DeviceConfig(watchdog_ms=500))
    slow_after = time.perf_counter() + 0.1

    def slow_send(self, *a, _orig=HostLink.send_command, **kw):
        if time.perf_counter() > slow_after:
            time.sleep(0.0015)  # every command now reaches the device after its next tick
        return _orig(self, *a, **kw)

    monkeypatch.setattr(HostLink, "send_command", slow_send)
    res = hw(cfg, em.url, tmp_path / "run", limits=relaxed(cfg, 5), horizon=0)
    assert res.status == "aborted" and res.summary["end"] == "missed_deadlines", res.reason
    assert res.summary["max_consecutive_missed"] == 5
    # the message says what to try and what latency it saw
    assert "--horizon" in res.reason and "--rt-priority" in res.reason and "latency p99" in res.reason
    assert_safe_end(em.stats())
    assert_rows_kept(tmp_path / "run")


def test_late_host_is_covered_by_the_horizon(emulator, tmp_path, monkeypatch):
    """The same late host as above with a command horizon: every late tick runs on the host's
    prediction, nothing aborts, and the summary counts the ticks played from the horizon."""
    from frankctl.hardware.link import HostLink

    cfg = hw_config("commands.hops=1")
    em = emulator(cfg, clock="realtime", device=DeviceConfig(watchdog_ms=500))
    slow_after = time.perf_counter() + 0.1

    def slow_send(self, *a, _orig=HostLink.send_command, **kw):
        if time.perf_counter() > slow_after:
            time.sleep(0.0015)
        return _orig(self, *a, **kw)

    monkeypatch.setattr(HostLink, "send_command", slow_send)
    res = hw(cfg, em.url, tmp_path / "run", limits=relaxed(cfg, 5), horizon=25)
    sm, st = res.summary, em.stats()
    # A busy machine can still leave the host further behind than the whole horizon (25 ticks):
    # one stall longer than it, or, every command here being 1.5 ms late, a lag that builds up
    # over shorter gaps (seen at load 3 with the longest gap 7.9 ms); only then, the horizon
    # exhausted and the device holding its last entry (what `horizon_held_ticks` counts), may the
    # run end on missed deadlines (limit 5 in a row). Every hop ran on a late link (most ticks
    # missed, covered): that is not a plain "completed" (issue 26), it is the degraded status.
    assert (res.status == "completed_degraded" and "of deadlines missed" in res.reason) or (
        sm["end"] == "missed_deadlines" and sm["horizon_held_ticks"] >= 5), res.reason
    assert sm["horizon_ticks_played"] + sm["horizon_held_ticks"] == sm["missed_deadlines"]
    if sm["end"] != "missed_deadlines":  # (cut short by the machine, a run may end before 20)
        assert sm["missed_deadlines"] > 20 and sm["horizon_ticks_played"] > 20
    assert sm["horizon_max_run"] >= 1 and sm["horizon"] == 25
    # The device's own count of ticks played from a horizon: every tick the host counted as played
    # was, and the rest are ticks whose TELEMETRY the host never logged (the last ones, while it
    # closes; more of them the busier the machine), so the counts agree up to those, exactly.
    dev = st["device"]
    unseen = dev["ticks"] - sm["device_ticks"]
    assert 0 <= dev["horizon_ticks"] - sm["horizon_ticks_played"] <= unseen, (dev, sm["device_ticks"])


def test_a_host_descheduled_past_the_no_answer_guard_asks_again_before_giving_up(emulator, tmp_path, monkeypatch):
    """Lockstep, where time moves only with commands: a host that was not running for longer than
    its no-answer guard (0.25 s; a loaded machine, seen at load 7 as "no telemetry from the device
    for 1019 ms") wakes past the guard with the device's answer to a lost command still owed. It
    resends before it gives up, and the run completes. A device that stays silent still ends the
    run (test_device_that_stops_answering_ends_the_run)."""
    from frankctl.hardware.link import HostLink

    cfg = hw_config("commands.hops=1")
    em = emulator(cfg, clock="lockstep", faults=["drop:0.02"], device=DeviceConfig(watchdog_ms=5))
    stalls = []
    orig = HostLink.poll_telemetry_all

    def starved(self, timeout_s):
        out = orig(self, timeout_s)
        if not out and not stalls:  # the first wait that finds nothing: a lost frame
            stalls.append(timeout_s)
            time.sleep(0.6)  # the host descheduled past the guard, nothing read meanwhile
        return out

    monkeypatch.setattr(HostLink, "poll_telemetry_all", starved)
    res = hw(cfg, em.url, tmp_path / "run", limits=relaxed(cfg))
    assert stalls, "no frame was lost: the stall was never exercised"
    assert res.status == "completed", res.reason
    assert res.summary["resends"] > 0
