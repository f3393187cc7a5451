"""Underdamped scaled Brownian motion, Eqs. (8)-(9): closed forms against ODE/quadrature (the slow references in
a job beside the other tests: tests/background.py)."""

import warnings

import numpy as np
import pytest
from scipy import integrate

import background

from gg_taichi.theory import (
    c_beta, kinetic_parameters, sbm_diffusivity, sbm_msd, sbm_tamsd, sbm_tau_v,
    sbm_velocity_correlation, sbm_velocity_variance, tamsd, tamsd_sbm_part,
    ultraslow_sbm_msd_long_time, ultraslow_sbm_tamsd_asymptote, ultraslow_velocity_correlation,
    velocity_correlation,
)

KP = kinetic_parameters(1000, 40.0, 1.0, 1.0, 1.0, 0.8)
P = (KP.tau0, KP.tau_v0, KP.D0)     # beta = 11.14
SMALL = (10.0, 1.0, 1.0)            # beta = 10, cheap brute-force checks


def ode_variance(t, tau0, tau_v0, D0, alpha, w0):
    """<v_x^2>(t) from d<v^2>/dt = -2<v^2>/tau_v + 2D/tau_v^2 (independent integration)."""
    def rhs(s, y):
        return [-2 * y[0] / sbm_tau_v(s, tau0, tau_v0, alpha)
                + 2 * sbm_diffusivity(s, tau0, D0, alpha) / sbm_tau_v(s, tau0, tau_v0, alpha) ** 2]
    sol = integrate.solve_ivp(rhs, (0.0, t[-1]), [w0], t_eval=t, method="Radau", rtol=1e-12, atol=1e-16)
    assert sol.success
    return sol.y[0]


def dblquad(f, a, b, g, h, epsrel=1e-10):
    with warnings.catch_warnings():
        warnings.simplefilter("error", integrate.IntegrationWarning)
        return integrate.dblquad(f, a, b, g, h, epsabs=0.0, epsrel=epsrel)[0]


# ------------------------------------------------------------------ the brute-force references, in a job
T_VARIANCE = [0.1, 1.0, 10.0, 100.0, 1e3]  # times of <v^2> against the ODE
VARIANCE_CASES = [(alpha, v2) for alpha in (0.0, 1 / 6, 0.5) for v2 in (None, 0.3)]  # (alpha, v2_initial)
MSD_CASES = [(t, alpha) for t in (0.3, 4.0, 40.0) for alpha in (0.0, 1 / 6)]  # (t, alpha) of the MSD's dblquad


def references() -> dict:
    """The job (a child process beside the other tests: tests/background.py): the ODE's <v^2> at T_VARIANCE for
    each VARIANCE_CASES entry, and 6 x the double integral of the correlator for each MSD_CASES entry, keyed by
    repr of the case."""
    out = {}
    for alpha, v2 in VARIANCE_CASES:
        w0 = KP.D0 / KP.tau_v0 if v2 is None else v2
        out[repr((alpha, v2))] = ode_variance(np.array(T_VARIANCE), *P, alpha, w0).tolist()
    for t, alpha in MSD_CASES:
        c = lambda t1, t2: sbm_velocity_correlation(t1, t2, *SMALL, alpha=alpha)  # noqa: E731
        out[repr((t, alpha))] = 6 * dblquad(c, 0.0, t, lambda x: 0.0, lambda x: x)
    return out


JOBS = {"sbm-theory-references": background.call("test_sbm:references", job_path=background.paths_of(__file__))}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return background.value("sbm-theory-references", JOBS, tmp_path_factory)


# ------------------------------------------------------------------ <v^2> and correlator
@pytest.mark.background("sbm-theory-references")
@pytest.mark.parametrize("alpha", [0.0, 1 / 6, 0.5])
@pytest.mark.parametrize("v2_initial", [None, 0.3])
def test_velocity_variance_against_ode(alpha, v2_initial, reference):
    t = np.array(T_VARIANCE)
    got = sbm_velocity_variance(t, *P, alpha=alpha, v2_initial=v2_initial)
    assert got == pytest.approx(np.array(reference[repr((alpha, v2_initial))]), rel=1e-7)


def test_variance_follows_temperature_with_a_lag():
    """alpha = 0: <v^2> -> beta/(beta-1) T(t)/m, not T(t)/m."""
    tau0, tau_v0, D0 = P
    t = 1e3 * tau0
    T_over_m = D0 / tau_v0 / (1 + t / tau0) ** 2
    assert sbm_velocity_variance(t, *P) / T_over_m == pytest.approx(KP.beta / (KP.beta - 1), rel=1e-12)


@pytest.mark.parametrize("alpha", [0.0, 1 / 6])
def test_correlator_decays_with_the_local_tau_v(alpha):
    t1, t2, h = 5.0, np.array([5.5, 8.0, 40.0]), 1e-5
    c = lambda s: np.asarray(sbm_velocity_correlation(t1, s, *P, alpha=alpha))
    dc = (c(t2 + h) - c(t2 - h)) / (2 * h)
    assert dc == pytest.approx(-c(t2) / np.asarray(sbm_tau_v(t2, KP.tau0, KP.tau_v0, alpha)), rel=1e-6)
    assert c(t1) == pytest.approx(sbm_velocity_variance(t1, *P, alpha=alpha), rel=1e-14)
    assert sbm_velocity_correlation(t2, t1, *P, alpha=alpha) == pytest.approx(c(t2))


