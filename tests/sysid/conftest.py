"""Synthetic identification cases: excitation runs of a robot whose parameters are Table I
perturbed by 10-30 %, logged through the configured encoders (noise and quantisation)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from frankctl.params import load_params
from frankctl.sysid.excite import ExciteConfig, run_excitation
from frankctl.sysid.fit import FitOptions, fit
from frankctl.sysid.logs import load_excite_config, read_log, write_excite_run

REPO = Path(__file__).resolve().parents[2]
EXCITE = REPO / "configs" / "sysid_excite.yaml"
FRANK = REPO / "configs" / "frank.yaml"
FIT = ["k", "gamma", "b1", "f1", "b2", "f2", "b3"]


def truth_scale(seed: int) -> dict[str, float]:
    """Factors on Table I: each fitted parameter off by 10-30 %, either way."""
    rng = np.random.default_rng(1000 + seed)
    return {n: float(1.0 + rng.choice([-1.0, 1.0]) * rng.uniform(0.10, 0.30)) for n in FIT}


def scale_overrides(scale: dict[str, float]) -> list[str]:
    return [f"plant.scale.{n}={v!r}" for n, v in scale.items()]


def excite_run(out: Path, seed: int, extra: list[str] | None = None) -> tuple[Path, dict[str, float]]:
    scale = truth_scale(seed)
    cfg = load_excite_config(EXCITE, scale_overrides(scale) + list(extra or []), seed=seed)
    path = write_excite_run(out, cfg, run_excitation(cfg), [], ["pytest"])
    return path, scale


def excite_custom(out: Path, episodes: list[dict], seed: int = 0, scale: dict | None = None,
                  sensors: dict | None = None) -> Path:
    cfg = load_excite_config(EXCITE, seed=seed)
    data = cfg.model_dump()
    data.update(episodes=episodes, plant={"scale": scale or {}})
    if sensors is not None:
        data["sensors"] = sensors
    cfg = ExciteConfig.model_validate(data)
    return write_excite_run(out, cfg, run_excitation(cfg), [], ["pytest"])


@pytest.fixture(scope="session")
def prior():
    return load_params(FRANK)


@pytest.fixture(scope="session")
def case0(tmp_path_factory):
    """The default synthetic case: configs/sysid_excite.yaml on a perturbed robot, seed 0."""
    return excite_run(tmp_path_factory.mktemp("sysid") / "case0", seed=0)


@pytest.fixture(scope="session")
def fit0(case0, prior):
    run_dir, scale = case0
    return fit([read_log(run_dir).arrays], prior, FIT, FitOptions()), prior.scaled(scale)
