"""Granular gas with a constant restitution coefficient: Eqs. (1)-(7) and (S1)-(S9).

Parameters shared by all functions (floats, simulation units):

* ``tau0``   Haff time of Eq. (1) (time),
* ``tau_v0`` velocity-correlation time tau_v(0) (time),
* ``D0``     initial self-diffusivity D0 = T0 tau_v(0)/m (length^2/time),

so that T0/m = D0/tau_v0 (length^2/time^2) and beta = tau0/tau_v0. Times ``t``, ``t1``,
``t2``, lags ``delta`` and trajectory lengths ``t`` are arrays (anything NumPy
broadcasts); results have the broadcast shape (a Python float for scalar input).
MSDs are three-dimensional, <R^2> = <x^2 + y^2 + z^2> (length^2); correlators are per
Cartesian component.

Exact vs asymptotic: Eqs. (1), (2), (5), (6), (S2), (S4), Xi (S3) and the full
time-averaged MSD (S1) = (S3) are exact consequences of Haff's law plus the
exponential velocity correlation in the rescaled time tau = tau0 log(1 + t/tau0).
:func:`msd_ballistic`, :func:`msd_long_time`, (S5) and (S9) are limits.
"""

from __future__ import annotations

import warnings

import numpy as np

from .special import digamma


# --------------------------------------------------------------------------- helpers
def _out(x):
    """Return a float for 0-d results, else the array."""
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def _quad(f, a, b, scale, epsrel=1e-10):
    """Integral of scalar ``f`` over [a, b] by scipy ``quad``.

    The interval is split at a + scale * 4^k so that integrands varying on scales from
    ``scale`` up to b - a are resolved. IntegrationWarning is raised as an error.
    """
    a, b = float(a), float(b)
    if not b > a:
        return 0.0
    scale = float(scale)
    pts = [a]
    if scale > 0:
        k = 0
        while a + scale * 4.0 ** k < b:
            pts.append(a + scale * 4.0 ** k)
            k += 1
    pts.append(b)
    from scipy import integrate  # here: its import (~0.7 s with scipy.optimize) is paid only by a quadrature

    total = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", integrate.IntegrationWarning)
        for lo, hi in zip(pts[:-1], pts[1:]):
            total += integrate.quad(f, lo, hi, epsrel=epsrel, epsabs=0.0, limit=200)[0]
    return total


def _lag_and_length(delta, t):
    """Broadcast lag and trajectory length; require 0 <= delta <= t."""
    delta, t = np.broadcast_arrays(np.asarray(delta, dtype=float), np.asarray(t, dtype=float))
    if np.any(delta < 0) or np.any(delta > t):
        raise ValueError("lag times must satisfy 0 <= delta <= t")
    return delta, t


def _time_average(delta, t, increment, scale):
    """(1/(t-delta)) int_0^{t-delta} increment(t', delta) dt' for each (delta, t) pair.

    At delta == t the limit increment(0, delta) is returned (Eq. (3) for delta -> t).
    """
    d, tt = _lag_and_length(delta, t)
    res = np.empty(d.shape)
    for idx in np.ndindex(d.shape):
        di, ti = d[idx], tt[idx]
        if di == ti:
            res[idx] = increment(0.0, di)
        else:
            res[idx] = _quad(lambda s: increment(s, di), 0.0, ti - di, scale(di)) / (ti - di)
    return _out(res)


#: Gauss-Legendre panels of :func:`_log_time_average`: width in ln(s + origin) and nodes per panel
_LOG_PANEL_WIDTH, _LOG_PANEL_NODES = 0.5, 10
#: (Delta, t) pairs per vectorised block of :func:`_log_time_average` (bounds its temporary arrays)
_LOG_BLOCK = 2048


