"""Viscoelastic restitution: long-time laws, (S10)/(S11) and the bounds (S16)/(S18)."""

import warnings

import numpy as np
import pytest
from scipy import integrate

from gg_taichi.theory import (
    collision_time, kinetic_parameters, viscoelastic_bound_ballistic, viscoelastic_bound_sbm,
    viscoelastic_msd, viscoelastic_msd_long_time, viscoelastic_rescaled_time,
    viscoelastic_tamsd, viscoelastic_tamsd_sbm_asymptote, viscoelastic_tamsd_sbm_part,
    viscoelastic_tamsd_xi, viscoelastic_tau0, viscoelastic_temperature,
    viscoelastic_temperature_long_time,
)
from gg_taichi.theory.constant import _quad

FIG_S1 = (25.0, 2.0, 2.0)  # tau0, tau_v0, D0 of Fig. S1
SCENE = dict(n_particles=1000, box_length=40.0, radius=1.0, mass=1.0)


def quad(f, a, b):
    with warnings.catch_warnings():
        warnings.simplefilter("error", integrate.IntegrationWarning)
        return integrate.quad(f, a, b, epsabs=0.0, epsrel=1e-11, limit=200)[0]


def cooling_rate(eps, T, n_particles, box_length, radius, mass):
    """zeta = -dT/dt / T from the Maxwellian energy-loss integral (independent of the module).

    Energy lost per collision (m/4)(1 - eps(g_n)^2) g_n^2, collision rate per volume
    (1/2) n^2 chi sigma^2 |g.k| over the Maxwellian of g (variance 2T/m per component).
    """
    n = n_particles / box_length ** 3
    chi_sigma2 = 1.0 / (4.0 * np.sqrt(np.pi) * n * np.sqrt(T / mass)
                        * collision_time(n_particles, box_length, radius, mass, T))
    pg = lambda g: 4 * np.pi * g ** 2 * (mass / (4 * np.pi * T)) ** 1.5 * np.exp(-mass * g ** 2 / (4 * T))
    inner = lambda g: 2 * np.pi * quad(lambda mu: (g * mu) ** 3 * (1 - eps(g * mu) ** 2), 0.0, 1.0)
    vt = np.sqrt(T / mass)
    loss = 0.5 * n ** 2 * chi_sigma2 * mass / 4.0 * quad(lambda g: pg(g) * inner(g), 0.0, 40 * vt)
    return 2.0 * loss / (3.0 * n * T)


def test_cooling_integral_reproduces_haff_for_constant_eps():
    kp = kinetic_parameters(**SCENE, temperature=1.0, restitution=0.8)
    zeta = cooling_rate(lambda v: 0.8, 1.0, **SCENE)
    assert zeta == pytest.approx(2.0 / kp.tau0_maxwell, rel=1e-9)   # T ~ (1+t/tau0)^-2


@pytest.mark.parametrize("T0", [1.0, 7.0])
def test_viscoelastic_tau0_is_leading_order_in_c1(T0):
    devs = []
    for c1 in (1e-3, 1e-4):
        tau0 = viscoelastic_tau0(**SCENE, temperature=T0, c1=c1)
        zeta = cooling_rate(lambda v: 1.0 - c1 * v ** 0.2, T0, **SCENE)
        # T = T0 (1 + t/tau0)^(-5/3)  =>  zeta(T0) = 5/(3 tau0)
        devs.append(zeta * 3.0 * tau0 / 5.0 - 1.0)
    assert abs(devs[0]) < 2e-3
    assert devs[0] / devs[1] == pytest.approx(10.0, rel=1e-2)       # error is O(c1)


def test_viscoelastic_tau0_scaling():
    t1 = viscoelastic_tau0(**SCENE, temperature=1.0, c1=0.01)
    assert viscoelastic_tau0(**SCENE, temperature=32.0, c1=0.01) == pytest.approx(t1 * 32 ** -0.6)
    assert viscoelastic_tau0(**SCENE, temperature=1.0, c1=0.02) == pytest.approx(t1 / 2)


