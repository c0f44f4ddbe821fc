"""Sweeps on a LocalCluster: same results as one-by-one runs, resume, failures, CLI, report."""
from __future__ import annotations

import json
import sys

import cloudpickle
import pytest
import typer
from typer.testing import CliRunner

from frankctl.cli.sweep_cmd import sweep_command
from frankctl.userfiles import ConfigError
from frankctl.experiments.simulate import run_simulation
from frankctl.sweep.run import (PointTask, points_csv_text, read_points, run_point, run_sweep,
                                point_row)
from frankctl.sweep.spec import load_sweep

from .conftest import SMALL, write_sweep

# Injected runners below are pickled by value: the workers cannot import this test module.
cloudpickle.register_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """points.csv of the small sweep computed one point at a time, in this process."""
    path = write_sweep(tmp_path_factory.mktemp("ref"), **SMALL)
    plan = load_sweep(path)
    rows = [point_row(p.index, run_simulation(cfg, write=False).summary)
            for p, cfg in zip(plan.points, plan.configs)]
    return points_csv_text(plan, rows)


def test_matches_one_by_one(client, small_sweep, tmp_path, reference):
    plan = load_sweep(small_sweep)
    res = run_sweep(plan, tmp_path / "sw", client=client)
    assert res.complete and sorted(res.ran) == [0, 1, 2, 3]
    text = (tmp_path / "sw" / "points.csv").read_text()
    assert text == reference
    statuses = {r["plant.scale.m_s"]: r["status"] for r in res.rows}
    assert statuses == {"1.0": "completed", "3.0": "fell"}
    meta = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert meta["n_points"] == 4 and meta["sessions"][-1]["complete"]


class Stop(KeyboardInterrupt):
    pass


def test_interrupted_sweep_resumes_without_redoing(client, small_sweep, tmp_path, reference):
    plan = load_sweep(small_sweep)
    out = tmp_path / "sw"
    first: list[str] = []

    def interrupt_after_two(row):
        first.append(row["point"])
        if len(first) == 2:
            raise Stop()

    with pytest.raises(Stop):
        run_sweep(plan, out, client=client, on_point=interrupt_after_two)
    _, rows = read_points(out)
    assert [r["point"] for r in rows] == first
    with open(out / "points.csv", "a") as fh:  # a hard kill mid-row leaves a torn line
        fh.write("3,1.0,1,compl")

    with pytest.raises(FileExistsError):
        run_sweep(plan, out, client=client)  # never continued without asking
    second: list[str] = []
    res = run_sweep(plan, out, client=client, resume=True, on_point=lambda r: second.append(r["point"]))
    assert res.skipped == 2
    assert sorted(first + second) == ["0", "1", "2", "3"]  # nothing twice
    assert (out / "points.csv").read_text() == reference

    again = run_sweep(plan, out, client=client, resume=True)
    assert again.ran == [] and again.complete


def test_resume_refuses_a_different_sweep(client, small_sweep, tmp_path):
    out = tmp_path / "sw"
    run_sweep(load_sweep(small_sweep), out, client=client)
    other = load_sweep(write_sweep(tmp_path, name="other.yaml", **{**SMALL, "seeds": [0, 2]}))
    with pytest.raises(ConfigError, match="different sweep"):
        run_sweep(other, out, client=client, resume=True)


def fail_point_2(task: PointTask) -> dict:
    if task.point == 2:
        raise RuntimeError("injected failure")
    return run_point(task)


def test_failing_point_is_recorded_and_sweep_goes_on(client, small_sweep, tmp_path):
    plan = load_sweep(small_sweep)
    out = tmp_path / "sw"
    res = run_sweep(plan, out, client=client, runner=fail_point_2, run_dirs=True)
    assert res.complete
    by_point = {r["point"]: r for r in res.rows}
    assert by_point["2"]["status"] == "error"
    assert "RuntimeError: injected failure" in by_point["2"]["error"]
    assert by_point["2"]["run_dir"] == ""
    for p in ("0", "1", "3"):
        assert by_point[p]["status"] in ("completed", "fell") and by_point[p]["error"] == ""
        assert (out / by_point[p]["run_dir"] / "summary.json").exists()
        assert not (out / by_point[p]["run_dir"] / "trace.csv").exists()

    res = run_sweep(plan, out, client=client, resume=True, retry_failed=True, run_dirs=True)
    assert res.ran == [2]
    assert {r["status"] for r in res.rows} <= {"completed", "fell"}


def test_run_point_turns_an_exception_into_an_error_row(small_sweep):
    plan = load_sweep(small_sweep)
    cfg = plan.configs[0]
    # past validation on purpose: a plant whose leg centre of mass lies beyond the leg
    bad = cfg.model_copy(update={"plant": cfg.plant.model_copy(update={"scale": {"d_l": 3.0}})})
    row = run_point(PointTask(0, bad, ()))
    assert row["status"] == "error" and "d_l" in row["error"] and row["hops"] == 0


