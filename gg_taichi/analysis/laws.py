"""Fits of the paper's laws: Haff's cooling, the logarithmic MSD, local exponents with bootstrap,
the velocity correlation's decay and the full time-averaged MSD.

Paper equations referred to: Eq. (1) Haff's law ``T = T0/(1+t/tau0)^2``;
Eq. (6) ``<R^2(t)> ~ 6 D0 tau0 ln(t/tau0)`` for ``t >> tau0``; Eq. (5) the velocity correlation;
Eq. (7) and Eqs. (S1)-(S6) for the time-averaged MSD (fitted through :func:`.fitting.fit_curve`).

Methods (summary)
-----------------
* :func:`fit_haff` -- linearisation ``T^{-1/2} = (1 + t/tau0)/sqrt(T0)``,
  ordinary least squares of ``T^{-1/2}`` against ``t`` over the window
  ``t_min <= t <= t_max`` on the replica-averaged temperature;
  ``T0 = 1/a^2``, ``tau0 = a/b`` from intercept ``a`` and slope ``b``.  Errors
  by the delete-one jackknife over replicas (each replica left out in turn,
  the remaining mean refitted), which accounts for the strong correlation of
  the temperature at different times.  With a single replica: OLS errors from
  the residual scatter (a lower bound; better, split the particles into
  pseudo-replicas with :func:`gg_taichi.analysis.observables.split_particles`).
* :func:`log_msd_slope` -- ``<R^2> = c + s ln t`` over ``[t_min, t_max]``
  (``t >> tau0``), ``s = 6 D0 tau0``; same jackknife over replicas, or weighted
  least squares with given errors for a single curve.
* :func:`local_exponent` -- centred finite differences of ``ln y`` against
  ``ln x`` (:func:`numpy.gradient`, second order on the non-uniform log grid)
  applied to the mean over sampling units; bootstrap over units (particles or
  replicas) with a seeded ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..theory.constant import haff_temperature
from .fitting import FitResult, _window_mask, fit_curve, fit_log_law, weighted_linear_fit
from .observables import Estimate
from .resampling import _rows, jackknife

__all__ = ["fit_haff", "log_msd_slope", "local_exponent", "BootstrapExponent", "tamsd_exponent",
           "fit_velocity_decay", "fit_tamsd_model"]




def fit_haff(time, temperature, *, t_min: float | None = None,
             t_max: float | None = None) -> FitResult:
    """Fit Haff's law (paper Eq. 1) for ``T0`` and ``tau0``.

    Method: in the window ``t_min <= t <= t_max`` (default: all samples with
    ``T > 0``), ordinary least squares of ``T(t)^{-1/2} = a + b t`` on the
    replica-averaged temperature, ``T0 = 1/a^2`` and ``tau0 = a/b``.  Errors
    (covariance of ``(T0, tau0)``): delete-one jackknife over replicas
    (:func:`jackknife`).  With a single temperature curve the errors are the
    OLS errors propagated from ``(a, b)``, based on the residual scatter
    (a lower bound: residuals at different times are correlated).

    Choose the window to exclude the initial relaxation of the velocity
    distribution (a few collision times) and any late breakdown of the
    homogeneous cooling state (:mod:`gg_taichi.analysis.hcs`).

    Parameters
    ----------
    time:
        Sample times ``(time,)``.
    temperature:
        ``(time,)`` curve, ``(R, time)`` per-replica curves, or the
        :class:`Estimate` returned by :func:`observables.temperature`.

    Returns
    -------
    FitResult with names ``("T0", "tau0")``; ``extra`` holds ``a``, ``b`` and
    the relative RMS residual of ``T``.
    """
    t = np.asarray(time, dtype=float)
    rows = _rows(temperature)
    ok = _window_mask(t, t_min, t_max) & np.all(np.isfinite(rows), axis=0) & np.all(rows > 0, axis=0)
    if ok.sum() < 3:
        raise ValueError("fewer than 3 usable points in the Haff fit window")
    tw, rw = t[ok], rows[:, ok]
    design = np.column_stack([np.ones_like(tw), tw])

    def estimator(curve):
        (a, b), _, _ = weighted_linear_fit(design, curve ** -0.5)
        return np.array([1.0 / a**2, a / b])

    mean_curve = rw.mean(axis=0)
    (a, b), cov_ab, _ = weighted_linear_fit(design, mean_curve ** -0.5)
    if rw.shape[0] >= 2:
        theta, cov = jackknife(rw, estimator)
        method = "OLS of T^-1/2 vs t; jackknife over replicas"
    else:
        theta = np.array([1.0 / a**2, a / b])
        jac = np.array([[-2.0 / a**3, 0.0], [1.0 / b, -a / b**2]])
        cov = jac @ cov_ab @ jac.T
        method = "OLS of T^-1/2 vs t; errors from residual scatter (single curve)"
    resid = mean_curve / haff_temperature(tw, *theta) - 1.0
    return FitResult(("T0", "tau0"), theta, cov, np.nan, tw.size - 2, method,
                     (float(tw.min()), float(tw.max())), tw.size,
                     extra={"a": a, "b": b, "rms_relative_residual": float(np.sqrt(np.mean(resid**2)))})


def log_msd_slope(time, msd, *, t_min: float | None = None, t_max: float | None = None,
                  tau0: float | None = None, msd_err=None) -> FitResult:
    """Slope of ``<R^2>`` against ``ln t`` for ``t >> tau0`` (paper Eq. 6).

    For constant restitution ``<R^2(t)> ~ 6 D0 tau0 ln(t/tau0)`` at
    ``t >> tau0``, so the slope ``s = d<R^2>/d ln t = 6 D0 tau0``.

    Method: linear fit ``<R^2> = c + s ln t`` in ``[t_min, t_max]``.  If
    ``t_min`` is not given it defaults to ``10 tau0`` (``tau0`` must then be
    given).  Central value: OLS on the replica-averaged MSD; errors: jackknife
    over replicas.  For a single curve: weighted least squares with
    ``msd_err`` (absolute errors, ``chi2`` reported; default the ``sem`` of an
    :class:`Estimate`) or, without it, OLS with residual-scaled errors.  The
    MSD at different times is strongly correlated, so single-curve errors and
    ``chi2`` are only indicative; prefer several replicas.

    Parameters
    ----------
    time:
        ``(time,)`` sample times.
    msd:
        ``(time,)``, ``(R, time)`` or the :class:`Estimate` from
        :func:`observables.msd`.

    Returns
    -------
    FitResult with names ``("intercept", "slope")``.
    """
    if t_min is None:
        if tau0 is None:
            raise ValueError("give t_min or tau0 (default window t >= 10 tau0)")
        t_min = 10.0 * tau0
    t = np.asarray(time, dtype=float)
    rows = _rows(msd)
    ok = _window_mask(t, t_min, t_max) & (t > 0) & np.all(np.isfinite(rows), axis=0)
    if ok.sum() < 3:
        raise ValueError("fewer than 3 usable points in the log-MSD fit window")
    tw, rw = t[ok], rows[:, ok]
    design = np.column_stack([np.ones_like(tw), np.log(tw)])
    if rw.shape[0] >= 2:
        theta, cov = jackknife(rw, lambda c: weighted_linear_fit(design, c)[0])
        return FitResult(("intercept", "slope"), theta, cov, np.nan, tw.size - 2,
                         "OLS of <R^2> vs ln t; jackknife over replicas",
                         (float(tw.min()), float(tw.max())), tw.size)
    if msd_err is None and isinstance(msd, Estimate):
        msd_err = msd.sem
    err = None if msd_err is None else np.asarray(msd_err, dtype=float)[ok]
    res = fit_log_law(tw, rw[0], err)
    res.method += "; single curve"
    return res




@dataclass
class BootstrapExponent:
    """Local exponent ``d ln y / d ln x`` with bootstrap uncertainty.

    Attributes
    ----------
    x:
        Abscissae (those with a finite positive mean).
    exponent:
        Local exponent of the mean curve.
    sem:
        Bootstrap standard deviation.
    ci_low, ci_high:
        Percentile bootstrap interval (``ci`` level, default 68 %).
    n_boot, n_units:
        Number of bootstrap resamples and of sampling units.
    """

    x: np.ndarray
    exponent: np.ndarray
    sem: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    n_boot: int
    n_units: int


def _log_slope(lnx, y):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.gradient(np.log(y), lnx, axis=-1)


def local_exponent(x, samples, *, n_boot: int = 500, rng=None, ci: float = 0.68,
                   weights_chunk: int = 64) -> BootstrapExponent:
    """Local exponent ``d ln <y> / d ln x`` with a bootstrap over sampling units.

    E.g. ``d ln<delta^2>/d ln Delta`` at fixed trajectory length (``samples``
    = per-particle TAMSD along the lag axis; expected 2 at short lags, 1 for
    ``tau0 << Delta << t``, Eq. 7) or ``d ln<delta^2>/d ln t`` at fixed lag
    (aging, expected -1).  See also :func:`tamsd_exponent`.

    Parameters
    ----------
    x:
        ``(n_x,)`` positive abscissae (lags or lengths), not necessarily
        uniformly spaced in ``ln x``.
    samples:
        ``(n_units, n_x)`` values per sampling unit (particles or replicas).
        Columns with a non-finite entry are dropped.
    n_boot:
        Number of bootstrap resamples of the units (with replacement).
    rng:
        ``numpy.random.Generator`` or seed.
    ci:
        Central probability of the percentile interval.

    Method: the mean over units is differentiated with :func:`numpy.gradient`
    in ``ln x`` (second-order centred differences inside, one-sided at the
    ends); each bootstrap replicate draws multinomial counts over the units
    and recomputes the weighted mean and its derivative.
    """
    rng = np.random.default_rng(rng)
    x = np.asarray(x, dtype=float)
    s = np.asarray(samples, dtype=float)
    if s.ndim == 1:
        s = s[np.newaxis]
    ok = np.all(np.isfinite(s), axis=0) & (x > 0)
    x, s = x[ok], s[:, ok]
    n_units = s.shape[0]
    if x.size < 2:
        raise ValueError("need at least two abscissae with finite values")
    lnx = np.log(x)
    exponent = _log_slope(lnx, s.mean(axis=0))
    boot = np.empty((n_boot, x.size))
    for b0 in range(0, n_boot, weights_chunk):
        b1 = min(b0 + weights_chunk, n_boot)
        counts = rng.multinomial(n_units, np.full(n_units, 1.0 / n_units), size=b1 - b0)
        boot[b0:b1] = _log_slope(lnx, counts @ s / n_units)
    lo, hi = np.nanquantile(boot, [(1 - ci) / 2, (1 + ci) / 2], axis=0)
    return BootstrapExponent(x, exponent, np.nanstd(boot, axis=0, ddof=1), lo, hi, n_boot, n_units)


def tamsd_exponent(result, *, length: float | None = None, lag: float | None = None,
                   unit: str = "auto", n_boot: int = 500, rng=None) -> BootstrapExponent:
    """Local exponent of a :class:`~gg_taichi.analysis.tamsd.TamsdResult`.

    Give exactly one of

    * ``length``: ``d ln<delta^2>/d ln Delta`` at that trajectory length, over
      lags ``Delta <= t``;
    * ``lag``: ``d ln<delta^2>/d ln t`` at that lag (aging exponent), over
      lengths ``t >= Delta``.

    ``unit``: ``"replica"`` (bootstrap over per-replica means), ``"particle"``
    (over all ``R*N`` traces; requires ``keep_per_particle=True``) or
    ``"auto"`` (replicas if ``R >= 2`` else particles).
    """
    if (length is None) == (lag is None):
        raise ValueError("give exactly one of length= or lag=")
    if unit == "auto":
        unit = "replica" if result.n_replicas >= 2 else "particle"
    if unit == "replica":
        data = result.per_replica                       # (R, L, M)
    elif unit == "particle":
        if result.per_particle is None:
            raise ValueError("bootstrap over particles needs tamsd(..., keep_per_particle=True)")
        data = result.per_particle.reshape((-1,) + result.per_particle.shape[2:])
    else:
        raise ValueError("unit must be 'auto', 'replica' or 'particle'")
    if length is not None:
        i = result.length_index(length)
        return local_exponent(result.lags, data[:, i, :], n_boot=n_boot, rng=rng)
    j = result.lag_index(lag)
    return local_exponent(result.lengths, data[:, :, j], n_boot=n_boot, rng=rng)


__all__.append("tamsd_exponent")




def fit_velocity_decay(time, velocity, t1_index: int, tau0: float, *, c_min: float = 0.05,
                       t2_max: float | None = None) -> FitResult:
    """beta of paper Eq. 5 from the decay of the velocity correlator after t1.

    Eq. 5 gives ``C(t1, t2) / C(t1, t1) = ((1 + t2/tau0) / (1 + t1/tau0))^{-(beta+1)}``
    for ``t2 >= t1``, with ``beta = tau0 / tau_v(0)``.  Method: with ``tau0``
    given (e.g. from :func:`fit_haff`), least squares of ``ln C/C(t1,t1)``
    against ``x = ln((1+t2/tau0)/(1+t1/tau0))`` through the origin, over the
    samples ``t2 > t1`` with ``C/C(t1,t1) >= c_min`` (where the correlation is
    well above its noise) and ``t2 <= t2_max``; slope ``-(beta+1)``.  Error:
    delete-one jackknife over replicas (R >= 2), else the fit's own error
    (a lower bound).

    Parameters: time (time,); velocity [replica, time, particle, 3].
    Returns a FitResult with the name ``("beta",)``; ``extra["tau_v0"] = tau0/beta``.
    """
    from .observables import _as_replicated

    t = np.asarray(time, dtype=float)
    v = _as_replicated(velocity, 3)
    a = 1.0 + t / tau0
    x = np.log(a / a[t1_index])

    def ratio(block):
        c = np.einsum("rnd,rtnd->t", block[:, t1_index], block) / block[:, t1_index].size * 3
        return c / c[t1_index]

    full = ratio(v)
    m = (t > t[t1_index]) & (full >= c_min)
    if t2_max is not None:
        m &= t <= t2_max
    if m.sum() < 2:
        raise ValueError("fewer than 2 correlator samples above c_min after t1; sample more densely")

    def beta_of(c):
        y = np.log(np.clip(c[m], 1e-300, None))
        return -(x[m] @ y) / (x[m] @ x[m]) - 1.0

    beta = beta_of(full)
    R = v.shape[0]
    if R >= 2:
        loo = np.array([beta_of(ratio(np.delete(v, k, axis=0))) for k in range(R)])
        var = (R - 1) / R * ((loo - loo.mean()) ** 2).sum()
        method = "LS of ln C(t1,t2)/C(t1,t1) vs ln((1+t2/tau0)/(1+t1/tau0)); jackknife over replicas"
    else:
        resid = np.log(np.clip(full[m], 1e-300, None)) + (beta + 1) * x[m]
        var = (resid @ resid) / max(1, m.sum() - 1) / (x[m] @ x[m])
        method = "LS of ln C ratio vs ln a ratio; residual error (single replica)"
    return FitResult(("beta",), np.array([beta]), np.array([[var]]), np.nan, int(m.sum()) - 1, method,
                     (float(t[m].min()), float(t[m].max())), int(m.sum()),
                     extra={"tau_v0": tau0 / beta, "t1": float(t[t1_index])})


def fit_tamsd_model(model, lags, length: float, tamsd, tamsd_sem, p0, *, bounds=(0.0, np.inf),
                    param_names=("tau0", "tau_v0", "D0"), lag_max_fraction: float = 1.0) -> FitResult:
    """Best-fit parameters of a time-averaged-MSD expression, as the paper's Fig. S1 did.

    ``model(lags, length, *params)`` is e.g. :func:`gg_taichi.theory.tamsd`
    (Eqs. S1-S3, constant eps) or :func:`gg_taichi.theory.viscoelastic_tamsd`
    (S10-S11).  Weighted least squares with the TAMSD's standard errors
    (:func:`fit_curve`), over ``lag <= lag_max_fraction * length``.  The points
    share trajectories, so ``chi^2/dof`` below 1 is expected and the parameter
    errors are indicative.
    """
    lags = np.asarray(lags, dtype=float)
    y = np.asarray(tamsd, dtype=float)
    e = np.asarray(tamsd_sem, dtype=float)
    ok = np.isfinite(y) & np.isfinite(e) & (e > 0) & (lags <= lag_max_fraction * length)
    return fit_curve(lambda x, *p: model(x, length, *p), lags[ok], y[ok], e[ok], p0=list(p0),
                     bounds=bounds, param_names=param_names)
