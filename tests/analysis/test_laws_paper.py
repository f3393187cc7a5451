"""beta from the velocity correlator (Eq. 5) and the full TAMSD fit (Eqs. S1-S3, Fig. S1)."""

import numpy as np
import pytest

from gg_taichi.analysis import fit_tamsd_model, fit_velocity_decay
from gg_taichi.theory import tamsd as theory_tamsd


def eq5_process(beta, tau0, times, R=4, N=3000, seed=0):
    """Gaussian Markov velocities with exactly the correlator of Eq. 5 (T0/m = 1).

    sigma(t)^2 = a^-2 and corr(t_k, t_k+1) = (a_k / a_k+1)^beta, a = 1 + t/tau0.
    """
    rng = np.random.default_rng(seed)
    a = 1 + times / tau0
    v = np.empty((R, len(times), N, 3))
    v[:, 0] = rng.standard_normal((R, N, 3)) / a[0]
    for k in range(len(times) - 1):
        rho = (a[k] / a[k + 1]) ** beta
        v[:, k + 1] = rho * v[:, k] * a[k] / a[k + 1] + np.sqrt(1 - rho**2) / a[k + 1] * rng.standard_normal((R, N, 3))
    return v


@pytest.mark.parametrize("t1", [0, 12])
def test_beta_recovered_from_eq5_process(t1):
    times = np.concatenate([[0.0], np.geomspace(0.05, 400, 80)])
    v = eq5_process(9.0, 31.8, times)
    fit = fit_velocity_decay(times, v, t1, 31.8)
    assert abs(fit["beta"] - 9.0) < 4 * fit.error("beta") + 0.05, (fit["beta"], fit.error("beta"))
    assert fit.error("beta") < 0.3
    # and it tells 9 from the paper's 11.1
    assert abs(fit["beta"] - 11.14) > 5 * fit.error("beta")


def test_beta_fit_needs_samples():
    times = np.array([0.0, 1e4])
    with pytest.raises(ValueError, match="fewer than 2"):
        fit_velocity_decay(times, eq5_process(9.0, 31.8, times, N=100), 0, 31.8)


def test_tamsd_fit_recovers_parameters_of_s1_s3():
    lags = np.unique(np.geomspace(1, 1e4, 25).round())
    true = (31.8, 3.5, 3.5)
    y = theory_tamsd(lags, 1e4, *true)
    rng = np.random.default_rng(1)
    err = 0.01 * y
    fit = fit_tamsd_model(theory_tamsd, lags, 1e4, y + err * rng.standard_normal(y.shape), err,
                          p0=(25.0, 2.0, 2.0))
    np.testing.assert_allclose(fit.values, true, rtol=0.05)
    assert fit.chi2_red < 2.0
    # data made with another tau_v is not fitted by the true values
    wrong = theory_tamsd(lags, 1e4, 31.8, 2.0, 3.5)
    assert np.max(np.abs(wrong - y) / err) > 10
