"""Granular gas with viscoelastic restitution: main-text laws and Eqs. (S10)-(S18).

eps(v) = 1 - c1 v^(1/5) + c2 v^(2/5) + ..., v the normal impact speed; the paper's C1
(or the notes' C1 * delta) is ``c1`` here (units velocity^(-1/5)).

Long-time laws of the paper (t >> tau0): T ~ T0 (t/tau0)^(-5/3), D ~ t^(-5/6), rescaled
time tau = 6 tau0^(5/6) t^(1/6) and <R^2> ~ 36 D0 tau0^(5/6) t^(1/6). Eqs. (S10) and (S11)
use that clock from t = 0 with the velocity correlation exp(-|tau2 - tau1|/tau_v0) in the
rescaled time; with it they are exact. The two bounds, Eqs. (S16) and (S18), are scaling
laws with amplitudes the paper leaves open (S16: 36 k2^(1/6) D0 tau0^(5/6) with k2 only
constrained by (S13); S18: the SBM limit, whose amplitude is 36 D0 tau0^(5/6), not the 1
printed in S18).

Array conventions as in :mod:`gg_taichi.theory.constant` (``delta`` lag, ``t`` trajectory
length, 0 <= delta <= t, broadcast together; 3-D MSDs in length^2).
"""

from __future__ import annotations

import math

import numpy as np

from .constant import _lag_and_length, _out, _time_average
from .kinetic import collision_time

#: 1/tau0_visco = VISCO_COOLING_COEFF * c1 (T0/m)^(1/10) / tau_c(0), = 2^(16/5) Gamma(21/10)/20.
VISCO_COOLING_COEFF = 2.0 ** (16.0 / 5.0) * math.gamma(2.1) / 20.0


def viscoelastic_tau0(n_particles, box_length, radius, mass, temperature, c1):
    """Brilliantov-Poeschel cooling time of T(t) = T0 (1 + t/tau0)^(-5/3), LEADING ORDER IN c1.

    Derivation (Maxwellian velocities, Enskog chi, 1 - eps^2 = 2 c1 v^(1/5) + O(c1^2)):
    the energy loss per collision is (m/4)(1 - eps^2) v^2; averaging over Maxwellian pairs
    gives dT/dt = -(1/3) <1-eps^2>_eff T/tau_c with <1-eps^2>_eff = 2 c1 (4T/m)^(1/10)
    Gamma(31/10)/Gamma(3) * (4 * 5/21), hence dT/dt ~ -T^(8/5) and
    1/tau0 = 2^(16/5) Gamma(21/10)/20 * c1 (T0/m)^(1/10) / tau_c(0) ~ 0.4809 c1 (T0/m)^(1/10)/tau_c(0).
    Sonine (a2) and O(c1^2) corrections are neglected. ``temperature`` is T0 = m<v^2>/3.
    """
    tau_c0 = collision_time(n_particles, box_length, radius, mass, temperature)
    return _out(1.0 / (VISCO_COOLING_COEFF * c1 * (np.asarray(temperature, float) / mass) ** 0.1 / tau_c0))


def viscoelastic_temperature(t, T0, tau0):
    """Brilliantov-Poeschel cooling law T(t) = T0 (1 + t/tau0)^(-5/3) (leading order in c1)."""
    return _out(T0 * (1.0 + np.asarray(t, dtype=float) / tau0) ** (-5.0 / 3.0))


def viscoelastic_temperature_long_time(t, T0, tau0):
    """Paper's long-time law T(t) ~ T0 (t/tau0)^(-5/3), t >> tau0 (main text)."""
    return _out(T0 * (np.asarray(t, dtype=float) / tau0) ** (-5.0 / 3.0))


def viscoelastic_velocity_correlation(t, tau0, tau_v0):
    """Normalised velocity autocorrelation from t1 = 0 of the viscoelastic gas, C(0, t)/C(0, 0) =
    sqrt(T(t)/T0) exp(-tau(t)/tau_v0) with T ~ (1+t/tau0)^(-5/3) and the clock tau(t) =
    6 tau0 [(1+t/tau0)^(1/6) - 1] (the analogue of Eq. 5; tau_v0 = 3 tau_c(0)/2)."""
    x = 1.0 + np.asarray(t, dtype=float) / tau0
    return _out(x ** (-5 / 6) * np.exp(-viscoelastic_clock(t, tau0) / tau_v0))


def viscoelastic_clock(t, tau0):
    """The molecular-gas clock of the viscoelastic gas, tau(t) = int_0^t sqrt(T/T0) dt' with T ~ (1+t/tau0)^(-5/3):
    6 tau0 [(1 + t/tau0)^(1/6) - 1] (time; its long-time form is :func:`viscoelastic_rescaled_time`)."""
    return _out(6 * tau0 * ((1.0 + np.asarray(t, dtype=float) / tau0) ** (1 / 6) - 1))