def _log_time_average(delta, t, increment, origin):
    """(1/(t-delta)) int_0^{t-delta} increment(s, delta) ds for each (delta, t) pair, vectorised.

    ``increment(s, d)`` takes arrays (it broadcasts). Gauss-Legendre on panels of equal width in
    x = ln(1 + s/origin), with ds = (origin + s) dx: an integrand that is analytic in s away from
    s <= -origin (as Xi's, whose singularity is at s = -origin - delta) is analytic in x within the
    strip |Im x| < pi, so panels 0.5 wide with 10 nodes converge to rounding error (~1e-15 relative)
    whatever the scales delta and t - delta. At delta == t the limit increment(0, delta) is returned.
    """
    from numpy.polynomial.legendre import leggauss

    d, tt = _lag_and_length(delta, t)
    flat_d, flat_T = d.ravel(), (tt - d).ravel()
    res = np.empty(flat_d.shape)
    nodes, weights = leggauss(_LOG_PANEL_NODES)
    for lo in range(0, flat_d.size, _LOG_BLOCK):
        dd, T = flat_d[lo:lo + _LOG_BLOCK], flat_T[lo:lo + _LOG_BLOCK]
        span = np.log1p(T / origin)                          # x at s = T
        panels = max(1, int(np.ceil(span.max(initial=0.0) / _LOG_PANEL_WIDTH)))
        h = span / panels                                    # each pair's panel width (<= 0.5)
        # x of every node: (pair, panel * node)
        unit = (np.arange(panels)[:, None] + 0.5 * (nodes[None, :] + 1.0)).ravel()
        x = h[:, None] * unit[None, :]
        w = (0.5 * h[:, None]) * np.tile(weights, panels)[None, :]
        u = origin * np.exp(x)                               # origin + s, = ds/dx
        integral = np.sum(increment(u - origin, dd[:, None]) * u * w, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            res[lo:lo + _LOG_BLOCK] = np.where(T > 0, integral / T, increment(np.zeros_like(dd), dd))
    return _out(res.reshape(d.shape))


# --------------------------------------------------------------------------- Eqs. 1-6
def haff_temperature(t, T0, tau0):
    """Haff's law, Eq. (1): T(t) = T0 / (1 + t/tau0)^2 (units of T0)."""
    return _out(T0 / (1.0 + np.asarray(t, dtype=float) / tau0) ** 2)


def diffusivity(t, tau0, D0):
    """Self-diffusivity, Eq. (2): D(t) = T(t) tau_v(t)/m = D0 / (1 + t/tau0)."""
    return _out(D0 / (1.0 + np.asarray(t, dtype=float) / tau0))


def rescaled_time(t, tau0):
    """Molecular-gas time of the mapping d tau = sqrt(T/T0) dt: tau = tau0 log(1 + t/tau0)."""
    return _out(tau0 * np.log1p(np.asarray(t, dtype=float) / tau0))


def velocity_correlation(t1, t2, tau0, tau_v0, D0):
    """Velocity correlator per component, Eq. (5) (length^2/time^2).

    <v(t1) v(t2)> = (T0/m) (1 + t_</tau0)^(beta-1) (1 + t_>/tau0)^(-beta-1), with
    t_< = min(t1, t2), t_> = max(t1, t2), T0/m = D0/tau_v0, beta = tau0/tau_v0.
    """
    t1, t2 = np.broadcast_arrays(np.asarray(t1, dtype=float), np.asarray(t2, dtype=float))
    beta = tau0 / tau_v0
    x1 = 1.0 + np.minimum(t1, t2) / tau0
    x2 = 1.0 + np.maximum(t1, t2) / tau0
    return _out(D0 / tau_v0 * np.exp((beta - 1.0) * np.log(x1) - (beta + 1.0) * np.log(x2)))


def msd(t, tau0, tau_v0, D0):
    """Ensemble MSD, Eq. (6): 6 D0 [tau0 log(1 + t/tau0) + tau_v0 ((1 + t/tau0)^-beta - 1)]."""
    lx = np.log1p(np.asarray(t, dtype=float) / tau0)
    beta = tau0 / tau_v0
    return _out(6.0 * D0 * (tau0 * lx + tau_v0 * np.expm1(-beta * lx)))


def msd_ballistic(t, tau_v0, D0):
    """Short-time limit of Eq. (6), t << tau_v0: <R^2> ~ 3 D0 t^2 / tau_v0 = (3 T0/m) t^2."""
    return _out(3.0 * D0 * np.asarray(t, dtype=float) ** 2 / tau_v0)


def haff_temperature_long_time(t, T0, tau0):
    """Long-time limit of Eq. (1), t >> tau0: T ~ T0 (t/tau0)^-2."""
    return _out(T0 * (np.asarray(t, dtype=float) / tau0) ** -2.0)


def msd_log_slope(tau0, D0):
    """Slope of Eq. (6) against ln t for t >> tau0: d<R^2>/d ln t = 6 D0 tau0 (length^2)."""
    return 6.0 * D0 * tau0


def msd_long_time(t, tau0, D0):
    """Long-time limit of Eq. (6), t >> tau0: <R^2> ~ 6 D0 tau0 log(t/tau0).

    The exact Eq. (6) minus this tends to -6 D0 tau_v0 (a constant), so the ratio tends
    to 1 only logarithmically.
    """
    return _out(msd_log_slope(tau0, D0) * np.log(np.asarray(t, dtype=float) / tau0))


# --------------------------------------------------------------------------- S1-S9
def ballistic_correlation(t, delta, tau0, tau_v0, D0):
    """A(t, Delta) of Eq. (S2) (length^2): 3 int_0^t dt1 int_t^{t+Delta} dt2 <v_x(t1) v_x(t2)>.

    = <R(t) . [R(t+Delta) - R(t)]> = 3 (T0/m) tau_v0^2 [1 - (1+t/tau0)^-beta
      - (1 + Delta/(tau0+t))^-beta + (1 + (t+Delta)/tau0)^-beta].
    """
    t, delta = np.broadcast_arrays(np.asarray(t, dtype=float), np.asarray(delta, dtype=float))
    beta = tau0 / tau_v0
    a = -np.expm1(-beta * np.log1p(t / tau0))            # 1 - (1 + t/tau0)^-beta
    b = -np.expm1(-beta * np.log1p(delta / (tau0 + t)))  # 1 - (1 + Delta/(tau0+t))^-beta
    return _out(3.0 * D0 * tau_v0 * a * b)               # the bracket of (S2) factorises


def tamsd_sbm_part(delta, t, tau0, D0):
    """Overdamped-SBM part <delta_0^2(Delta)> of the time-averaged MSD, Eq. (S4), closed form.

    ``delta`` (lag) and ``t`` (trajectory length) broadcast; 0 <= delta <= t (length^2).
    At delta = t it returns the limit 6 D0 tau0 log(1 + t/tau0).
    """
    d, t = _lag_and_length(delta, t)
    a, b, c = t + tau0, t - d + tau0, d + tau0
    with np.errstate(divide="ignore", invalid="ignore"):
        # (S4) bracket rearranged as Delta log(a/c) - b log(b/a) - tau0 log(c/tau0) for accuracy
        bracket = d * np.log(a / c) - b * np.log1p(-d / a) - tau0 * np.log1p(d / tau0)
        val = 6.0 * D0 * tau0 * bracket / (t - d)
    return _out(np.where(d < t, val, 6.0 * D0 * tau0 * np.log1p(d / tau0)))


def tamsd_sbm_part_asymptote(delta, t, tau0, D0):
    """Limit tau0 << Delta << t of Eq. (S4), Eq. (S5): 6 D0 tau0 (Delta/t) [log(t/Delta) + 1]."""
    d, t = _lag_and_length(delta, t)
    return _out(6.0 * D0 * tau0 * d / t * (np.log(t / d) + 1.0))


def tamsd_xi(delta, t, tau0, tau_v0, D0):
    """Ballistic-correlation part Xi(Delta) of Eq. (S3), by quadrature (length^2, <= 0).

    Xi = 6 D0 tau_v0/(t-Delta) int_0^{t-Delta} [(1 + Delta/(t'+tau0))^-beta - 1] dt', on
    Gauss-Legendre panels in ln(1 + t'/tau0) (:func:`_log_time_average`): all (Delta, t) pairs
    at once, so that a fit of Eqs. S1-S3 (the report's tamsd-full-fit) costs milliseconds.
    """
    beta = tau0 / tau_v0

    def increment(s, d):
        return 6.0 * D0 * tau_v0 * np.expm1(-beta * np.log1p(d / (s + tau0)))

    return _log_time_average(delta, t, increment, float(tau0))


def tamsd(delta, t, tau0, tau_v0, D0):
    """Full time-averaged MSD, Eqs. (S1)-(S3): <delta_0^2> (S4, closed form) + Xi (quadrature).

    ``delta`` (lag) and ``t`` (trajectory length) broadcast, 0 <= delta <= t (length^2);
    at delta = t the value is the ensemble MSD of Eq. (6).
    """
    return _out(np.asarray(tamsd_sbm_part(delta, t, tau0, D0))
                + np.asarray(tamsd_xi(delta, t, tau0, tau_v0, D0)))


def c_beta(beta):
    """C(beta) of Eq. (S8) in the limit Delta/t -> 0: gamma + 1/beta + psi(beta)."""
    beta = np.asarray(beta, dtype=float)
    return _out(np.euler_gamma + 1.0 / beta + digamma(beta))


def tamsd_asymptote(delta, t, tau0, tau_v0, D0):
    """Asymptote of the time-averaged MSD for tau0 << Delta << t, Eq. (S9).

    <delta^2> ~ 6 D0 tau0 C(beta) Delta/t. (Eq. (7) of the main text drops C(beta).)
    """
    d, t = _lag_and_length(delta, t)
    return _out(6.0 * D0 * tau0 * c_beta(tau0 / tau_v0) * d / t)