def test_viscoelastic_temperature():
    T0, tau0, h = 2.0, 25.0, 1e-4
    t = np.array([1.0, 100.0, 1e4])
    T = np.asarray(viscoelastic_temperature(t, T0, tau0))
    dT = (np.asarray(viscoelastic_temperature(t + h, T0, tau0)) - viscoelastic_temperature(t - h, T0, tau0)) / (2 * h)
    # dT/dt = -(5/3)(1/tau0) T0^(-3/5) T^(8/5): cooling rate ~ sqrt(T) * T^(1/10)
    assert dT == pytest.approx(-5.0 / (3.0 * tau0) * T0 ** -0.6 * T ** 1.6, rel=1e-7)
    t = np.array([1e6, 1e8]) * tau0
    r = np.asarray(viscoelastic_temperature(t, T0, tau0)) / viscoelastic_temperature_long_time(t, T0, tau0)
    assert r - 1 == pytest.approx(-5.0 / 3.0 * tau0 / t, rel=1e-5)


def test_rescaled_time_and_msd_long_time():
    tau0, tau_v0, D0 = FIG_S1
    t, h = np.array([10.0, 1e3, 1e6]), 1e-5
    dtau = (np.asarray(viscoelastic_rescaled_time(t * (1 + h), tau0))
            - viscoelastic_rescaled_time(t * (1 - h), tau0)) / (2 * h * t)
    T = np.asarray(viscoelastic_temperature_long_time(t, 1.0, tau0))
    assert dtau == pytest.approx(np.sqrt(T), rel=1e-8)           # d tau = sqrt(T/T0) dt
    diff = np.asarray(viscoelastic_msd(t, *FIG_S1)) - viscoelastic_msd_long_time(t, tau0, D0)
    assert diff[1:] == pytest.approx(-6.0 * D0 * tau_v0, rel=1e-9)
    assert viscoelastic_msd(1e-8, *FIG_S1) < viscoelastic_msd_long_time(1e-8, tau0, D0)


@pytest.mark.parametrize("delta, t", [(1e-3, 1.0), (3.0, 100.0), (1e3, 1e5), (9.9e4, 1e5)])
def test_S10_closed_form_against_its_integral(delta, t):
    tau0, _, D0 = FIG_S1
    f = lambda s: (s + delta) ** (1 / 6) - s ** (1 / 6)
    expected = 36 * D0 * tau0 ** (5 / 6) * quad(f, 0.0, t - delta) / (t - delta)
    assert viscoelastic_tamsd_sbm_part(delta, t, tau0, D0) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("delta, t", [(0.5, 20.0), (10.0, 1e3), (2e3, 1e5), (9e4, 1e5)])
def test_S1_route_equals_S10_plus_S11(delta, t):
    """<R^2> and A(t, Delta) of the rescaled-exponential model, averaged as in (S1)."""
    tau0, tau_v0, D0 = FIG_S1
    tau = lambda s: float(viscoelastic_rescaled_time(s, tau0))

    def a_term(s):  # 3 (T0/m) tau_v^2 (1 - e^{-tau(s)/tau_v}) (1 - e^{-L/tau_v})
        return (3 * D0 * tau_v0 * -np.expm1(-tau(s) / tau_v0)
                * -np.expm1(-(tau(s + delta) - tau(s)) / tau_v0))

    f = lambda s: (viscoelastic_msd(s + delta, *FIG_S1) - viscoelastic_msd(s, *FIG_S1) - 2 * a_term(s))
    s1 = _quad(f, 0.0, t - delta, 1e-3 * delta) / (t - delta)
    assert viscoelastic_tamsd(delta, t, *FIG_S1) == pytest.approx(s1, rel=1e-7)


def test_xi_bounds_S17():
    tau0, tau_v0, D0 = FIG_S1
    d = np.geomspace(0.1, 9e4, 8)
    xi = np.asarray(viscoelastic_tamsd_xi(d, 1e5, *FIG_S1))
    assert np.all(xi < 0) and np.all(xi >= -6 * D0 * tau_v0)
    # once tau0 (Delta/tau_v)^(6/5) >> t every t' is decorrelated: Xi -> -6 D0 tau_v0
    assert viscoelastic_tamsd_xi(1e4, 1e5, *FIG_S1) == pytest.approx(-6 * D0 * tau_v0, rel=1e-2)
    assert viscoelastic_tamsd(1e5, 1e5, *FIG_S1) == pytest.approx(viscoelastic_msd(1e5, *FIG_S1), rel=1e-12)