def viscoelastic_rescaled_time(t, tau0):
    """Paper's rescaled time tau = 6 tau0^(5/6) t^(1/6) (time; long-time form of d tau = sqrt(T/T0) dt)."""
    return _out(6.0 * tau0 ** (5.0 / 6.0) * np.asarray(t, dtype=float) ** (1.0 / 6.0))


def viscoelastic_msd(t, tau0, tau_v0, D0):
    """Ensemble MSD with the paper's clock: 6 D0 [tau - tau_v0 (1 - exp(-tau/tau_v0))].

    Same mapping as Eq. (6) with tau = 6 tau0^(5/6) t^(1/6); tends to
    :func:`viscoelastic_msd_long_time` minus 6 D0 tau_v0.
    """
    tau = np.asarray(viscoelastic_rescaled_time(t, tau0))
    return _out(6.0 * D0 * (tau + tau_v0 * np.expm1(-tau / tau_v0)))


def viscoelastic_msd_long_time(t, tau0, D0):
    """Long-time MSD (main text): <R^2> ~ 36 D0 tau0^(5/6) t^(1/6)."""
    return _out(36.0 * D0 * tau0 ** (5.0 / 6.0) * np.asarray(t, dtype=float) ** (1.0 / 6.0))


def _clock_difference(s, d):
    """(s + d)^(1/6) - s^(1/6), accurate for d << s."""
    if s == 0.0:
        return d ** (1.0 / 6.0)
    return s ** (1.0 / 6.0) * np.expm1(np.log1p(d / s) / 6.0)


def viscoelastic_tamsd_sbm_part(delta, t, tau0, D0):
    """SBM part of the time-averaged MSD, Eq. (S10), closed form (length^2).

    216 D0 tau0^(5/6) / (7 (t - Delta)) [t^(7/6) - Delta^(7/6) - (t - Delta)^(7/6)];
    at delta = t the limit 36 D0 tau0^(5/6) t^(1/6).
    """
    d, t = _lag_and_length(delta, t)
    with np.errstate(divide="ignore", invalid="ignore"):
        bracket = -t ** (7.0 / 6.0) * np.expm1(7.0 / 6.0 * np.log1p(-d / t)) - d ** (7.0 / 6.0)
        val = 216.0 * D0 * tau0 ** (5.0 / 6.0) * bracket / (7.0 * (t - d))
    return _out(np.where(d < t, val, 36.0 * D0 * tau0 ** (5.0 / 6.0) * d ** (1.0 / 6.0)))


def viscoelastic_tamsd_xi(delta, t, tau0, tau_v0, D0):
    """Ballistic-correlation part Xi(Delta), Eq. (S11), by quadrature (length^2, <= 0).

    6 D0 tau_v0/(t-Delta) int_0^{t-Delta} [exp(-6 tau0^(5/6) ((t'+Delta)^(1/6) - t'^(1/6))/tau_v0) - 1] dt'.
    """
    k = 6.0 * tau0 ** (5.0 / 6.0) / tau_v0

    def increment(s, d):
        return 6.0 * D0 * tau_v0 * np.expm1(-k * _clock_difference(s, d))

    return _time_average(delta, t, increment, lambda d: 1e-3 * d if d > 0 else 1.0)


def viscoelastic_tamsd(delta, t, tau0, tau_v0, D0):
    """Full time-averaged MSD, Eq. (S3) with (S10) + (S11) (length^2).

    Fig. S1 of the paper uses tau0 = 25, tau_v0 = 2, D0 = 2.
    """
    return _out(np.asarray(viscoelastic_tamsd_sbm_part(delta, t, tau0, D0))
                + np.asarray(viscoelastic_tamsd_xi(delta, t, tau0, tau_v0, D0)))


def viscoelastic_tamsd_sbm_asymptote(delta, t, tau0, D0):
    """Delta << t limit of Eq. (S10): 36 D0 tau0^(5/6) Delta / t^(5/6) (the S18 law with its amplitude)."""
    d, t = _lag_and_length(delta, t)
    return _out(36.0 * D0 * tau0 ** (5.0 / 6.0) * d / t ** (5.0 / 6.0))


def viscoelastic_bound_ballistic(delta, t, amplitude):
    """Intermediate-lag bound, Eq. (S16): amplitude * Delta^(7/6) / t.

    The paper's amplitude is 36 k2^(1/6) D0 tau0^(5/6), k2 only constrained by Eq. (S13).
    """
    d, t = np.broadcast_arrays(np.asarray(delta, dtype=float), np.asarray(t, dtype=float))
    return _out(amplitude * d ** (7.0 / 6.0) / t)


def viscoelastic_bound_sbm(delta, t, amplitude):
    """Long-lag bound, Eq. (S18): amplitude * Delta / t^(5/6) (SBM amplitude 36 D0 tau0^(5/6))."""
    d, t = np.broadcast_arrays(np.asarray(delta, dtype=float), np.asarray(t, dtype=float))
    return _out(amplitude * d / t ** (5.0 / 6.0))
