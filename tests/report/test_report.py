"""The report package end to end on synthetic run directories (see conftest.write_run)."""
from __future__ import annotations

import csv
import json
import math
import statistics
from pathlib import Path

import pytest
from PIL import Image

from frankctl.report import MixedKindsError, NotARunError, make_report
from frankctl.report.figures import default_hops, select_hops
from frankctl.report.rundir import load_run, parse_csv_text
from frankctl.report.tables import (MISSING, config_diff, flatten, summary_mismatches,
                                    summary_row)

STATIC_FIGURES = ["fig4_stance_tracking", "fig5_apex_tracking", "fig6_actuator_profile",
                  "phase_portrait", "current_use"]


# --- independent recomputation from the CSV files (no numpy, no report code) ----------------


def read_rows(path: Path) -> list[dict[str, float]]:
    with path.open(newline="") as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def finite(values):
    return [v for v in values if not math.isnan(v)]


def percentile(values, q):
    """Linear interpolation between closest ranks (numpy's default), written out."""
    v = sorted(values)
    pos = (len(v) - 1) * q / 100
    lo = math.floor(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def expected_row(run: Path, u_max: float = 15.0) -> dict[str, float]:
    steps = read_rows(run / "steps.csv")
    trace = read_rows(run / "trace.csv")
    apex = finite(r["apex_error_pct"] for r in steps)
    plan = finite(r["plan_ms"] for r in steps)
    stance_u = [abs(r["u_leg"]) for r in trace if r["phase"] == 1]
    out = {
        "hops": len(steps),
        "apex_error_pct_mean": statistics.fmean(apex),
        "apex_error_pct_std": statistics.stdev(apex),
        "u_peak_max": max(r["u_peak"] for r in steps),
        "sat_share": sum(u >= u_max for u in stance_u) / len(stance_u),
        "L_rms_mm_mean": statistics.fmean(r["L_rms_mm"] for r in steps),
        "plan_ms_p50": percentile(plan, 50),
        "plan_ms_p99": percentile(plan, 99),
    }
    if "step_length_error" in steps[0]:
        sl = finite(r["step_length_error"] for r in steps if r["feasible"] == 1)
        out["step_length_error_mean"] = statistics.fmean(sl)
        out["step_length_error_std"] = statistics.stdev(sl)
    return out


def assert_readable(path: Path) -> None:
    assert path.is_file(), f"{path.name} missing"
    assert path.stat().st_size > 1000, f"{path.name} is suspiciously small"
    if path.suffix == ".png":
        with Image.open(path) as im:
            im.verify()
        with Image.open(path) as im:
            assert im.size[0] > 200 and im.size[1] > 150
    elif path.suffix == ".pdf":
        head = path.read_bytes()[:5]
        assert head == b"%PDF-", f"{path.name} does not start with %PDF"
        assert b"%%EOF" in path.read_bytes()[-64:]
    elif path.suffix == ".gif":
        with Image.open(path) as im:
            assert im.format == "GIF"
            assert im.n_frames > 1


# --- figures ---------------------------------------------------------------------------------


def test_single_run_writes_every_figure_readable(single_report):
    out = single_report.out_dir
    for stem in STATIC_FIGURES:
        assert_readable(out / f"{stem}.png")
        assert_readable(out / f"{stem}.pdf")
    assert_readable(out / "animation.gif")
    assert (out / "report.html").stat().st_size > 10_000
    assert (out / "report.csv").is_file()
    assert all(p.exists() for p in single_report.files)
    assert single_report.warnings == []
    # An apex-height run has no step-length columns: Fig. 7 is skipped, not an error.
    assert not (out / "fig7_step_lengths.png").exists()
    assert any("Fig. 7" in s and "step_length_cmd" in s for s in single_report.skipped)


def test_step_length_run_adds_fig7_and_animates_chosen_hops(step_length_report):
    out = step_length_report.out_dir
    assert_readable(out / "fig7_step_lengths.png")
    assert_readable(out / "fig7_step_lengths.pdf")
    assert_readable(out / "animation.gif")
    captions = {f.key: f.caption for f in step_length_report.figures}
    # hops=[2, 3] are steps.csv's 0-based indices; captions count hops from 1
    assert "hops 3, 4" in captions["fig4_stance_tracking"]
    assert step_length_report.warnings == []


def test_compare_writes_fig2_and_per_run_figures(compare_report, session_runs):
    out = compare_report.out_dir
    assert_readable(out / "fig2_apex_error_comparison.png")
    assert_readable(out / "fig2_apex_error_comparison.pdf")
    for run in (session_runs["pfl"], session_runs["baseline"]):
        for stem in STATIC_FIGURES:
            assert_readable(out / f"{stem}_{run.name}.png")
        assert_readable(out / f"animation_{run.name}.gif")


# --- tables ----------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["single_report", "step_length_report"])
def test_table_matches_steps_csv(which, request, session_runs):
    report = request.getfixturevalue(which)
    run = session_runs["pfl" if which == "single_report" else "step_length"]
    (row,) = report.rows
    expected = expected_row(run)
    for key, value in expected.items():
        assert row[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert row["status"] == "completed" and row["complete"] is True
    if which == "single_report":
        assert math.isnan(row["step_length_error_mean"])
    # report.csv carries the same numbers.
    with (report.out_dir / "report.csv").open(newline="") as fh:
        (written,) = list(csv.DictReader(fh))
    # SI there, the unit in the column name where the key lacks it
    csv_name = {"u_peak_max": "u_peak_max_A", "sat_share": "sat_share_frac",
                "step_length_error_mean": "step_length_error_mean_m",
                "step_length_error_std": "step_length_error_std_m"}
    for key, value in expected.items():
        assert float(written[csv_name.get(key, key)]) == pytest.approx(value, rel=1e-12), key


def test_saturated_share_falls_back_to_steps_weighted_by_stance(make_run):
    run = make_run("no_trace")
    (run / "trace.csv").unlink()
    loaded = load_run(run)
    steps = read_rows(run / "steps.csv")
    weights = [r["t_to"] - r["t_td"] for r in steps]
    expected = sum(r["sat_share"] * w for r, w in zip(steps, weights)) / sum(weights)
    from frankctl.report.tables import saturated_share

    share, source = saturated_share(loaded)
    assert source == "steps"
    assert share == pytest.approx(expected, rel=1e-12)


def test_summary_json_drift_is_flagged(make_run):
    run = make_run("drift", hops=3)
    summary = json.loads((run / "summary.json").read_text())
    assert summary_mismatches(load_run(run), summary_row(load_run(run))) == []
    summary["apex_error_pct_mean"] *= 2
    (run / "summary.json").write_text(json.dumps(summary))
    loaded = load_run(run)
    (msg,) = summary_mismatches(loaded, summary_row(loaded))
    assert "apex_error_pct_mean" in msg


def test_compare_lists_differing_config_keys(compare_report):
    diff = compare_report.config_diff
    assert diff["controller.kind"] == ["pfl", "baseline"]
    assert diff["controller.gains.omega_n"] == [60.0, MISSING]
    assert diff["controller.pi.k_p"] == [MISSING, 0.5]
    assert diff["seed"] == [0, 1]
    # Keys the runs share are not listed.
    assert not any(k.startswith(("robot.", "sim.", "experiment.")) for k in diff)
    assert "kind" not in diff
    page = compare_report.html.read_text()
    for key in ("controller.kind", "controller.gains.omega_n", "controller.pi.k_p"):
        assert key in page
    with (compare_report.out_dir / "config_diff.csv").open(newline="") as fh:
        keys = [r["key"] for r in csv.DictReader(fh)]
    assert keys == list(diff)


def test_config_diff_unit():
    a = {"a": {"b": 1, "c": [1, 2]}, "d": True, "e": None}
    b = {"a": {"b": 1.0, "c": [1, 3]}, "d": 1, "f": {"g": "x"}}
    diff = config_diff([a, b])
    assert "a.b" not in diff  # 1 and 1.0 are the same setting
    assert diff["a.c"] == [[1, 2], [1, 3]]  # lists compare whole
    assert diff["d"] == [True, 1]  # but a bool is not a number
    assert diff["e"] == [None, MISSING]
    assert diff["f.g"] == [MISSING, "x"]
    assert flatten({"x": {}}) == {"x": {}}
    assert config_diff([a, a]) == {}


# --- bad and partial input ----------------------------------------------------------------------


def test_truncated_steps_is_reported_and_marked_incomplete(make_run, tmp_path):
    run = make_run("killed", status="running", hops=4)
    text = (run / "steps.csv").read_text()
    cut = text.rstrip("\n").rfind("\n") + 40  # forty characters into the last row
    (run / "steps.csv").write_text(text[:cut])
    (run / "summary.json").unlink()  # a killed run never writes it
    result = make_report([run], tmp_path / "out", animate=False, fmt="png")
    (row,) = result.rows
    assert row["complete"] is False and row["status"] == "running"
    assert row["hops"] == 3  # the cut fourth row is dropped, the three complete ones kept
    assert result.incomplete == ["killed"]
    joined = " ".join(result.warnings)
    assert "truncated" in joined and "running" in joined
    assert (tmp_path / "out" / "fig5_apex_tracking.png").is_file()
    page = result.html.read_text()
    assert "Incomplete run" in page and "truncated" in page


def test_interrupted_run_without_trace_still_reports(make_run, tmp_path):
    run = make_run("ctrl_c", status="interrupted", hops=3)
    (run / "trace.csv").unlink()
    result = make_report([run], tmp_path / "out", fmt="png")
    assert result.rows[0]["complete"] is False
    assert (tmp_path / "out" / "fig5_apex_tracking.png").is_file()
    assert (tmp_path / "out" / "current_use.png").is_file()
    assert not (tmp_path / "out" / "fig4_stance_tracking.png").exists()
    assert any("trace.csv" in s for s in result.skipped)
    assert any("trace.csv is missing" in w for w in result.warnings)


def test_truncated_trace_drops_partial_row():
    table = parse_csv_text("t,step,phase\n0.0,0,0\n0.001,0,1\n0.002,0")
    assert table.truncated and table.n_rows == 2
    assert list(table["phase"]) == [0.0, 1.0]
    # Empty fields and booleans, as a hand-edited or other writer's CSV might have.
    table = parse_csv_text("a,b\n1,\n2,true\n")
    assert not table.truncated and math.isnan(table["b"][0]) and table["b"][1] == 1.0


def test_not_a_run_dir_gives_clear_error(tmp_path, make_run):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(NotARunError, match="not a run directory"):
        make_report([empty], tmp_path / "out")
    with pytest.raises(NotARunError, match="no such directory"):
        make_report([tmp_path / "nope"], tmp_path / "out")
    run = make_run("r1")
    with pytest.raises(NotARunError, match="not a directory"):
        make_report([run / "steps.csv"], tmp_path / "out")
    # The results folder itself: the message points at the runs inside.
    with pytest.raises(NotARunError, match="contains 1 run directories"):
        make_report([run.parent], tmp_path / "out")


def test_mixed_kinds_give_clear_error(make_run, tmp_path):
    a = make_run("apex", kind="apex_height", hops=3)
    b = make_run("steps", kind="step_length", hops=3)
    with pytest.raises(MixedKindsError) as err:
        make_report([a, b], tmp_path / "out")
    message = str(err.value)
    assert "apex_height" in message and "step_length" in message
    assert not (tmp_path / "out").exists()  # nothing written before the check


def test_unknown_hops_warn_and_are_left_out(make_run):
    run = load_run(make_run("r", hops=4))
    warnings: list[str] = []
    assert select_hops(run, [1, 40], warnings) == [1]
    assert len(warnings) == 1 and "40" in warnings[0]
    assert default_hops(list(range(10))) == [1, 5, 9]  # spread, skipping the set-up hop 0
    assert default_hops([0, 1]) == [0, 1]


def test_a_run_without_steps_is_refused_before_anything_is_written(make_run, tmp_path):
    from frankctl.report import ReportError

    run = make_run("empty", hops=3)
    header = (run / "steps.csv").read_text().splitlines()[0]
    (run / "steps.csv").write_text(header + "\n")
    with pytest.raises(ReportError, match="no steps to report"):
        make_report([run], tmp_path / "out", animate=False)
    assert not (tmp_path / "out").exists()
    # beside a run that has steps, the empty one is reported as incomplete, not refused
    other = make_run("full", hops=3)
    result = make_report([run, other], tmp_path / "both", animate=False)
    assert any("empty" in w for w in result.warnings)


def test_unknown_trace_columns_are_named_in_a_warning(make_run, tmp_path):
    run = make_run("extra", hops=3)
    lines = (run / "trace.csv").read_text().splitlines()
    (run / "trace.csv").write_text("\n".join([lines[0] + ",bogus_col"] + [ln + ",0" for ln in lines[1:]]) + "\n")
    result = make_report([run], tmp_path / "out", animate=False)
    assert any("bogus_col" in w and "ignored" in w for w in result.warnings), result.warnings
    clean = make_report([make_run("plain", hops=3)], tmp_path / "out2", animate=False)
    assert not any("does not write" in w for w in clean.warnings)
