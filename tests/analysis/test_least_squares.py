"""analysis.least_squares against scipy.optimize.curve_fit: the same optimum (within curve_fit's own
tolerance) and covariance, with and without bounds, on a bound, on the paper's TAMSD (Eqs. S1-S3) as the
report's tamsd-full-fit check fits it; a non-converging fit raises; no SciPy import."""

import numpy as np
import pytest
from fresh_interpreter import SCIPY_LOADED, printed
from scipy.optimize import curve_fit

from gg_taichi import theory
from gg_taichi.analysis.fitting import fit_curve
from gg_taichi.analysis.least_squares import covariance, least_squares


def _decay(x, amp, rate, offset):
    return amp * np.exp(-rate * x) + offset


X = np.linspace(0.0, 5.0, 40)
SIGMA = 0.02 + 0.01 * X


def _cost(model, p, x, y, sigma):
    return float(np.sum(((model(x, *p) - y) / sigma) ** 2))


@pytest.mark.parametrize("bounds", [(-np.inf, np.inf), (0.0, np.inf), ([0.0, 0.0, -1.0], [10.0, 10.0, 1.0])])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_optimum_and_covariance_of_curve_fit(bounds, seed):
    y = _decay(X, 2.0, 0.7, 0.3) + np.random.default_rng(seed).normal(size=X.size) * SIGMA
    ref, ref_cov = curve_fit(_decay, X, y, p0=[1, 1, 0], sigma=SIGMA, absolute_sigma=True, bounds=bounds)
    p, r, jac, evaluations = least_squares(lambda q: (_decay(X, *q) - y) / SIGMA, [1, 1, 0], *bounds)
    assert np.array_equal(r, (_decay(X, *p) - y) / SIGMA)  # the residuals at the optimum, as returned
    err = np.sqrt(np.diag(ref_cov))
    assert np.max(np.abs(p - ref) / err) < 1e-4  # curve_fit stops at ftol = 1e-8 of the sum
    assert _cost(_decay, p, X, y, SIGMA) <= _cost(_decay, ref, X, y, SIGMA) * (1 + 1e-12)
    np.testing.assert_allclose(covariance(jac), ref_cov, rtol=1e-4)
    assert evaluations < 200


def test_a_parameter_held_at_its_bound():
    """The best offset is -0.3 but the box says >= 0: the fit ends on the bound, the others free, as TRF."""
    y = _decay(X, 2.0, 0.7, -0.3) + np.random.default_rng(4).normal(size=X.size) * SIGMA
    box = ([0.0, 0.0, 0.0], [10.0, 10.0, 1.0])
    for p0 in ([1, 1, 0.1], [1, 1, 0.0]):  # from inside, and from on the bound
        ref, _ = curve_fit(_decay, X, y, p0=p0, sigma=SIGMA, absolute_sigma=True, bounds=box)
        p, _, _, _ = least_squares(lambda q: (_decay(X, *q) - y) / SIGMA, p0, *box)
        assert p[2] == 0.0 and abs(ref[2]) < 1e-12
        np.testing.assert_allclose(p[:2], ref[:2], rtol=1e-5)
        assert _cost(_decay, p, X, y, SIGMA) <= _cost(_decay, ref, X, y, SIGMA) * (1 + 1e-12)


def test_the_tamsd_fit_of_the_report():
    """Eqs. S1-S3 fitted for (tau0, tau_v0, D0) from kinetic theory's values, in the check's box."""
    lags, length = np.geomspace(0.1, 3000.0, 60), 1e4
    truth = (31.8, 2.9, 2.9)
    y0 = theory.tamsd(lags, length, *truth)
    box = ([1e-3] * 3, [1e6] * 3)
    for seed in (5, 6):
        e = 0.02 * y0
        y = y0 + np.random.default_rng(seed).normal(size=lags.size) * e
        model = lambda x, *p: theory.tamsd(x, length, *p)  # noqa: E731
        ref, ref_cov = curve_fit(model, lags, y, p0=[30, 3, 3], sigma=e, absolute_sigma=True, bounds=box)
        fit = fit_curve(model, lags, y, e, p0=[30, 3, 3], bounds=box, param_names=("tau0", "tau_v0", "D0"))
        assert np.max(np.abs(fit.values - ref) / np.sqrt(np.diag(ref_cov))) < 1e-3
        np.testing.assert_allclose(fit.cov, ref_cov, rtol=1e-3)
        assert fit.chi2 == pytest.approx(_cost(model, ref, lags, y, e), rel=1e-6)


