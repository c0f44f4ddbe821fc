"""A small sweep (2 plant masses x 2 seeds, 3 hops) and one LocalCluster shared by the tests."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
BASE = ROOT / "configs" / "apex_height.yaml"


def write_sweep(tmp: Path, name: str = "small.yaml", **spec) -> Path:
    data = {"base": str(BASE), "set": ["commands.hops=3"]}
    data.update(spec)
    path = tmp / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# m_s x3 makes the plant far heavier than the controller's model: it falls in its second hop,
# an ordinary "fell" row among completed ones.
SMALL = {"grid": {"plant.scale.m_s": [1.0, 3.0]}, "seeds": [0, 1],
         "metrics": ["apex_error_pct_mean", "L_rms_mm_mean"]}


@pytest.fixture(scope="session")
def client():
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    cl = Client(cluster)
    yield cl
    cl.close()
    cluster.close()


@pytest.fixture
def small_sweep(tmp_path) -> Path:
    return write_sweep(tmp_path, **SMALL)
