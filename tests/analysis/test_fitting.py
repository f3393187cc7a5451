"""Tests of gg_taichi.analysis.fitting (fit_curve, weighted linear fits, power and log laws)."""

import numpy as np
import pytest

from gg_taichi.analysis import fit_curve, fit_log_law, fit_power_law, weighted_linear_fit

def _model(x, amp, rate, offset):
    return amp * np.exp(-rate * x) + offset


def test_fit_curve_recovers_and_covers():
    rng = np.random.default_rng(20)
    x = np.linspace(0, 5, 40)
    truth = np.array([2.0, 0.7, 0.3])
    sigma = 0.02 + 0.01 * x
    pulls, chi2r = [], []
    for _ in range(150):
        y = _model(x, *truth) + rng.normal(size=x.size) * sigma
        res = fit_curve(_model, x, y, sigma, p0=[1, 1, 0])
        pulls.append((res.values - truth) / res.stderr)
        chi2r.append(res.chi2_red)
    pulls = np.array(pulls)
    assert res.names == ("amp", "rate", "offset") and res.dof == 37
    assert res["rate"] == pytest.approx(0.7, abs=5 * res.error("rate"))
    assert np.all(np.abs(pulls.mean(axis=0)) < 0.3)
    assert np.all((pulls.std(axis=0) > 0.8) & (pulls.std(axis=0) < 1.2))
    assert np.mean(chi2r) == pytest.approx(1.0, abs=0.1)
    # misstated errors show up in chi^2/dof and (absolute_sigma) in the covariance
    y = _model(x, *truth) + rng.normal(size=x.size) * sigma
    big = fit_curve(_model, x, y, 2 * sigma, p0=[1, 1, 0])
    small = fit_curve(_model, x, y, sigma, p0=[1, 1, 0])
    assert big.chi2_red == pytest.approx(small.chi2_red / 4, rel=1e-3)
    np.testing.assert_allclose(big.stderr, 2 * small.stderr, rtol=1e-2)


def test_fit_curve_without_errors_and_nan_points():
    x = np.linspace(0, 5, 30)
    y = _model(x, 1.5, 0.4, -0.2)
    y[3] = np.nan
    res = fit_curve(_model, x, y, p0=[1, 1, 0], param_names=["a", "k", "c"])
    np.testing.assert_allclose(res.values, [1.5, 0.4, -0.2], rtol=1e-6, atol=1e-8)
    assert np.isnan(res.chi2) and res.n_points == 29 and res.params["k"] == pytest.approx(0.4)


def test_weighted_linear_fit():
    x = np.arange(10.0)
    a = np.column_stack([np.ones_like(x), x])
    p, cov, chi2 = weighted_linear_fit(a, 1 + 2 * x, np.full(10, 0.5))
    np.testing.assert_allclose(p, [1, 2], atol=1e-12)
    assert chi2 == pytest.approx(0, abs=1e-18)
    np.testing.assert_allclose(cov, 0.25 * np.linalg.inv(a.T @ a), rtol=1e-12)


def test_power_vs_log_law():
    rng = np.random.default_rng(25)
    x = np.geomspace(10, 1e4, 30)
    ylog = 5 + 3 * np.log(x)
    err = 0.01 * ylog
    y = ylog + rng.normal(size=x.size) * err
    lg = fit_log_law(x, y, err)
    pw = fit_power_law(x, y, err)
    assert lg.chi2_red < 2 < pw.chi2_red
    assert abs(lg["slope"] - 3) < 5 * lg.error("slope")
    ypow = 2.0 * x**0.5
    errp = 0.01 * ypow
    yp = ypow + rng.normal(size=x.size) * errp
    pw2 = fit_power_law(x, yp, errp)
    lg2 = fit_log_law(x, yp, errp)
    assert pw2.chi2_red < 2 < lg2.chi2_red
    assert abs(pw2["exponent"] - 0.5) < 5 * pw2.error("exponent")
    assert abs(pw2["amplitude"] - 2.0) < 5 * pw2.error("amplitude")
    exact = fit_power_law(x, 3 * x**-1.0, x_min=100)
    assert exact["exponent"] == pytest.approx(-1.0, rel=1e-12)
    assert exact.window[0] >= 100
