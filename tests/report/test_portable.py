"""A report carries no absolute paths: it is moved, mailed and opened on other machines."""

from frankctl.experiments.simulate import run_simulation
from frankctl.report import make_report
from tests.conftest import load


def test_report_has_no_absolute_paths(tmp_path):
    run_dir = tmp_path / "runs" / "nominal"
    run_simulation(load("apex_height.yaml", "commands.hops=2"), out=run_dir, trace=False,
                   argv=["frankctl", "simulate", "configs/apex_height.yaml", "--out", str(run_dir)])
    res = make_report([run_dir], tmp_path / "report", animate=False, fmt="png")  # the page and table are what is read
    for name in ("report.html", "report.csv"):
        text = (tmp_path / "report" / name).read_text(encoding="utf-8")
        assert str(tmp_path) not in text and "file://" not in text, name
    assert "../runs/nominal" in res.html.read_text(encoding="utf-8")
