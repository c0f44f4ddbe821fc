"""`frankctl sysid fit|excite` end to end, and user errors without tracebacks."""
import csv

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from frankctl.cli.sysid_cmd import sysid_app
from frankctl.params import load_params
from frankctl.sysid import paramspace as ps

from .conftest import EXCITE, FRANK, excite_run

runner = CliRunner()


def invoke(*args):
    app = typer.Typer()
    app.add_typer(sysid_app, name="sysid")
    return runner.invoke(app, ["sysid", *map(str, args)])


@pytest.fixture(scope="module")
def small_case(tmp_path_factory):
    # bench + three drops: enough for all seven parameters, quick to fit
    return excite_run(tmp_path_factory.mktemp("cli") / "run", seed=3, extra=["episodes.1.repeat=3"])


@pytest.fixture(scope="module")
def cli_fit(small_case, tmp_path_factory):
    out = tmp_path_factory.mktemp("clifit") / "fitted.yaml"
    return invoke("fit", small_case[0], "--params", FRANK, "--out", out), out


def test_fit_writes_params_and_report(small_case, cli_fit):
    run, scale = small_case
    r, out = cli_fit
    assert r.exit_code == 0, r.output
    tmp_path = out.parent
    fitted, prior = load_params(out), load_params(FRANK)
    for n, f in scale.items():
        assert ps.value_of(fitted, n) == pytest.approx(ps.value_of(prior, n) * f, rel=0.2 if n[0] in "bf" else 0.02)
    assert fitted.m_e == prior.m_e and fitted.L0 == prior.L0  # held parameters untouched
    rep = tmp_path / "fitted_report"
    for f in ("report.md", "estimates.csv", "correlation.csv", "validation.csv", "fit.json", "validation.png",
              "residuals.png"):
        assert (rep / f).stat().st_size > 0, f
    rows = list(csv.DictReader(open(rep / "estimates.csv")))
    assert [row["name"] for row in rows] == ["k", "gamma", "b1", "f1", "b2", "f2", "b3"]
    assert all(float(row["ci95_low"]) < float(row["estimate"]) < float(row["ci95_high"]) for row in rows)
    assert "## Correlation of the estimates" in (rep / "report.md").read_text()
    # report.html is report.md's content as a page: every Markdown heading, both figures inline
    page = (rep / "report.html").read_text()
    for h in [ln.lstrip("# ") for ln in (rep / "report.md").read_text().splitlines() if ln.startswith("## ")]:
        assert f"<h2>{h}</h2>" in page, h
    assert page.count("data:image/png;base64,") == 2
    assert out.read_text().startswith("# fitted by `frankctl sysid fit")
    # progress off a terminal: a line per stage, so a minutes-long fit is never silent
    for stage in ("equation error", "output error, pass 1 of 2", "output error, pass 2 of 2", "held-out validation"):
        assert f"sysid fit: {stage}" in r.output, stage
    assert "evaluations, cost" in r.output
    # a second fit does not overwrite without --force
    r = invoke("fit", run, "--params", FRANK, "--out", out, "--fit", "k,gamma")
    assert r.exit_code == 2 and "exists; pass --force" in r.output and "Traceback" not in r.output


def test_fit_user_csv_gives_the_same_answer(small_case, cli_fit, tmp_path):
    run, _ = small_case
    tr = np.genfromtxt(run / "trace.csv", delimiter=",", names=True)
    cols = ["t", "step", "held", "m_contact", "m_theta", "m_L", "m_La", "u_leg", "u_hip"]
    user = tmp_path / "mine.csv"
    with open(user, "w") as fh:
        fh.write("# my robot log, no robot hash\n")
        fh.write(",".join(cols) + "\n")
        for row in tr:
            fh.write(",".join(repr(float(row[c])) for c in cols) + "\n")
    b = tmp_path / "b.yaml"
    r = invoke("fit", user, "--out", b, "--params", FRANK)
    assert r.exit_code == 0, r.output
    a = cli_fit[1]
    for n in ("k", "gamma", "b1", "f1", "b2", "f2", "b3"):
        assert ps.value_of(load_params(a), n) == pytest.approx(ps.value_of(load_params(b), n), rel=1e-6)
    # fitting fewer parameters: the run's robot also differs in b2, f2, b3 (held then), and the
    # run directory says so; the user CSV cannot
    r = invoke("fit", run, "--out", tmp_path / "c.yaml", "--fit", "k,gamma,b1,f1", "--params", FRANK)
    assert r.exit_code == 2 and "b2 = " in r.output


