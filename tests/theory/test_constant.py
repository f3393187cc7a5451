"""Constant restitution: Eqs. (1)-(6) and (S1)-(S9) against limits and quadratures."""

import warnings

import numpy as np
import pytest
from scipy import integrate

from gg_taichi.theory import (
    ballistic_correlation, c_beta, diffusivity, haff_temperature, kinetic_parameters, msd,
    msd_ballistic, msd_long_time, rescaled_time, tamsd, tamsd_asymptote, tamsd_sbm_part,
    tamsd_sbm_part_asymptote, tamsd_xi, velocity_correlation,
)
from gg_taichi.theory.constant import _quad

KP = kinetic_parameters(1000, 40.0, 1.0, 1.0, 1.0, 0.8)
P = (KP.tau0, KP.tau_v0, KP.D0)          # paper scene, a2-corrected tau0
P_MAXWELL = (KP.tau0_maxwell, KP.tau_v0, KP.D0)


def quad(f, a, b, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", integrate.IntegrationWarning)
        return integrate.quad(f, a, b, epsabs=0.0, epsrel=1e-11, limit=200, **kw)[0]


def dblquad(f, a, b, g, h):
    """int_a^b dx int_g(x)^h(x) dy f(y, x)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", integrate.IntegrationWarning)
        return integrate.dblquad(f, a, b, g, h, epsabs=0.0, epsrel=1e-10)[0]


# ------------------------------------------------------------------ Eqs. 1-2, 4-5
def test_haff_law_solves_the_cooling_equation():
    T0, tau0, h = 1.7, KP.tau0, 1e-4
    t = np.array([1.0, 30.0, 300.0])
    dT = (np.asarray(haff_temperature(t + h, T0, tau0)) - haff_temperature(t - h, T0, tau0)) / (2 * h)
    T = np.asarray(haff_temperature(t, T0, tau0))
    # dT/dt = -(2/tau0) T^{3/2}/T0^{1/2}: the cooling rate is ~ collision rate ~ sqrt(T)
    assert dT == pytest.approx(-2.0 / tau0 * T ** 1.5 / np.sqrt(T0), rel=1e-7)
    assert haff_temperature(0.0, T0, tau0) == T0
    assert haff_temperature(tau0, T0, tau0) == pytest.approx(T0 / 4)


def test_diffusivity_is_T_tau_v_over_m():
    t = np.geomspace(1e-2, 1e5, 8)
    T = np.asarray(haff_temperature(t, 1.0, KP.tau0))
    tau_v = KP.tau_v0 * np.sqrt(1.0 / T)         # tau_v ~ tau_c ~ T^-1/2
    assert diffusivity(t, KP.tau0, KP.D0) == pytest.approx(T * tau_v / 1.0, rel=1e-12)


def test_velocity_correlation_is_the_rescaled_exponential():
    tau0, tau_v0, D0 = P
    t1 = np.array([0.0, 1.0, 50.0, 2000.0])[:, None]
    t2 = np.array([0.0, 3.0, 80.0, 1e4])[None, :]
    c = velocity_correlation(t1, t2, tau0, tau_v0, D0)
    assert c.shape == (4, 4)
    # Eq. (4) in tau, times d tau/dt at both ends (v_real = v_tau d tau/dt)
    dtau = lambda t: 1.0 / (1.0 + t / tau0)
    expected = (D0 / tau_v0 * dtau(t1) * dtau(t2)
                * np.exp(-np.abs(rescaled_time(t2, tau0) - rescaled_time(t1, tau0)) / tau_v0))
    assert c == pytest.approx(expected, rel=1e-12)
    # equal times: <v_x^2> = T(t)/m
    t = np.array([0.0, 10.0, 1e3])
    assert velocity_correlation(t, t, *P) == pytest.approx(haff_temperature(t, 1.0, tau0), rel=1e-12)
    assert velocity_correlation(3.0, 7.0, *P) == velocity_correlation(7.0, 3.0, *P)


# ------------------------------------------------------------------ Eq. 6
@pytest.mark.parametrize("t", [0.5, 5.0, 60.0, 400.0])
def test_msd_is_the_double_integral_of_eq5(t):
    c = lambda t1, t2: velocity_correlation(t1, t2, *P)
    assert msd(t, *P) == pytest.approx(6.0 * dblquad(c, 0.0, t, lambda x: 0.0, lambda x: x), rel=1e-8)


def test_msd_ballistic_limit():
    t = np.array([1e-4, 1e-3]) * KP.tau_v0
    err = 1.0 - np.asarray(msd(t, *P)) / msd_ballistic(t, KP.tau_v0, KP.D0)
    assert np.all(np.abs(err) < 1e-3)
    assert err[1] / err[0] == pytest.approx(10.0, rel=1e-2)   # the correction is O(t)


def test_msd_long_time_logarithm():
    tau0, tau_v0, D0 = P
    t = np.array([1e4, 1e6]) * tau0
    diff = np.asarray(msd(t, *P)) - msd_long_time(t, tau0, D0)
    # Eq. (6) - 6 D0 tau0 log(t/tau0) = 6 D0 (tau0^2/t - tau_v0) + O(t^-2, t^-beta)
    assert diff == pytest.approx(6.0 * D0 * (tau0 ** 2 / t - tau_v0), rel=1e-7)
    assert msd(t[1], *P) / msd_long_time(t[1], tau0, D0) == pytest.approx(1, abs=1e-2)


# ------------------------------------------------------------------ S1-S4
@pytest.mark.parametrize("t, delta", [(10.0, 4.0), (300.0, 20.0), (2000.0, 700.0)])
def test_S2_against_double_quadrature(t, delta):
    c = lambda t1, t2: velocity_correlation(t1, t2, *P)
    expected = 3.0 * dblquad(c, t, t + delta, lambda x: 0.0, lambda x: t)
    assert ballistic_correlation(t, delta, *P) == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("delta, t", [(1.0, 50.0), (30.0, 400.0), (500.0, 2e4), (9e3, 1e4)])
def test_S1_equals_S3(delta, t):
    """S1 with Eq. (6) and (S2) integrated numerically equals (S4) closed form + Xi."""
    f = lambda s: msd(s + delta, *P) - msd(s, *P) - 2.0 * ballistic_correlation(s, delta, *P)
    s1 = _quad(f, 0.0, t - delta, 1.0) / (t - delta)
    assert tamsd(delta, t, *P) == pytest.approx(s1, rel=1e-8)


@pytest.mark.parametrize("delta, t", [(0.01, 10.0), (5.0, 50.0), (1e3, 1e5), (9.9e4, 1e5)])
def test_S4_closed_form_against_its_integral(delta, t):
    tau0, _, D0 = P
    f = lambda s: np.log((tau0 + s + delta) / (s + tau0))
    expected = 6.0 * D0 * tau0 * quad(f, 0.0, t - delta) / (t - delta)
    assert tamsd_sbm_part(delta, t, tau0, D0) == pytest.approx(expected, rel=1e-9)


def _xi_by_adaptive_quadrature(delta, t, tau0, tau_v0, D0):
    """Xi of Eq. (S3) by scipy quad on 4^k-split intervals, one (delta, t) pair at a time."""
    beta = tau0 / tau_v0
    f = lambda s, d: 6.0 * D0 * tau_v0 * np.expm1(-beta * np.log1p(d / (s + tau0)))
    return np.array([f(0.0, d) if d == t else _quad(lambda s: f(s, d), 0.0, t - d, min(tau0, d)) / (t - d)
                     for d in delta])


@pytest.mark.parametrize("params", [P, (1.0, 50.0, 1.0), (500.0, 0.1, 3.0), (1e-2, 1e-2, 1.0)],
                         ids=["paper", "beta-0.02", "beta-5000", "tiny-tau0"])
@pytest.mark.parametrize("t", [10.0, 1e3, 1e7])
def test_xi_gauss_legendre_equals_adaptive_quadrature(params, t):
    """The vectorised log-panel Gauss-Legendre Xi against adaptive quad, lags 1e-6 t ... t (limit included)."""
    d = np.concatenate([np.geomspace(1e-6 * t, t, 25), [t * (1 - 1e-9), t]])
    assert np.asarray(tamsd_xi(d, t, *params)) == pytest.approx(_xi_by_adaptive_quadrature(d, t, *params),
                                                                rel=1e-12, abs=0.0)


def test_log_time_average_known_integral():
    """(1/T) int_0^T ds / (s + a + d) = ln(1 + T/(a + d)) / T, over scales 1e-8 ... 1e8 of T/a."""
    from gg_taichi.theory.constant import _log_time_average

    a = 3.0
    d = np.geomspace(1e-6, 1e6, 40)
    for T in (1e-8 * a, 1.0, 1e8 * a):
        got = np.asarray(_log_time_average(d, d + T, lambda s, dd: 1.0 / (s + a + dd), a))
        assert got == pytest.approx(np.log1p(T / (a + d)) / T, rel=1e-13, abs=0.0)


def test_xi_is_negative_and_bounded():
    d = np.geomspace(0.1, 9e4, 7)
    xi = np.asarray(tamsd_xi(d, 1e5, *P))
    assert np.all(xi < 0) and np.all(xi > -6.0 * KP.D0 * KP.tau_v0)


def test_lag_equal_to_length_gives_the_msd():
    t = 5e3
    assert tamsd(t, t, *P) == pytest.approx(msd(t, *P), rel=1e-12)
    assert tamsd(t * (1 - 1e-7), t, *P) == pytest.approx(msd(t, *P), rel=1e-5)   # continuity


def test_short_lag_is_ballistic():
    """Delta -> 0: <delta^2> -> Delta^2 (1/t) int_0^t <v^2>(t') dt' with <v^2> = 3 T(t)/m."""
    tau0, tau_v0, D0 = P
    t = 1e4
    mean_v2 = 3.0 * D0 / tau_v0 * tau0 * (1.0 - 1.0 / (1.0 + t / tau0)) / t
    for d in (1e-3, 1e-2):
        assert tamsd(d, t, *P) == pytest.approx(mean_v2 * d ** 2, rel=0.5 * d / tau_v0)  # next order ~ -0.2 Delta/tau_v0


def test_vectorised_over_lag_and_length():
    d = np.array([1.0, 10.0, 100.0])[:, None]
    t = np.array([200.0, 1e3, 1e4, 1e5])[None, :]
    out = tamsd(d, t, *P)
    assert out.shape == (3, 4)
    assert out[1, 2] == tamsd(10.0, 1e4, *P)
    assert isinstance(tamsd(10.0, 1e3, *P), float)
    # aging: decreasing in t, increasing in delta
    assert np.all(np.diff(out, axis=1) < 0) and np.all(np.diff(out, axis=0) > 0)
    with pytest.raises(ValueError):
        tamsd(2.0, 1.0, *P)


# ------------------------------------------------------------------ S5-S9
def test_S5_limit():
    tau0, _, D0 = P
    ratio = [tamsd_sbm_part(d, t, tau0, D0) / tamsd_sbm_part_asymptote(d, t, tau0, D0)
             for d, t in [(1e5, 1e9), (1e7, 1e12)]]
    assert abs(ratio[1] - 1) < abs(ratio[0] - 1) < 3e-4
    assert ratio[1] == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize("beta", [1.5, 4.0, 11.1374, 40.0])
def test_c_beta_is_the_S8_integral(beta):
    f = lambda y: np.log(y) / (1.0 + y) ** (beta + 2.0)
    integral = quad(f, 0.0, 1.0) + quad(f, 1.0, np.inf)
    assert c_beta(beta) == pytest.approx(-(beta + 1.0) * integral, rel=1e-9)


def test_S7_integration_by_parts():
    """I(t, Delta) of (S6) by quadrature equals its by-parts form (S7) with the finite C."""
    beta, t, d = 11.1374, 1e4, 50.0
    y0 = d / (t - d)
    direct = quad(lambda y: 1.0 / (y ** 2 * (1 + y) ** beta), y0, np.inf)
    c_finite = -(beta + 1) * quad(lambda y: np.log(y) / (1 + y) ** (beta + 2), y0, np.inf)
    parts = ((t - d) / d * (1 - d / t) ** beta + beta * np.log(y0) * (1 - d / t) ** (beta + 1)
             + beta * c_finite)
    assert direct == pytest.approx(parts, rel=1e-9)


def test_S3_tends_to_S9():
    ratios = [tamsd(d, t, *P) / tamsd_asymptote(d, t, *P)
              for d, t in [(1e4, 1e7), (1e5, 1e9), (1e6, 1e10), (1e7, 1e12)]]
    assert np.all(np.diff(np.abs(np.subtract(ratios, 1))) < 0)   # monotone approach
    assert ratios[-1] == pytest.approx(1.0, abs=5e-5)
    # without C(beta) (Eq. 7 of the main text) the amplitude would be 3x off
    assert tamsd(1e7, 1e12, *P) / (6 * KP.D0 * KP.tau0 * 1e7 / 1e12) == pytest.approx(c_beta(KP.beta), rel=1e-4)


def test_notes_values_at_t_1e5():
    lags = np.array([100.0, 1000.0, 1e4])
    # Notes: 1.27, 15.6, 152 and asymptote 1.65, 16.5, 165. Those digits are reproduced
    # with the Maxwellian tau0 = 31.74 (beta = 11.11); the a2-corrected tau0 = 31.81 gives
    # 1.270, 15.63, 152.66 (the last rounds to 153).
    got = np.asarray(tamsd(lags, 1e5, *P_MAXWELL))
    assert [round(got[0], 2), round(got[1], 1), round(got[2])] == [1.27, 15.6, 152]
    asym = np.asarray(tamsd_asymptote(lags, 1e5, *P_MAXWELL))
    assert [round(asym[0], 2), round(asym[1], 1), round(asym[2])] == [1.65, 16.5, 165]
    got_a2 = np.asarray(tamsd(lags, 1e5, *P))
    assert [round(got_a2[0], 2), round(got_a2[1], 1)] == [1.27, 15.6]
    assert got_a2[2] == pytest.approx(152.66, abs=0.01)
    asym_a2 = np.asarray(tamsd_asymptote(lags, 1e5, *P))
    assert [round(asym_a2[0], 2), round(asym_a2[1], 1), round(asym_a2[2])] == [1.65, 16.5, 165]
    assert np.all(got < asym) and np.all(got_a2 < asym_a2)     # approached from below


def test_quadrature_warnings_are_errors():
    with pytest.raises(integrate.IntegrationWarning):
        _quad(lambda x: 1.0 / x, 0.0, 1.0, 0.0)


def test_long_time_forms_of_haff_and_of_the_log_msd():
    from gg_taichi.theory import haff_temperature, haff_temperature_long_time, msd_log_slope, msd_long_time

    t = np.array([1e6, 1e7])
    assert haff_temperature_long_time(t, 2.0, 10.0) == pytest.approx(haff_temperature(t, 2.0, 10.0), rel=3e-5)
    slope = (msd_long_time(1e6, 10.0, 0.3) - msd_long_time(1e5, 10.0, 0.3)) / np.log(10.0)
    assert msd_log_slope(10.0, 0.3) == pytest.approx(slope, rel=1e-12) == 6 * 0.3 * 10.0