def test_eq9_exact_for_its_initial_condition_and_asymptotic_for_thermal_start():
    tau0, tau_v0, D0 = P
    beta = KP.beta
    K = beta / (beta - 1) * D0 / tau_v0
    t1 = np.array([0.0, 2.0, 30.0, 300.0])[:, None]
    t2 = t1 + np.array([0.0, 1.0, 10.0])[None, :]
    eq9 = np.asarray(ultraslow_velocity_correlation(t1, t2, *P))
    assert sbm_velocity_correlation(t1, t2, *P, v2_initial=K) == pytest.approx(eq9, rel=1e-12)
    thermal = np.asarray(sbm_velocity_correlation(t1, t2, *P))
    x1, x2 = 1 + t1 / tau0, 1 + t2 / tau0
    # the only difference is the start transient -(D0/tau_v0)/(beta-1) (x1 x2)^-beta
    assert thermal - eq9 == pytest.approx(-D0 / tau_v0 / (beta - 1) * (x1 * x2) ** -beta, rel=1e-9, abs=1e-15)
    assert thermal[-1] == pytest.approx(eq9[-1], rel=1e-12)


def test_eq9_coincides_with_eq5_for_large_beta():
    """Main text: Eq. (9) -> Eq. (5) for beta >> 1 (relative difference O(1/beta))."""
    devs = []
    for beta in (20.0, 200.0):
        tau0 = 50.0
        p = (tau0, tau0 / beta, tau0 / beta)          # T0/m = 1
        t1, t2 = 30.0, 30.0 + 2 * tau0 / beta          # two correlation times apart
        devs.append(ultraslow_velocity_correlation(t1, t2, *p) / velocity_correlation(t1, t2, *p) - 1)
    assert abs(devs[1]) < 0.02
    assert devs[0] / devs[1] == pytest.approx(10, rel=0.1)


# ------------------------------------------------------------------ MSD
@pytest.mark.background("sbm-theory-references")
@pytest.mark.parametrize("t", [0.3, 4.0, 40.0])
@pytest.mark.parametrize("alpha", [0.0, 1 / 6])
def test_msd_is_the_double_integral_of_the_correlator(t, alpha, reference):
    expected = reference[repr((t, alpha))]
    assert sbm_msd(t, *SMALL, alpha=alpha, method="numeric") == pytest.approx(expected, rel=1e-7)
    if alpha == 0.0:
        assert sbm_msd(t, *SMALL, method="analytic") == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("v2_initial", [None, 0.2])
def test_msd_analytic_equals_numeric(v2_initial):
    t = np.array([0.01, 1.0, 100.0, 1e4, 1e6])
    a = sbm_msd(t, *P, v2_initial=v2_initial, method="analytic")
    n = sbm_msd(t, *P, v2_initial=v2_initial, method="numeric")
    assert a == pytest.approx(n, rel=1e-7)


def test_msd_limits():
    tau0, tau_v0, D0 = P
    t = np.array([1e-4, 1e-3]) * tau_v0
    err = np.asarray(sbm_msd(t, *P)) / (3 * D0 / tau_v0 * t ** 2) - 1   # ballistic, <v^2> = T0/m
    assert np.all(np.abs(err) < 1e-3) and err[1] / err[0] == pytest.approx(10, rel=0.02)
    t = np.array([1e6, 1e8]) * tau0
    r = np.asarray(sbm_msd(t, *P)) / ultraslow_sbm_msd_long_time(t, *P)
    assert abs(r[1] - 1) < abs(r[0] - 1) < 1e-2
    # the logarithm's amplitude is (beta/(beta-1))^2 6 D0 tau0, not 6 D0 tau0
    slope = (sbm_msd(t[1], *P) - sbm_msd(t[0], *P)) / np.log(t[1] / t[0])
    assert slope == pytest.approx(6 * D0 * tau0 * (KP.beta / (KP.beta - 1)) ** 2, rel=1e-6)


def test_normal_diffusion_limit_alpha_1():
    """alpha = 1: constant D and tau_v, thermal start = Ornstein-Uhlenbeck steady state."""
    tau0, tau_v0, D0 = P
    t = np.array([0.5, 5.0, 500.0])
    ou = 6 * D0 * (t - tau_v0 * -np.expm1(-t / tau_v0))
    assert sbm_msd(t, *P, alpha=1.0) == pytest.approx(ou, rel=1e-7)
    d = np.array([0.5, 5.0, 50.0])
    ou = 6 * D0 * (d - tau_v0 * -np.expm1(-d / tau_v0))
    assert sbm_tamsd(d, 500.0, *P, alpha=1.0) == pytest.approx(ou, rel=1e-6)   # ergodic


