"""The terrain figure of a foothold run (frankctl/report/terrain_figures.py), on a real run."""
import numpy as np
import pytest
from typer.testing import CliRunner

from frankctl.cli.main import app
from frankctl.report import make_report
from frankctl.report.canvas import Skip, style
from frankctl.report.rundir import load_run
from frankctl.report.terrain_figures import run_terrain, terrain_footholds
from tests.experiments.test_foothold import COURSE

runner = CliRunner()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("terrain_fig")
    cfg = tmp / "course.yaml"
    cfg.write_text(COURSE)
    out = tmp / "run"
    r = runner.invoke(app, ["simulate", str(cfg), "-q", "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out


def test_the_figure_draws_the_run_s_terrain_footholds_and_hip_path(run_dir):
    run = load_run(run_dir)
    seg = run_terrain(run)
    assert seg[1].tolist() == pytest.approx([0.30, 0.36, -0.02, -0.02])  # COURSE's first stone
    with style("screen"):
        fig = terrain_footholds(run)
    top, bottom = fig.axes[0], fig.axes[1]
    lines = {ln.get_label(): ln for ln in top.get_lines()}
    # the planned footholds are the stones' centres, on their tops
    planned = lines["planned foothold"]
    assert planned.get_xdata().tolist() == pytest.approx([0.33, 0.55, 0.77])
    assert planned.get_ydata().tolist() == pytest.approx([-0.02, 0.02, 0.0])
    achieved = lines["achieved foothold"]
    assert np.abs(np.asarray(achieved.get_xdata())[1:] - [0.33, 0.55, 0.77]).max() < 0.5e-3
    hip = lines["hip path (plant)"]
    assert np.asarray(hip.get_ydata()).max() > 0.6  # the trace's hip, apexes above L0
    assert "3/3 footholds on their stone" in fig._suptitle.get_text()
    assert "[mm]" in bottom.get_ylabel() and "[m]" in top.get_ylabel()


def test_the_report_has_the_terrain_figure_and_other_runs_say_nothing_of_it(run_dir, tmp_path, make_run):
    report = make_report([run_dir], tmp_path / "rep", animate=False)
    assert "terrain_footholds" in [f.key for f in report.figures]
    other = make_run()  # an apex-height run: no foothold columns, no terrain
    with pytest.raises(Skip):
        terrain_footholds(load_run(other))
    plain = make_report([other], tmp_path / "rep2", animate=False)
    assert "terrain_footholds" not in [f.key for f in plain.figures]
    assert not any("Terrain" in s for s in plain.skipped + plain.warnings)
