"""`sysid excite --port`: the excitation over HostLink against the lockstep emulator on a real pty;
the run directory reads back through the fit's log reader and the fit recovers gamma and k."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from frankctl.config.load import load_experiment
from frankctl.hardware.emulator import Emulator
from frankctl.experiments.excite_link import check_hardware_config, run_excite_hardware
from frankctl.params import load_params
from frankctl.sysid.errors import SysidError
from frankctl.sysid.excite import ExciteConfig
from frankctl.sysid.fit import FitOptions, fit
from frankctl.sysid.logs import load_excite_config, read_log

REPO = Path(__file__).resolve().parents[2]
TRUTH = {"k": 1.15, "gamma": 0.9}
SENSORS = ["sensors.theta.noise_std=5e-5", "sensors.L.noise_std=1e-5", "sensors.La.noise_std=2e-6",
           "sensors.x.noise_std=1e-4", "sensors.y.noise_std=1e-4"]


def emulator_config():
    """The simulated FRANK behind the emulator: held at rest, leg vertical, SEA at the drop set-point,
    released by the first command; k and gamma off Table I (which the host does not know)."""
    over = ["initial.y_apex=0.64", "initial.xdot=0.0", "touchdown.theta0_deg=0.0", "controller.La_flight=0.05",
            "sim.stance_max_s=100", "sim.flight_max_s=100"] + [f"plant.scale.{k}={v}" for k, v in TRUTH.items()]
    return load_experiment(REPO / "configs" / "apex_height.yaml", over + SENSORS)[0]


def drops_config(n: int = 3, duration: float = 1.0) -> ExciteConfig:
    cfg = load_excite_config(REPO / "configs" / "sysid_excite.yaml", seed=4)
    data = cfg.model_dump()
    drop = next(e for e in data["episodes"] if e["kind"] == "drop")
    data["episodes"] = [drop | {"repeat": n, "duration_s": duration}]
    return ExciteConfig.model_validate(data)


def test_excite_over_pty_lockstep_fits_gamma_and_k(tmp_path):
    cfg = drops_config()
    with Emulator(emulator_config(), clock="lockstep") as em:
        assert em.url.startswith("/dev/pts/")
        hw = run_excite_hardware(cfg, em.url, assume_yes=True, out=tmp_path / "run", argv=["pytest"])
        stats = em.stats()
    assert hw.status == "completed", hw.reason
    run = hw.run_dir
    assert {"config.yaml", "metadata.json", "trace.csv", "telemetry.csv", "commands.csv", "summary.json",
            "status.json"} <= {f.name for f in run.iterdir()}
    assert json.loads((run / "status.json").read_text())["status"] == "completed"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["disarm_acked"] is True and summary["missed_deadlines"] == 0
    assert [e["ended"] for e in summary["episodes"]] == ["completed"] * 3
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["hardware"]["device"]["tick_rate_hz"] == 1000
    # the robot stopped with zero current and disarmed
    assert not stats["armed"] and stats["setpoint_mA"] == [0, 0]
    with open(run / "commands.csv") as fh:
        cmds = list(csv.DictReader(fh))
    assert cmds[-1]["kind"] == "close" and cmds[-1]["u_leg_mA"] == "0" and cmds[-1]["u_hip_mA"] == "0"
    header = (run / "trace.csv").read_text().splitlines()[0].split(",")
    for c in ("t", "step", "m_theta", "m_L", "m_La", "m_x", "m_y", "m_contact", "u_leg", "u_hip", "held"):
        assert c in header
    log = read_log(run)
    a = log.arrays
    assert len(a.t) == 3000 and a.held.max() == 0 and sorted(set(a.step)) == [0, 1, 2]
    assert a.contact.max() == 1 and a.contact.min() == 0  # it landed and bounced
    prior = load_params(REPO / "configs" / "frank.yaml")
    res = fit([a], prior, ["k", "gamma"], FitOptions())
    est = {r.name: r.estimate for r in res.table}
    for name, factor in TRUTH.items():
        truth = getattr(prior, name) * factor
        assert est[name] == pytest.approx(truth, rel=0.03), (name, est[name], truth)


def test_bench_needs_a_clamp_statement_and_no_plant_scale():
    cfg = load_excite_config(REPO / "configs" / "sysid_excite.yaml")
    with pytest.raises(SysidError, match="--bench-clamped"):
        check_hardware_config(cfg, bench_clamped=False)
    check_hardware_config(cfg, bench_clamped=True)
    scaled = load_excite_config(REPO / "configs" / "sysid_excite.yaml", ["plant.scale.k=1.1"])
    with pytest.raises(SysidError, match="plant.scale"):
        check_hardware_config(scaled, bench_clamped=True)