@pytest.mark.parametrize("args, message", [
    (["fit", "nowhere/run", "--params", FRANK], "nowhere/run: no such file or directory"),
    (["fit", "{run}", "--params", "missing.yaml"], "missing.yaml: params file not found"),
    (["fit", "{run}", "--params", FRANK, "--fit", "k,warp"], "unknown parameter(s) warp"),
    (["fit", "{run}", "--params", FRANK, "--fit", "u_max"], "u_max does not enter the equations of motion"),
])
def test_fit_user_errors(small_case, tmp_path, args, message):
    run, _ = small_case
    args = [str(a).replace("{run}", str(run)) for a in args] + ["--out", str(tmp_path / "f.yaml")]
    r = invoke(*args)
    assert r.exit_code == 2, r.output
    assert message in " ".join(r.output.split()) and "Traceback" not in r.output


def test_fit_rejects_a_log_from_another_robot(small_case, tmp_path):
    run, _ = small_case
    other = tmp_path / "other.yaml"
    other.write_text(FRANK.read_text().replace("m_s: 7.59", "m_s: 8.2"))
    r = invoke("fit", run, "--params", other, "--out", tmp_path / "f.yaml")
    assert r.exit_code == 2 and "recorded on a different robot" in " ".join(r.output.split())


def test_excite_writes_a_run_dir(tmp_path):
    out = tmp_path / "ex"
    r = invoke("excite", EXCITE, "--out", out, "--seed", "4", "--set", "episodes.1.repeat=1",
               "--set", "episodes.0.duration_s=0.5", "--set", "plant.scale.k=1.1")
    assert r.exit_code == 0, r.output
    header = (out / "trace.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "step", "phase"] and header[-1] == "held" and "m_La" in header
    assert sum(1 for _ in open(out / "trace.csv")) == 1 + 500 + 1500
    for f in ("config.yaml", "metadata.json", "status.json", "summary.json", "overrides.yaml"):
        assert (out / f).exists()
    r = invoke("excite", EXCITE, "--out", out)
    assert r.exit_code == 2 and "not empty" in r.output


def test_excite_errors(tmp_path):
    r = invoke("excite", EXCITE, "--port", "/dev/ttyACM0", "--out", tmp_path / "x")
    # the config has a bench episode: refused before the port is opened, nothing written
    assert r.exit_code == 2 and "--bench-clamped" in " ".join(r.output.split()) and not (tmp_path / "x").exists()
    r = invoke("excite", EXCITE, "--set", "episodes.0.La_set=oops", "--out", tmp_path / "y")
    assert r.exit_code == 2 and "episodes.0" in r.output and "Traceback" not in r.output
    r = invoke("excite", tmp_path / "none.yaml")
    assert r.exit_code == 2 and "file not found" in r.output
    # a port that cannot be opened: refused before the run directory, and no word of a DISARM
    # that was never sent (issue 28)
    r = invoke("excite", EXCITE, "--port", str(tmp_path / "no-such-tty"), "--yes", "--bench-clamped",
               "--out", tmp_path / "z")
    text = " ".join(r.output.split())
    assert r.exit_code == 2 and "cannot open it (No such file or directory)" in text, r.output
    assert not (tmp_path / "z").exists() and "DISARM" not in text and "Traceback" not in text


def test_a_fit_worse_than_its_prior_is_not_written_without_force(small_case, tmp_path, monkeypatch):
    from frankctl.sysid.validate import Validation

    run, _ = small_case
    monkeypatch.setattr(Validation, "worse_than_prior", lambda self: True)
    out = tmp_path / "f.yaml"
    quick = ["--fit", "k,gamma", "--allow-robot-mismatch"]
    r = invoke("fit", run, "--params", FRANK, "--out", out, *quick)
    text = " ".join(r.output.split())
    assert r.exit_code == 1 and "not written" in text and "--force writes the fit anyway" in text, r.output
    assert not out.exists() and "NOT WRITTEN" in (tmp_path / "f_report" / "report.md").read_text()
    assert "Traceback" not in r.output
    r = invoke("fit", run, "--params", FRANK, "--out", out, *quick, "--force")
    assert r.exit_code == 0 and out.exists(), r.output


def test_worse_than_prior_is_the_mean_nrmse_over_channels():
    from frankctl.sysid.validate import ChannelScore, Validation

    def v(*pairs):
        return Validation([ChannelScore(f"c{i}", 100, a, b, 0.0, 0.0) for i, (a, b) in enumerate(pairs)], [])

    assert v((0.1, 0.5), (0.3, 0.2)).mean_nrmse() == pytest.approx((0.2, 0.35))
    assert not v((0.1, 0.5), (0.3, 0.2)).worse_than_prior()  # one channel worse, the mean better
    assert v((0.6, 0.5), (0.3, 0.2)).worse_than_prior()
    assert not v((0.5, 0.5)).worse_than_prior()  # equal is not worse
    assert not Validation([], []).worse_than_prior()  # nothing held out: nothing to refuse on
    assert v((float("nan"), 0.1), (0.4, 0.2)).worse_than_prior()  # a NaN channel is left out
