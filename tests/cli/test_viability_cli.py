"""`frankctl viability CONFIG` (issue 25): its files, figure and bad-input lines."""
import numpy as np
import pytest
from typer.testing import CliRunner

from frankctl.cli.main import app
from tests.conftest import CONFIGS

runner = CliRunner()
SMALL = ["--set", "viability.h_apex.n=6", "--set", "viability.xdot.n=5", "--set", "viability.theta_td_deg.n=8",
         "--set", "viability.dE_J.n=3"]


def test_viability_writes_the_map_and_its_figure(tmp_path):
    out = tmp_path / "v"
    r = runner.invoke(app, ["viability", str(CONFIGS / "viability.yaml"), "--out", str(out), *SMALL])
    assert r.exit_code == 0, r.output
    d = np.load(out / "viability.npz")
    assert d["Q_V_0"].shape == (6, 5, 8, 3) and d["S_V_0"].shape == (6, 5)
    assert np.array_equal(d["S_V_0"], d["Q_V_0"].any(axis=(2, 3)))
    # a viable pair's next state is a viable state's neighbour: here, inside the grid
    assert np.all(np.isfinite(d["next_h_0"][d["Q_V_0"]]))
    rows = (out / "viability.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 6 * 5
    assert (out / "viability.png").stat().st_size > 10_000
    assert "apex states viable" in r.output


def test_a_step_up_leaves_fewer_viable_states_than_flat(tmp_path):
    out = tmp_path / "v"
    r = runner.invoke(app, ["viability", str(CONFIGS / "viability.yaml"), "--out", str(out), "--no-figure", *SMALL,
                            "--set", "viability.steps=[0.0,0.1]"])
    assert r.exit_code == 0, r.output
    d = np.load(out / "viability.npz")
    assert d["S_V_1"].sum() < d["S_V_0"].sum()


@pytest.mark.parametrize("override, key", [
    ("viability.h_apex.n=0", "viability.h_apex.n"),
    ("viability.model=walker", "viability.model"),
    ("viability.steps=[3]", "viability.steps.0"),
    ("viability.xdot.hi=0.0", "viability.xdot"),
    ("viability.h_apex.n=2000", "viability.h_apex.n"),
])
def test_bad_viability_config_exits_2_naming_the_key(tmp_path, override, key):
    r = runner.invoke(app, ["viability", str(CONFIGS / "viability.yaml"), "--out", str(tmp_path / "v"),
                            "--set", override])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and key in lines[0], r.output


def test_frank_template_figures_of_docs_terrain_md(tmp_path):
    # docs/terrain.md: flat 100/100 states and 3224 pairs viable, +5 cm 87/100 and 2364, -5 cm
    # 100/100 and 2705 (frankctl viability configs/viability.yaml with h_apex.n=10, xdot.n=10)
    out = tmp_path / "v"
    r = runner.invoke(app, ["viability", str(CONFIGS / "viability.yaml"), "--out", str(out), "--no-figure",
                            "--set", "viability.h_apex.n=10", "--set", "viability.xdot.n=10"])
    assert r.exit_code == 0, r.output
    d = np.load(out / "viability.npz")
    assert [int(d[f"S_V_{k}"].sum()) for k in range(3)] == [100, 87, 100]
    assert [int(d[f"Q_V_{k}"].sum()) for k in range(3)] == [3224, 2364, 2705]
