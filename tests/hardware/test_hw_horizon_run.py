"""The host's command horizon in a lockstep run: its predictions against the currents the host
really sends a few ticks later (computed from the emulated plant's samples, a separate
integration of the model), and the wire carrying them."""
from __future__ import annotations

import numpy as np

from frankctl.hardware.robot import HardwareRobot
from frankctl.layout import E_PHASE

from .test_hw_run import hw, hw_config, patient, rows


def test_horizon_predicts_the_next_commands(emulator, tmp_path, monkeypatch):
    cfg = hw_config("commands.hops=2")
    preds = []  # (tick index, phase, entries [A])
    orig = HardwareRobot._predict

    def spy(self, est, ref, cg, p, u_leg, u_hip):
        h = orig(self, est, ref, cg, p, u_leg, u_hip)
        preds.append((len(self.latencies_s), int(est[E_PHASE]), None if h is None else h.copy()))
        return h

    monkeypatch.setattr(HardwareRobot, "_predict", spy)
    em = emulator(cfg, clock="lockstep")
    res = hw(cfg, em.url, tmp_path / "hw", horizon=25, **patient(cfg))
    assert res.status == "completed", res.reason
    sent = np.array([(int(c["u_leg_mA"]), int(c["u_hip_mA"])) for c in rows(tmp_path / "hw" / "commands.csv")
                     if c["kind"] == "control"]) / 1000.0
    assert len(preds) == len(sent)
    # every command carried the full horizon: the roll goes through touch-down, take-off and apex
    assert all(h is not None and len(h) == 25 for _, _, h in preds)
    err = {1: [], 5: [], 25: []}
    for k, _, h in preds:
        for j in err:
            if k + j < len(sent):
                err[j].append(np.abs(h[j - 1] - sent[k + j]).max())
    worst = {j: max(v) for j, v in err.items()}
    p99 = {j: float(np.percentile(v, 99)) for j, v in err.items()}
    # The entries are what the host sends later but for the plant's finer integration (2 RK4
    # substeps against the host's 1), the estimator's corrections and contact timing (a contact
    # seen a tick apart, a touch-down re-plan). Measured on this config, seed 0, p99 of the
    # worst channel: 1 tick ahead 0.006 A, 5 ticks 0.11 A, 25 ticks 0.47 A; max 1.7 A, at a
    # contact change. Bounds about 3x that.
    print(f"horizon prediction error p99 [A] by ticks ahead: {p99}; max {max(worst.values()):.3f} A")
    assert p99[1] <= 0.02 and p99[5] <= 0.35 and p99[25] <= 1.5 and max(worst.values()) <= 5.0, (p99, worst)


def test_horizon_negotiated_with_the_device(emulator, tmp_path):
    """A 1.1 host against a 1.0 device sends no entries; against a 1.1 device that stores 10,
    10. Both runs complete and match in lockstep (the horizon is never played there)."""
    from frankctl.hardware.device import DeviceConfig

    cfg = hw_config("commands.hops=1")
    got = {}
    for name, dev in (("v10", DeviceConfig(protocol_minor=0)), ("h10", DeviceConfig(horizon_max=10))):
        em = emulator(cfg, clock="lockstep", device=dev)
        res = hw(cfg, em.url, tmp_path / name, horizon=40, **patient(cfg))
        assert res.status == "completed", res.reason
        got[name] = res
    assert got["v10"].summary["horizon"] == 0 and got["v10"].summary["horizon_mean_sent"] == 0
    assert got["v10"].summary["device"]["protocol"] == "1.0"
    assert got["h10"].summary["horizon"] == 10 and got["h10"].summary["horizon_mean_sent"] == 10
    assert got["h10"].summary["device"]["horizon_max"] == 10
    a, b = rows(tmp_path / "v10" / "steps.csv"), rows(tmp_path / "h10" / "steps.csv")
    strip = lambda rs: [{k: v for k, v in r.items() if not k.endswith("_ms")} for r in rs]  # noqa: E731
    assert strip(a) == strip(b)
