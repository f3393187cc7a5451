"""Generic fits with uncertainties: weighted linear least squares, nonlinear least squares with a
covariance and ``chi^2/dof``, power and logarithmic laws.

* :func:`fit_curve` -- weighted nonlinear least squares (:mod:`.least_squares`: Levenberg-Marquardt with box
  bounds, no SciPy), the covariance that of the stated errors when they are given (``curve_fit``'s
  ``absolute_sigma=True``); returns the covariance and ``chi^2/dof``.
* :func:`fit_power_law` (weighted linear fit of ``ln y`` vs ``ln x``, ``sigma_ln y = yerr/y``) and
  :func:`fit_log_law` (weighted linear fit of ``y`` vs ``ln x``).  Both have two parameters, and to
  first order in the relative errors the two ``chi^2`` are computed on the same footing, so their
  ``chi^2/dof`` can be compared directly ("a power law fits worse").
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .least_squares import covariance, least_squares

__all__ = ["FitResult", "weighted_linear_fit", "fit_curve", "fit_power_law", "fit_log_law"]


@dataclass
class FitResult:
    """Best-fit parameters with covariance.

    Attributes
    ----------
    names:
        Parameter names, in the order of ``values`` and ``cov``.
    values, cov:
        Best-fit values and their covariance matrix.
    chi2, dof:
        ``chi^2`` at the optimum and degrees of freedom (``n_points - n_par``);
        ``chi2`` is NaN when no data errors were available.
    method:
        Short description of the estimator and of the error method.
    window:
        ``(x_min, x_max)`` of the points used.
    n_points:
        Number of points used.
    """

    names: tuple
    values: np.ndarray
    cov: np.ndarray
    chi2: float = np.nan
    dof: int = 0
    method: str = ""
    window: tuple = (-np.inf, np.inf)
    n_points: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def stderr(self) -> np.ndarray:
        """Standard errors, ``sqrt(diag(cov))``."""
        return np.sqrt(np.diag(self.cov))

    @property
    def chi2_red(self) -> float:
        """``chi^2 / dof`` (NaN if ``dof <= 0``)."""
        return self.chi2 / self.dof if self.dof > 0 else np.nan

    @property
    def params(self) -> dict:
        """``{name: value}``."""
        return dict(zip(self.names, self.values))

    @property
    def errors(self) -> dict:
        """``{name: standard error}``."""
        return dict(zip(self.names, self.stderr))

    def __getitem__(self, name: str) -> float:
        return float(self.values[self.names.index(name)])

    def error(self, name: str) -> float:
        """Standard error of parameter ``name``."""
        return float(self.stderr[self.names.index(name)])




def _window_mask(x, x_min, x_max):
    x = np.asarray(x, dtype=float)
    lo = -np.inf if x_min is None else x_min
    hi = np.inf if x_max is None else x_max
    return (x >= lo) & (x <= hi)


def weighted_linear_fit(design: np.ndarray, y: np.ndarray, sigma: np.ndarray | None = None):
    """Linear least squares ``y ~ design @ p``.

    Returns ``(p, cov, chi2)``.  With ``sigma`` the covariance is absolute
    (``(A^T W A)^{-1}``) and ``chi2 = sum(((y - A p)/sigma)^2)``; without it
    the covariance is scaled by the residual variance and ``chi2`` is NaN.
    """
    a = np.asarray(design, dtype=float)
    y = np.asarray(y, dtype=float)
    n, k = a.shape
    if n < k:
        raise ValueError("fewer points than parameters")
    w = np.ones(n) if sigma is None else 1.0 / np.asarray(sigma, dtype=float)
    aw = a * w[:, None]
    yw = y * w
    p, *_ = np.linalg.lstsq(aw, yw, rcond=None)
    cov = np.linalg.inv(aw.T @ aw)
    res = yw - aw @ p
    if sigma is None:
        dof = n - k
        s2 = res @ res / dof if dof > 0 else np.nan
        return p, cov * s2, np.nan
    return p, cov, float(res @ res)


def fit_curve(
    model: Callable,
    x,
    y,
    yerr=None,
    p0=None,
    *,
    bounds=(-np.inf, np.inf),
    param_names: Sequence[str] | None = None,
    max_evaluations: int | None = None,
) -> FitResult:
    """Generic nonlinear least-squares fit ``y ~ model(x, *p)``.

    What :func:`scipy.optimize.curve_fit` gives with ``absolute_sigma=True`` whenever ``yerr`` is given (the
    covariance is then that implied by the stated errors, and ``chi^2/dof ~ 1`` checks them), by
    :func:`.least_squares.least_squares` (its agreement with ``curve_fit``: tests/analysis/test_least_squares.py).
    Without ``yerr`` the covariance is rescaled by the residuals and ``chi2``
    is NaN.  Used e.g. to fit the full time-averaged MSD of Eqs. (S1)-(S6)
    with parameters ``(tau0, tau_v, D0)``.

    Parameters
    ----------
    model:
        ``model(x, p1, p2, ...) -> y``; vectorised in ``x``.
    x, y, yerr:
        Data and (optional) 1-sigma errors of ``y``.  Points with non-finite
        ``y`` or ``yerr`` are dropped.
    p0:
        Initial guess (default: ones, as ``curve_fit``).
    bounds:
        ``(lower, upper)``, scalars or one per parameter (``curve_fit``'s form).
    param_names:
        Names; default: the model's parameter names after the first.
    max_evaluations:
        Evaluations of the model before RuntimeError (default 200 (k + 1)).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    okx = np.isfinite(x) if x.ndim == 1 else np.all(np.isfinite(x), axis=0)
    ok = np.isfinite(y) & okx
    sigma = None
    if yerr is not None:
        sigma = np.broadcast_to(np.asarray(yerr, dtype=float), y.shape)
        ok &= np.isfinite(sigma) & (sigma > 0)
        sigma = sigma[ok]
    xs = x[..., ok]
    ys = y[ok]
    if param_names is None:
        params = list(inspect.signature(model).parameters)[1:]
        n_par = len(p0) if p0 is not None else len(params)
        param_names = tuple(params[:n_par])
    p0 = np.ones(len(param_names)) if p0 is None else np.asarray(p0, dtype=float)
    if ys.size < p0.size:
        raise ValueError(f"{ys.size} usable points for {p0.size} parameters")
    w = 1.0 / sigma if sigma is not None else 1.0
    popt, resid, jac, _ = least_squares(lambda p: (model(xs, *p) - ys) * w, p0, *bounds,
                                        max_evaluations=max_evaluations)
    pcov = covariance(jac)
    if sigma is not None:
        chi2 = float(resid @ resid)
    else:
        chi2 = np.nan
        # curve_fit's covariance without errors: scaled by the residual variance (inf with no dof left)
        pcov = pcov * (float(resid @ resid) / (ys.size - p0.size)) if ys.size > p0.size else np.full_like(pcov, np.inf)
    xr = np.atleast_1d(xs if xs.ndim == 1 else xs[0])
    return FitResult(tuple(param_names), np.asarray(popt), np.asarray(pcov), chi2,
                     int(ys.size - popt.size),
                     "least squares (Levenberg-Marquardt), " + ("covariance of the stated errors" if sigma is not None
                                                                else "covariance scaled by residuals"),
                     (float(xr.min()), float(xr.max())), int(ys.size))


def _prepare_xy(x, y, yerr, x_min, x_max, positive=False):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = _window_mask(x, x_min, x_max) & np.isfinite(x) & np.isfinite(y) & (x > 0)
    if positive:
        ok &= y > 0
    e = None
    if yerr is not None:
        e = np.broadcast_to(np.asarray(yerr, dtype=float), y.shape)
        ok &= np.isfinite(e) & (e > 0)
        e = e[ok]
    if ok.sum() < 3:
        raise ValueError("fewer than 3 usable points in the fit window")
    return x[ok], y[ok], e


def fit_power_law(x, y, yerr=None, *, x_min=None, x_max=None) -> FitResult:
    """Power law ``y = A x^alpha`` by a weighted linear fit in log-log space.

    ``ln y = ln A + alpha ln x`` with ``sigma_{ln y} = yerr / y``; the
    reported ``chi2`` is that of the log-space fit, equal to first order to
    ``sum(((y - A x^alpha)/yerr)^2)``, hence comparable with
    :func:`fit_log_law`.  Parameters ``("amplitude", "exponent")``; the
    amplitude error is propagated from ``ln A``.
    """
    x, y, e = _prepare_xy(x, y, yerr, x_min, x_max, positive=True)
    design = np.column_stack([np.ones_like(x), np.log(x)])
    p, cov, chi2 = weighted_linear_fit(design, np.log(y), None if e is None else e / y)
    amp = np.exp(p[0])
    jac = np.array([[amp, 0.0], [0.0, 1.0]])
    return FitResult(("amplitude", "exponent"), np.array([amp, p[1]]), jac @ cov @ jac.T, chi2,
                     x.size - 2, "weighted linear least squares of ln y on ln x",
                     (float(x.min()), float(x.max())), x.size,
                     extra={"log_amplitude": p[0], "log_cov": cov})


def fit_log_law(x, y, yerr=None, *, x_min=None, x_max=None) -> FitResult:
    """Logarithmic law ``y = c + s ln x`` by weighted linear least squares.

    Parameters ``("intercept", "slope")``; ``chi2`` with the given errors.
    For the MSD of Eq. (6) at ``t >> tau0`` the slope is ``6 D0 tau0``.
    """
    x, y, e = _prepare_xy(x, y, yerr, x_min, x_max)
    design = np.column_stack([np.ones_like(x), np.log(x)])
    p, cov, chi2 = weighted_linear_fit(design, y, e)
    return FitResult(("intercept", "slope"), p, cov, chi2, x.size - 2,
                     "weighted linear least squares of y on ln x",
                     (float(x.min()), float(x.max())), x.size)