def test_without_errors_the_covariance_is_scaled_by_the_residuals():
    y = _decay(X, 1.5, 0.4, -0.2) + np.random.default_rng(7).normal(size=X.size) * 0.01
    ref, ref_cov = curve_fit(_decay, X, y, p0=[1, 1, 0])
    fit = fit_curve(_decay, X, y, p0=[1, 1, 0])
    np.testing.assert_allclose(fit.values, ref, rtol=1e-6)
    np.testing.assert_allclose(fit.cov, ref_cov, rtol=1e-4)
    assert np.isnan(fit.chi2)


def test_a_hard_valley_and_the_errors():
    """Rosenbrock's valley as residuals (10 (y - x^2), 1 - x): the minimum (1, 1) from (-1.2, 1)."""
    p, _, _, _ = least_squares(lambda q: np.array([10 * (q[1] - q[0] ** 2), 1 - q[0]]), [-1.2, 1.0])
    np.testing.assert_allclose(p, [1.0, 1.0], atol=1e-9)
    with pytest.raises(RuntimeError, match="did not converge in 5 evaluations"):
        least_squares(lambda q: np.array([10 * (q[1] - q[0] ** 2), 1 - q[0]]), [-1.2, 1.0], max_evaluations=5)
    with pytest.raises(ValueError, match="not finite at the starting point"):
        least_squares(lambda q: np.array([np.nan, q[0]]), [1.0])
    with pytest.raises(ValueError, match="lower bound must be below"):
        least_squares(lambda q: q, [1.0], 2.0, 1.0)


def test_a_fit_imports_no_scipy():
    out = printed("import numpy as np; from gg_taichi.analysis import fit_curve; x = np.linspace(0, 5, 30); "
                  "f = fit_curve(lambda x, a, k: a * np.exp(-k * x), x, 2 * np.exp(-0.5 * x), 0.01 + 0 * x, "
                  f"p0=[1, 1]); print(np.round(f.values, 9), {SCIPY_LOADED})")
    assert out == ["[2.", "0.5]", "[]"], out


def test_a_flat_noisy_valley_goes_on_with_central_differences():
    """A TAMSD distorted as Delta^0.6 (no S1-S3 curve fits: the check's failing case) leaves a valley towards
    tau0 -> infinity, along which the model's own rounding (~1e-10 of the sum) defeats forward differences:
    the damped steps stall. With central differences the fit goes on, and ends at least as low as curve_fit."""
    lags, length = np.geomspace(0.1, 3000.0, 60), 1e4
    y0 = theory.tamsd(lags, length, 31.8, 2.9, 2.9) * (lags / lags.max()) ** 0.6
    e = 0.02 * y0
    y = y0 + np.random.default_rng(1).normal(size=lags.size) * e
    box = ([1e-3] * 3, [1e6] * 3)
    model = lambda x, *p: theory.tamsd(x, length, *p)  # noqa: E731
    ref, _ = curve_fit(model, lags, y, p0=[30, 3, 3], sigma=e, absolute_sigma=True, bounds=box)
    fit = fit_curve(model, lags, y, e, p0=[30, 3, 3], bounds=box)
    assert fit.chi2 <= _cost(model, ref, lags, y, e) * (1 + 1e-9)


def test_an_undetermined_parameter_has_an_infinite_error():
    """A parameter the model ignores: its error, and the covariance, are inf (as curve_fit's unbounded fit),
    not the pseudo-inverse's 0."""
    y = 2.0 * np.exp(-0.5 * X) + np.random.default_rng(8).normal(size=X.size) * SIGMA
    fit = fit_curve(lambda x, a, k, c: a * np.exp(-k * x) + 0 * c, X, y, SIGMA, p0=[1, 1, 1])
    assert np.all(np.isinf(fit.stderr))
    np.testing.assert_allclose(fit.values[:2], [2.0, 0.5], rtol=0.05)