def test_cli_end_to_end_and_report(small_sweep, tmp_path):
    from frankctl.report.sweep_figures import sweep_report

    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    app.command("sweep")(sweep_command)
    app.callback()(lambda: None)
    out = tmp_path / "sw"
    res = CliRunner().invoke(app, ["sweep", str(small_sweep), "--out", str(out), "--workers", "1", "-q"])
    assert res.exit_code == 0, res.output
    assert "4/4 points" in res.output
    res = CliRunner().invoke(app, ["sweep", str(small_sweep), "--out", str(out)])
    assert res.exit_code == 2 and "--resume" in res.output
    res = CliRunner().invoke(app, ["sweep", str(small_sweep), "--out", str(out), "--resume", "-q"])
    assert res.exit_code == 0 and "nothing to run" in res.output

    figs = sweep_report(out, tmp_path / "report")
    names = {p.name for p in figs}
    assert "sweep_apex_error_pct_mean_vs_axes.png" in names
    # m_s x 3 falls at hop 0 and the seed changes nothing without noise: the completed points share
    # one apex error, which is said on the page rather than drawn as a one-colour heatmap
    assert "sweep_apex_error_pct_mean_heatmap_plant.scale.m_s__seed.png" not in names
    assert all(p.stat().st_size > 1000 for p in figs)
    # and through `frankctl report`, which recognises a sweep directory
    from frankctl.cli.main import app as main_app
    res = CliRunner().invoke(main_app, ["report", str(out), "--out", str(tmp_path / "rep2")])
    assert res.exit_code == 0 and "sweep report" in res.output, res.output
    assert (tmp_path / "rep2" / "sweep_apex_error_pct_mean_vs_axes.png").stat().st_size > 1000


def test_existing_scheduler_by_address(client, small_sweep, tmp_path, reference):
    # The fixture's cluster stands in for a remote one: run_sweep gets only its address.
    res = run_sweep(load_sweep(small_sweep), tmp_path / "sw", scheduler=client.scheduler.address)
    assert res.complete and res.workers == 2
    assert (tmp_path / "sw" / "points.csv").read_text() == reference


def test_cli_bad_scheduler_address(small_sweep, tmp_path):
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    app.command("sweep")(sweep_command)
    app.callback()(lambda: None)
    res = CliRunner().invoke(app, ["sweep", str(small_sweep), "--out", str(tmp_path / "sw"),
                                   "--scheduler", "no-port-here", "-q"])
    # refused before anything is created (issue 28): the address is checked first
    assert res.exit_code == 2 and "--scheduler no-port-here: not a scheduler address" in res.output
    assert not (tmp_path / "sw").exists()


def test_report_compares_sweeps_side_by_side(client, small_sweep, tmp_path):
    """`frankctl report SWEEP SWEEP`: one distribution figure per common metric, p50/p95/max per sweep."""
    import csv

    from frankctl.cli.main import app as main_app

    import yaml

    specs = []
    for name, extra in (("with_rls", []), ("no_adaptation", ["adaptation.kind=none"])):
        data = yaml.safe_load(small_sweep.read_text())
        data.update(name=name, set=data["set"] + extra)
        specs.append(tmp_path / f"{name}.yaml")
        specs[-1].write_text(yaml.safe_dump(data))
    dirs = []
    for spec, name in zip(specs, ("a", "b")):
        run_sweep(load_sweep(spec), tmp_path / name, client=client)
        dirs.append(str(tmp_path / name))
    res = CliRunner().invoke(main_app, ["report", *dirs, "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0 and "sweep comparison of 2 sweeps" in res.output, res.output
    rows = list(csv.DictReader(open(tmp_path / "cmp" / "comparison.csv")))
    assert {r["metric"] for r in rows} == {"apex_error_pct_mean", "L_rms_mm_mean"}
    assert [r["sweep"] for r in rows if r["metric"] == "L_rms_mm_mean"] == ["a", "b"]  # by directory
    # p50 over the completed points of points.csv, recomputed here
    pts = [r for r in csv.DictReader(open(tmp_path / "a" / "points.csv")) if r["status"].startswith("completed")]
    want = sorted(float(r["L_rms_mm_mean"]) for r in pts)
    got = next(float(r["p50"]) for r in rows if r["metric"] == "L_rms_mm_mean" and r["sweep"] == "a")
    assert got == pytest.approx(float(__import__("numpy").median(want)))
    assert (tmp_path / "cmp" / "compare_L_rms_mm_mean.png").stat().st_size > 1000
    # a run directory among sweeps is refused, not mixed in
    res = CliRunner().invoke(main_app, ["report", dirs[0], str(tmp_path), "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "not a sweep directory" in res.output


def test_batched_points_give_the_same_points_csv(client, small_sweep, tmp_path, reference):
    from frankctl.sweep.run import batch_size

    plan = load_sweep(small_sweep)
    for nb in (3, 4):  # a batch split across workers, and all points in one task
        res = run_sweep(plan, tmp_path / f"b{nb}", client=client, batch=nb)
        assert res.complete and sorted(res.ran) == [0, 1, 2, 3]
        assert (tmp_path / f"b{nb}" / "points.csv").read_text() == reference
    assert batch_size(4, 2) == 1 and batch_size(240, 2) == 16 and batch_size(40, 2) == 5


def test_a_failing_point_in_a_batch_fails_alone(client, small_sweep, tmp_path):
    plan = load_sweep(small_sweep)
    res = run_sweep(plan, tmp_path / "sw", client=client, runner=fail_point_2, batch=4)
    by_point = {r["point"]: r for r in res.rows}
    assert by_point["2"]["status"] == "error" and "injected failure" in by_point["2"]["error"]
    assert all(by_point[p]["status"] in ("completed", "fell") for p in ("0", "1", "3"))
