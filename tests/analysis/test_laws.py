"""Tests of gg_taichi.analysis.laws (Haff, log-MSD slope, local exponents, TAMSD exponents)."""

import numpy as np
import pytest

from gg_taichi.analysis import fit_haff, local_exponent, log_msd_slope, tamsd, tamsd_exponent, temperature
from gg_taichi.theory import haff_temperature

def test_fit_haff_exact_single_curve():
    t = np.concatenate([[0.0], np.geomspace(0.1, 1000, 60)])
    T = haff_temperature(t, 1.7, 31.8)
    res = fit_haff(t, T)
    assert res.names == ("T0", "tau0")
    assert res["T0"] == pytest.approx(1.7, rel=1e-10)
    assert res["tau0"] == pytest.approx(31.8, rel=1e-10)
    assert res.extra["rms_relative_residual"] < 1e-10
    # the window is honoured: a curve that leaves Haff's law after t = 300
    T2 = np.where(t > 300, T * 5, T)
    assert fit_haff(t, T2, t_max=300)["tau0"] == pytest.approx(31.8, rel=1e-10)
    assert fit_haff(t, T2)["tau0"] != pytest.approx(31.8, rel=1e-2)


def test_fit_haff_jackknife_coverage():
    """Per-replica Haff curves with scattered (T0, tau0): jackknife errors match the scatter."""
    rng = np.random.default_rng(21)
    t = np.geomspace(0.5, 500, 40)
    pulls = []
    for _ in range(120):
        T0 = 1.0 + 0.05 * rng.normal(size=12)
        tau0 = 30.0 * (1 + 0.05 * rng.normal(size=12))
        rows = haff_temperature(t[None], T0[:, None], tau0[:, None])
        rows *= 1 + 0.01 * rng.normal(size=rows.shape)
        res = fit_haff(t, rows)
        pulls.append((res.values - [1.0, 30.0]) / res.stderr)
    pulls = np.array(pulls)
    assert "jackknife" in res.method
    assert np.all((pulls.std(axis=0) > 0.75) & (pulls.std(axis=0) < 1.35)), pulls.std(axis=0)
    assert np.all(np.abs(pulls.mean(axis=0)) < 0.35)


def test_fit_haff_from_velocities():
    rng = np.random.default_rng(22)
    t = np.concatenate([[0.0], np.geomspace(1, 300, 25)])
    T = haff_temperature(t, 2.0, 20.0)
    v = rng.normal(size=(4, t.size, 3000, 3)) * np.sqrt(T)[None, :, None, None]
    est = temperature(v)
    res = fit_haff(t, est)
    assert abs(res["T0"] - 2.0) < 5 * res.error("T0")
    assert abs(res["tau0"] - 20.0) < 5 * res.error("tau0")
    assert res.error("tau0") < 1.0


def _msd_eq6(t, d0, tau0, tau_v):
    beta = tau0 / tau_v
    return 6 * d0 * (tau0 * np.log1p(t / tau0) + tau_v * ((1 + t / tau0) ** -beta - 1))


def test_log_msd_slope_eq6():
    t = np.geomspace(1, 1e6, 80)
    r2 = _msd_eq6(t, 2.857, 31.74, 2.857)
    res = log_msd_slope(t, r2, tau0=31.74)
    assert res.window[0] >= 317.4
    assert res["slope"] == pytest.approx(6 * 2.857 * 31.74, rel=0.02)
    with pytest.raises(ValueError):
        log_msd_slope(t, r2)
    # replicas with scattered D0: jackknife error covers the truth
    rng = np.random.default_rng(24)
    d0 = 2.0 * (1 + 0.05 * rng.normal(size=10))
    rows = _msd_eq6(t[None], d0[:, None], 25.0, 2.0)
    rr = log_msd_slope(t, rows, t_min=1e3)
    assert abs(rr["slope"] - 6 * d0.mean() * 25.0) < 0.02 * rr["slope"]
    assert rr.error("slope") == pytest.approx(6 * 25.0 * d0.std(ddof=1) / np.sqrt(10), rel=0.05)


