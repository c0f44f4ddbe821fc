"""Shared fixtures: the shipped configs, loaded through the same path as the CLI."""
from pathlib import Path

import pytest

from frankctl.config.load import load_experiment

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


@pytest.fixture(scope="session")
def configs_dir() -> Path:
    return CONFIGS


def load(name: str, *overrides: str):
    cfg, _ = load_experiment(CONFIGS / name, list(overrides))
    return cfg