def test_sbm_asymptote_S18():
    """Delta << t: (S10) -> 36 D0 tau0^(5/6) Delta/t^(5/6) [1 - (6/7)(Delta/t)^(1/6)]."""
    tau0, _, D0 = FIG_S1
    for d, t in [(1e3, 1e9), (1e3, 1e15)]:
        corr = 1 - 6 / 7 * (d / t) ** (1 / 6)
        r = viscoelastic_tamsd_sbm_part(d, t, tau0, D0) / viscoelastic_tamsd_sbm_asymptote(d, t, tau0, D0)
        assert r == pytest.approx(corr, abs=2 * d / t)
    # in the range tau_v t^(5/6)/tau0^(5/6) << Delta << t Xi is negligible (S17)
    d, t = 1e15, 1e18
    full, sbm = viscoelastic_tamsd(d, t, *FIG_S1), viscoelastic_tamsd_sbm_part(d, t, tau0, D0)
    assert 0 < 1 - full / sbm < 6 * D0 * FIG_S1[1] / sbm


def test_bounds_are_pure_power_laws():
    d = np.array([10.0, 100.0])
    b1 = np.asarray(viscoelastic_bound_ballistic(d, 1e5, 3.0))
    b2 = np.asarray(viscoelastic_bound_sbm(d, 1e5, 3.0))
    assert b1 == pytest.approx(3.0 * d ** (7 / 6) / 1e5)
    assert b2 == pytest.approx(3.0 * d / 1e5 ** (5 / 6))
    assert viscoelastic_bound_ballistic(10.0, 2e5, 1.0) / viscoelastic_bound_ballistic(10.0, 1e5, 1.0) == pytest.approx(0.5)
    assert viscoelastic_bound_sbm(10.0, 2e5, 1.0) / viscoelastic_bound_sbm(10.0, 1e5, 1.0) == pytest.approx(2 ** (-5 / 6))


def test_crossover_in_trajectory_length():
    """Fig. 3 bottom: at fixed Delta the slope in t goes from -5/6 to -1."""
    ts = np.geomspace(1e3, 1e9, 13)
    y = np.asarray(viscoelastic_tamsd(100.0, ts, *FIG_S1))
    slope = np.diff(np.log(y)) / np.diff(np.log(ts))
    assert slope[0] == pytest.approx(-5 / 6, abs=0.03)
    assert slope[-1] == pytest.approx(-1.0, abs=2e-3)
    assert np.all(np.diff(slope) < 0)


def test_lag_slope_between_the_bounds():
    """Fig. 3 top / Fig. S1: slope in Delta drifts from about 7/6 towards 1."""
    ds = np.geomspace(3.0, 1e4, 8)
    y = np.asarray(viscoelastic_tamsd(ds, 1e5, *FIG_S1))
    slope = np.diff(np.log(y)) / np.diff(np.log(ds))
    assert np.all(np.diff(slope) < 0)
    assert slope[0] == pytest.approx(7 / 6, abs=0.1) and slope[-1] == pytest.approx(1.0, abs=0.1)


def test_viscoelastic_velocity_correlation_is_sqrt_T_times_the_clock_exponential():
    from gg_taichi.theory import viscoelastic_temperature, viscoelastic_velocity_correlation

    tau0, tau_v0 = 20.0, 1.5
    assert viscoelastic_velocity_correlation(0.0, tau0, tau_v0) == pytest.approx(1.0, rel=1e-15)
    t = np.geomspace(1e-2, 1e3, 30)
    def clock(t):  # the rescaled time, d tau = sqrt(T/T0) dt with T ~ (1+t/tau0)^(-5/3)
        return 6 * tau0 * ((1 + t / tau0) ** (1 / 6) - 1)

    h = 1e-5 * t
    assert (clock(t + h) - clock(t - h)) / (2 * h) == pytest.approx(np.sqrt(viscoelastic_temperature(t, 1.0, tau0)),
                                                                    rel=1e-6)  # round-off of the difference
    expected = np.sqrt(viscoelastic_temperature(t, 1.0, tau0)) * np.exp(-clock(t) / tau_v0)
    assert viscoelastic_velocity_correlation(t, tau0, tau_v0) == pytest.approx(expected, rel=1e-12)