# ------------------------------------------------------------------ TAMSD
def test_tamsd_against_brute_force_triple_integral():
    """Eq. (3)'s TAMSD as the triple integral of the correlator, by Gauss-Legendre in each variable:
    (6/(t-d)) int_0^{t-d} ds int_s^{s+d} dt1 <v^2>(t1) int_{t1}^{s+d} dt2 exp(-[Lambda(t2) - Lambda(t1)])
    with Lambda(t2) - Lambda(t1) = int_{t1}^{t2} du / tau_v(u) (the correlator's product form, so <v^2> -- a
    quadrature a point for alpha != 0 -- is needed at the (s, t1) nodes only). Every integrand is smooth
    (t1 <= t2), so 16 nodes a variable reach ~1e-13; sbm_tamsd takes an ODE and a double quadrature."""
    d, t = 2.0, 8.0
    x, w = np.polynomial.legendre.leggauss(16)
    x, w = (x + 1) / 2, w / 2  # on [0, 1]
    s = (t - d) * x  # (s,)
    t1 = s[:, None] + d * x[None, :]  # (s, t1)
    v2 = sbm_velocity_variance(t1, *SMALL, alpha=1 / 6)
    t2 = t1[..., None] + (s[:, None, None] + d - t1[..., None]) * x  # (s, t1, t2)
    u = t1[..., None, None] + (t2 - t1[..., None])[..., None] * x  # (s, t1, t2, u)
    log_decay = (t2 - t1[..., None]) * ((1.0 / sbm_tau_v(u, SMALL[0], SMALL[1], alpha=1 / 6)) @ w)
    decay = np.exp(-log_decay)
    inner = (s[:, None] + d - t1) * (decay @ w)  # int_{t1}^{s+d} dt2
    expected = 6 * (t - d) * d * (w @ ((v2 * inner) @ w)) / (t - d)
    assert sbm_tamsd(d, t, *SMALL, alpha=1 / 6) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("v2_initial", [None, 0.2])
def test_tamsd_analytic_equals_numeric(v2_initial):
    d = np.array([0.1, 10.0, 1e3, 9e4])
    a = sbm_tamsd(d, 1e5, *P, v2_initial=v2_initial, method="analytic")
    n = sbm_tamsd(d, 1e5, *P, v2_initial=v2_initial, method="numeric")
    assert a == pytest.approx(n, rel=2e-6)


@pytest.mark.parametrize("alpha", [0.0, 1 / 6])
def test_tamsd_limits(alpha):
    t = 2e3
    assert sbm_tamsd(t, t, *P, alpha=alpha) == pytest.approx(sbm_msd(t, *P, alpha=alpha), rel=1e-10)
    # short lags: Delta^2 times the time-averaged 3 <v_x^2>
    with warnings.catch_warnings():
        warnings.simplefilter("error", integrate.IntegrationWarning)
        mean_v2 = 3 * integrate.quad(lambda s: sbm_velocity_variance(s, *P, alpha=alpha), 0, t,
                                     epsrel=1e-10, limit=200, points=[1, 10, 100])[0] / t
    d = 1e-2
    assert sbm_tamsd(d, t, *P, alpha=alpha) == pytest.approx(mean_v2 * d ** 2, rel=0.4 * d / KP.tau_v0)


def test_tamsd_asymptote_and_aging():
    """tau0 << Delta << t: ~ (beta/(beta-1))^2 6 D0 tau0 C(beta-1) Delta/t; the A term of (S2)
    does not vanish for underdamped SBM, so log(t/Delta) of overdamped SBM (S5) is absent."""
    ratios = [sbm_tamsd(d, t, *P) / ultraslow_sbm_tamsd_asymptote(d, t, *P)
              for d, t in [(1e5, 1e9), (1e7, 1e12)]]
    assert abs(ratios[1] - 1) < abs(ratios[0] - 1) < 2e-3
    d = 1e6
    aging = sbm_tamsd(d, 1e12, *P) / sbm_tamsd(d, 1e11, *P)
    assert aging == pytest.approx(0.1, rel=1e-4)                       # pure 1/t
    overdamped = tamsd_sbm_part(d, 1e12, KP.tau0, KP.D0) / tamsd_sbm_part(d, 1e11, KP.tau0, KP.D0)
    assert overdamped == pytest.approx(0.1 * (np.log(1e6) + 1) / (np.log(1e5) + 1), rel=1e-3)
    # relation to the granular gas: (beta/(beta-1))^2 C(beta-1)/C(beta) ~ 1.17 for the scene
    r = sbm_tamsd(1e7, 1e12, *P) / tamsd(1e7, 1e12, *P)
    beta = KP.beta
    assert r == pytest.approx((beta / (beta - 1)) ** 2 * c_beta(beta - 1) / c_beta(beta), rel=1e-4)


def test_vectorisation_and_errors():
    out = sbm_tamsd(np.array([1.0, 10.0])[:, None], np.array([100.0, 1e3, 1e4]), *P)
    assert out.shape == (2, 3)
    assert isinstance(sbm_msd(3.0, *P), float)
    with pytest.raises(ValueError):
        sbm_msd(1.0, *P, alpha=0.5, method="analytic")
    with pytest.raises(ValueError):
        sbm_tamsd(2.0, 1.0, *P)
