"""How far a lockstep run-hardware run is from simulate, sample for sample (docs/mujoco.md, "The
lockstep replay with rule 4 on").

    python tools/replay_gap.py                    # the replay test's noisy config, rule 4 on
    python tools/replay_gap.py --per-call-noise   # the simulator's previous rule: a noise block per return
    python tools/replay_gap.py --set planner.replan_settled_s=0

The config is tests/hardware/test_hw_run.py::test_lockstep_replays_the_simulators_sensor_noise's
(configs/apex_height.yaml, 3 hops, sensor noise, an alpha-beta filter, a mismatched plant, rough
ground), run by `simulate` and by `run-hardware` against an in-process lockstep emulator (the
Python device). Prints, per sample channel, the largest difference between the two trace.csv
files and the time of the first sample where they differ by more than 5e-5 (the noise is 2e-4
to 3e-4), then per hop the planned touch-down angle and take-off speed of both.
"""
from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from frankctl.config.load import load_experiment  # noqa: E402
from frankctl.experiments.hardware import HardwareOptions, run_hardware  # noqa: E402
from frankctl.experiments.simulate import run_simulation  # noqa: E402
from frankctl.hardware.emulator import Emulator  # noqa: E402
from frankctl.hardware.safety import SafetyLimits  # noqa: E402
from frankctl.sim.robot import SimRobot  # noqa: E402

NOISY = ["commands.hops=3", "seed=3", "sensors.theta.noise_std=2e-4", "sensors.L.noise_std=5e-5",
         "sensors.La.noise_std=5e-5", "sensors.x.noise_std=3e-4", "sensors.y.noise_std=3e-4",
         "estimator.kind=alpha_beta", "estimator.alpha=0.5", "estimator.beta=0.08", "plant.scale.k=1.04",
         "plant.scale.m_s=0.97", "ground.kind=random", "ground.std=0.01"]
CHANNELS = ("m_theta", "m_L", "m_La", "m_x", "m_y")
PARTED = 5e-5


def per_call_noise() -> None:
    """SimRobot as it drew noise before: a fresh block at every return of its tick loop."""
    advance = SimRobot.advance

    def patched(self, ctrl, step):
        out = advance(self, ctrl, step)
        self._noise_row = 0
        return out

    SimRobot.advance = patched


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], help="a further dotted.key=value")
    ap.add_argument("--per-call-noise", action="store_true", help="the simulator's previous noise rule")
    args = ap.parse_args()
    if args.per_call_noise:
        per_call_noise()
    # the link has no sample before it is armed, so both start from the nominal release
    del SimRobot.first_sample
    cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml", NOISY + args.set)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        sim = run_simulation(cfg, out=out / "sim")
        em = Emulator(cfg, clock="lockstep").__enter__()
        try:
            res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(
                out=out / "hw", assume_yes=True, robot_options={"resend_after_s": 10.0, "no_answer_s": 60.0},
                limits=SafetyLimits.from_params(cfg.robot, max_missed_deadlines=10**9)))
        finally:
            em.stop()
        ta = np.genfromtxt(out / "hw" / "trace.csv", delimiter=",", names=True)
        tb = np.genfromtxt(out / "sim" / "trace.csv", delimiter=",", names=True)
        steps_hw = list(csv.DictReader(open(out / "hw" / "steps.csv")))
        steps_sim = list(csv.DictReader(open(out / "sim" / "steps.csv")))
    print(f"planner.replan_settled_s = {cfg.planner.replan_settled_s} s; status: run-hardware {res.status}, "
          f"simulate {sim.summary['status']}")
    n = min(len(ta), len(tb))
    for c in CHANNELS:
        d = np.abs(ta[c][:n] - tb[c][:n])
        parted = np.nonzero(d > PARTED)[0]
        when = f"apart from t = {tb['t'][parted[0]]:.3f} s" if len(parted) else f"never more than {PARTED:g} apart"
        print(f"  {c:8s} largest difference {d.max():.2g}, {when}")
    for a, b in zip(steps_hw, steps_sim):
        print(f"  hop {a['step']}: theta_td_cmd {float(a['theta_td_cmd']):+.7f} / {float(b['theta_td_cmd']):+.7f} rad, "
              f"ld_to_des {float(a['ld_to_des']):.7f} / {float(b['ld_to_des']):.7f} m/s (run-hardware / simulate)")


if __name__ == "__main__":
    main()
