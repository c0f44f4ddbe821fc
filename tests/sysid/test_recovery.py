"""Synthetic recovery: known parameters back from noisy, quantised logs, with honest intervals."""
import pytest

from frankctl.config.load import load_experiment
from frankctl.experiments.simulate import run_simulation
from frankctl.sysid import paramspace as ps
from frankctl.sysid.fit import FitOptions, fit
from frankctl.sysid.logs import read_log

from .conftest import FIT, REPO, excite_run

STIFF = ("k", "gamma")
LOSSES = ("b1", "f1", "b2", "f2", "b3")


def _check_recovery(res, truth):
    for n in STIFF:
        assert res.value(n) == pytest.approx(ps.value_of(truth, n), rel=0.02), n
    for n in LOSSES:
        assert res.value(n) == pytest.approx(ps.value_of(truth, n), rel=0.20), n


def test_default_case_recovers_the_parameters(fit0):
    res, truth = fit0
    _check_recovery(res, truth)
    # the truth is really 10-30 % away from the prior, and the fit got it to well inside that
    for r in res.table:
        t = ps.value_of(truth, r.name)
        assert 0.099 < abs(t / r.prior - 1) < 0.301
        assert abs(r.estimate / t - 1) < 0.05
    assert res.oe is not None and res.oe.success and res.oe.gn_step_se < 0.05
    assert 0.9 < res.unc.s2 < 1.1          # residuals weighted by what the encoders really do
    assert abs(res.unc.rho1) < 0.1
    assert res.unc.cond < 100 and res.ee.cond < 100
    assert not [w for w in res.warnings if "poorly identified" in w or "excite" in w]


def test_equation_error_alone_is_close(fit0):
    res, truth = fit0
    assert sorted(res.ee.names) == sorted(FIT) and not res.ee.skipped
    for n in STIFF:
        assert res.ee.values[n] == pytest.approx(ps.value_of(truth, n), rel=0.02)
    for n in LOSSES:
        assert res.ee.values[n] == pytest.approx(ps.value_of(truth, n), rel=0.5)


def test_validation_beats_the_prior(fit0):
    res, _ = fit0
    labels = {s.label for s in res.validation.scores}
    assert labels == {"held La", "flight theta", "flight La", "stance theta", "stance L", "stance La"}
    for s in res.validation.scores:
        assert s.nrmse <= s.nrmse_prior + 1e-3, s
        if s.label != "stance theta":  # the leg barely swings in stance: noise-dominated
            assert s.nrmse < 0.1, s


def test_fitted_params_round_trip(fit0, tmp_path):
    from frankctl.params import load_params
    from frankctl.sysid.logs import params_yaml

    res, _ = fit0
    p = tmp_path / "fitted.yaml"
    p.write_text(params_yaml(res.params, ["test"]))
    back = load_params(p)
    assert back == res.params
    for n in FIT:
        assert back.model_dump()[n] == res.value(n)


@pytest.mark.slow
def test_intervals_cover_the_truth_over_ten_cases(tmp_path, prior):
    inside = total = 0
    worst = []
    for seed in range(10):
        run, scale = excite_run(tmp_path / f"case{seed}", seed=seed)
        truth = prior.scaled(scale)
        res = fit([read_log(run).arrays], prior, FIT, FitOptions(holdout_every=0))
        _check_recovery(res, truth)
        for r in res.table:
            t = ps.value_of(truth, r.name)
            inside += r.ci_low <= t <= r.ci_high
            total += 1
            worst.append(abs(r.estimate - t) / r.se)
    assert total == 70
    assert inside / total >= 0.90, (inside, total, sorted(worst)[-8:])


@pytest.mark.slow
def test_closing_the_loop(fit0):
    """Controller with the fitted parameters on the true robot ~ controller with the true ones."""
    res, truth = fit0

    def apex_error(ctrl, plant_scale):
        ov = [f"robot.{n}={ps.value_of(ctrl, n)!r}" for n in FIT]
        ov += [f"plant.scale.{n}={v!r}" for n, v in plant_scale.items()]
        cfg, _ = load_experiment(REPO / "configs" / "apex_height.yaml", ov)
        out = run_simulation(cfg, write=False)
        assert out.summary["status"] == "completed"
        return out.summary["apex_error_pct_mean"]

    e_true = apex_error(truth, {})
    e_fit = apex_error(res.params, {n: ps.value_of(truth, n) / res.value(n) for n in FIT})
    e_prior = apex_error(res.prior, {n: ps.value_of(truth, n) / ps.value_of(res.prior, n) for n in FIT})
    assert abs(e_fit - e_true) < 0.2, (e_fit, e_true)
    assert e_prior > e_fit  # and identification was worth doing