def test_local_exponent_exact_and_seeded():
    x = np.geomspace(1, 1000, 15)
    amps = np.random.default_rng(26).uniform(0.5, 2, size=(30, 1))
    res = local_exponent(x, amps * x**1.5, n_boot=100, rng=1)
    np.testing.assert_allclose(res.exponent, 1.5, rtol=1e-10)
    np.testing.assert_allclose(res.sem, 0.0, atol=1e-10)
    # curved function: d ln y / d ln x of y = x^2/(1+x) is (2+x)/(1+x); check interior points
    # irregular spacing in ln x (as for rounded log-spaced lags)
    xf = np.sort(np.exp(np.random.default_rng(0).uniform(0, np.log(1000), 400)))
    r = local_exponent(xf, (xf**2 / (1 + xf))[None], n_boot=10, rng=0)
    np.testing.assert_allclose(r.exponent[1:-1], ((2 + xf) / (1 + xf))[1:-1], rtol=1e-3)
    # seeded: reproducible; different seeds differ
    rng = np.random.default_rng(27)
    s = x[None] ** rng.normal(1.0, 0.1, size=(40, 1))
    a = local_exponent(x, s, n_boot=200, rng=5)
    b = local_exponent(x, s, n_boot=200, rng=5)
    c = local_exponent(x, s, n_boot=200, rng=6)
    np.testing.assert_array_equal(a.sem, b.sem)
    assert not np.array_equal(a.sem, c.sem)
    assert np.all(a.sem > 0) and np.all(a.ci_low < a.ci_high)
    assert np.all((a.ci_low < a.exponent) & (a.exponent < a.ci_high))


def test_local_exponent_bootstrap_error_matches_scatter():
    rng = np.random.default_rng(28)
    x = np.geomspace(1, 100, 8)
    est, sems = [], []
    for _ in range(100):
        s = np.exp(rng.normal(0, 0.3, size=(50, 1))) * x[None] ** rng.normal(1.0, 0.2, size=(50, 1))
        r = local_exponent(x, s, n_boot=150, rng=rng)
        est.append(r.exponent[4])
        sems.append(r.sem[4])
    assert np.mean(sems) == pytest.approx(np.std(est), rel=0.25)


def test_tamsd_exponents():
    rng = np.random.default_rng(29)
    # Brownian: d ln<delta^2>/d ln Delta = 1, no aging: d ln<delta^2>/d ln t = 0
    x = np.cumsum(rng.normal(size=(1, 1025, 200, 3)), axis=1)
    res = tamsd(x, 1.0, lags=[1, 2, 4, 8, 16], lengths=[64, 128, 256, 512, 1024],
                keep_per_particle=True)
    e_lag = tamsd_exponent(res, length=1024, n_boot=200, rng=0)
    assert np.all(np.abs(e_lag.exponent - 1) < 5 * e_lag.sem + 0.02)
    e_age = tamsd_exponent(res, lag=4, n_boot=200, rng=0)
    assert np.all(np.abs(e_age.exponent) < 5 * e_age.sem + 0.02)
    assert e_age.n_units == 200
    # ballistic: exponent 2
    v = rng.normal(size=(3, 1, 20, 3))
    xb = v * np.arange(200.0)[None, :, None, None]
    rb = tamsd(xb, 1.0, lags=[1, 3, 10, 30], lengths=[199])
    eb = tamsd_exponent(rb, length=199, n_boot=50, rng=0)
    np.testing.assert_allclose(eb.exponent, 2.0, rtol=1e-8)
    assert eb.n_units == 3
    with pytest.raises(ValueError):
        tamsd_exponent(tamsd(x[:, :100], 1.0), lag=4)
    with pytest.raises(ValueError):
        tamsd_exponent(res, lag=4, length=100)
