"""The covariance machinery against textbook linear least squares."""
import numpy as np
import pytest
from scipy import sparse

from frankctl.sysid.uncertainty import from_jacobian, lag1_autocorrelation


def _ols(seed=0, n=400):
    rng = np.random.default_rng(seed)
    X = np.column_stack([np.ones(n), rng.normal(size=n), rng.normal(size=n)])
    beta = np.array([1.0, -2.0, 0.5])
    y = X @ beta + 0.3 * rng.normal(size=n)
    b = np.linalg.lstsq(X, y, rcond=None)[0]
    return X, y, b


def test_matches_ordinary_least_squares():
    X, y, b = _ols()
    r = y - X @ b
    s2 = r @ r / (len(y) - 3)
    cov = s2 * np.linalg.inv(X.T @ X)
    scales = np.array([2.0, 4.0, 0.5])      # z = value / scale
    u = from_jacobian(X * scales, r, 3, scales, b, ["a", "b", "c"], autocorrelation=False)
    assert u.se == pytest.approx(np.sqrt(np.diag(cov)), rel=1e-9)
    assert u.s2 == pytest.approx(s2)
    assert u.ci_high - u.ci_low == pytest.approx(2 * 1.9659 * u.se, rel=1e-3)  # t(397) 97.5 %
    assert u.corr == pytest.approx(cov / np.sqrt(np.outer(np.diag(cov), np.diag(cov))), abs=1e-9)


def test_nuisance_columns_are_projected_out():
    X, y, b = _ols(1)
    r = y - X @ b
    full = from_jacobian(sparse.csr_matrix(X), r, 2, np.ones(2), b[:2], ["a", "b"], autocorrelation=False)
    # the same as regressing on the first two after sweeping the third out
    P = np.eye(len(y)) - np.outer(X[:, 2], X[:, 2]) / (X[:, 2] @ X[:, 2])
    Xr = P @ X[:, :2]
    s2 = r @ r / (len(y) - 3)
    assert full.se == pytest.approx(np.sqrt(np.diag(s2 * np.linalg.inv(Xr.T @ Xr))), rel=1e-9)


def test_warnings_for_what_the_data_cannot_identify():
    X, y, b = _ols(2)
    rng = np.random.default_rng(5)
    X = np.column_stack([X, np.zeros(len(y)), X[:, 1] + 1e-3 * rng.normal(size=len(y))])
    u = from_jacobian(X, y - X[:, :3] @ b, 5, np.ones(5), np.r_[b, 1.0, 1.0], list("abcde"), autocorrelation=False)
    text = " ".join(u.warnings)
    assert "d: the data does not excite it" in text
    assert "b and e are strongly correlated" in text
    assert "e: poorly identified" in text and "condition number" in text
    assert np.isinf(u.se[3]) and u.se[4] > 1.0


def test_exactly_collinear_parameters_get_no_finite_error():
    X, y, b = _ols(2)
    X = np.column_stack([X, X[:, 1] + 1e-3 * X[:, 2]])  # e = b + c/1000: only a combination is known
    u = from_jacobian(X, y - X[:, :3] @ b, 4, np.ones(4), np.r_[b, 1.0], list("abce"), autocorrelation=False)
    assert np.isinf(u.se[1]) and np.isinf(u.se[2]) and np.isinf(u.se[3]) and np.isfinite(u.se[0])
    assert any("only a combination of b, c, e" in w for w in u.warnings) and np.isinf(u.cond)


def test_autocorrelated_residuals_inflate_the_errors():
    rng = np.random.default_rng(3)
    e = np.zeros(2000)
    for i in range(1, len(e)):
        e[i] = 0.8 * e[i - 1] + rng.normal()
    assert lag1_autocorrelation(e, None) == pytest.approx(0.8, abs=0.05)
    groups = np.repeat(np.arange(2), 1000)
    X = np.ones((2000, 1))
    u = from_jacobian(X, e - e.mean(), 1, np.ones(1), np.array([e.mean()]), ["m"], groups=groups)
    assert u.inflation == pytest.approx(9.0, rel=0.3)
    assert any("autocorrelated" in w for w in u.warnings)
