"""Nonlinear least squares in NumPy: Levenberg-Marquardt with box bounds, for :func:`.fitting.fit_curve`.

Minimises ``sum r(p)^2`` of a residual vector ``r`` (shape ``(n,)``) over parameters ``p`` (shape ``(k,)``,
``lower <= p <= upper``; bounds may be infinite): Marquardt's damped Gauss-Newton step (the damping scaled
by the diagonal of ``J^T J``, updated as Nielsen proposed), projected onto the box, with the parameters held
at a bound that the gradient pushes against left out of the step (a projected Levenberg-Marquardt, e.g.
Kanzow, Yamashita & Fukushima, J. Comput. Appl. Math. 172 (2004) 375); forward-difference Jacobians, stepped
inward at an upper bound (central differences after a stall). The covariance is ``(J^T J)^-1`` of the
Jacobian at the optimum, by SVD, as ``scipy.optimize.curve_fit`` gives it (inf if a direction is undetermined).

Why not SciPy: ``scipy.optimize``'s import (~0.7 s, with scipy.sparse, linalg and special) was most of a
report's checks (``gg_taichi.report.forked``), for one three-parameter fit. ``tests/analysis/test_least_squares.py``
holds it to ``curve_fit``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["least_squares", "covariance"]

_EPS = np.finfo(float).eps


def _jacobian(fun, x, f0, lo, hi, central=False):
    """Forward differences, step sqrt(eps) max(1, |x_i|), turned back where it would pass ``hi``; or central
    differences, step eps^(1/3) max(1, |x_i|), one-sided where a side would leave [lo, hi] (an error of
    O(h^2) instead of O(h): where a forward-difference Jacobian is too coarse for Gauss-Newton to find a
    downhill step)."""
    jac = np.empty((f0.size, x.size))
    if not central:
        h = np.sqrt(_EPS) * np.maximum(1.0, np.abs(x))
        h = np.where(x + h > hi, -h, h)
        for i in range(x.size):
            xi = x.copy()
            xi[i] += h[i]
            jac[:, i] = (fun(xi) - f0) / (xi[i] - x[i])
        return jac
    h = _EPS ** (1.0 / 3.0) * np.maximum(1.0, np.abs(x))
    for i in range(x.size):
        up, down = x.copy(), x.copy()
        up[i] = min(x[i] + h[i], hi[i])
        down[i] = max(x[i] - h[i], lo[i])
        f_up = fun(up) if up[i] != x[i] else f0
        f_down = fun(down) if down[i] != x[i] else f0
        jac[:, i] = (f_up - f_down) / (up[i] - down[i])
    return jac


def least_squares(residuals: Callable[[np.ndarray], np.ndarray], p0, lower=-np.inf, upper=np.inf, *,
                  max_evaluations: int | None = None, ftol: float = 1e-12, xtol: float = 1e-12, gtol: float = 1e-12):
    """``(p, r, jac, evaluations)``: the ``p`` minimising ``sum residuals(p)**2`` within the bounds, from ``p0``
    (clipped into them), the residuals there ``r`` (shape ``(n,)``) and their Jacobian (shape ``(n, k)``).
    Stops when a step lowers the sum by less than ``ftol`` of it, is shorter than ``xtol`` of ``|p|``, or the
    gradient of the free parameters is below ``gtol`` of the sum. Where no damped step lowers the sum but the
    gradient is not small, the forward-difference Jacobian is too coarse: the fit goes on with central
    differences. Raises RuntimeError after ``max_evaluations`` of ``residuals`` (default 200 (k + 1));
    ValueError for bounds that cross or a residual not finite at the start."""
    p0 = np.atleast_1d(np.asarray(p0, dtype=float))
    k = p0.size
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (k,)).copy()
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (k,)).copy()
    if np.any(lo >= hi):
        raise ValueError("each lower bound must be below its upper bound")
    max_evaluations = 200 * (k + 1) if max_evaluations is None else max_evaluations
    count = [0]

    def fun(p):
        count[0] += 1
        return np.asarray(residuals(p), dtype=float)

    p = np.clip(p0, lo, hi)
    r = fun(p)
    if not np.all(np.isfinite(r)):
        raise ValueError("the residuals are not finite at the starting point")
    cost = float(r @ r)
    damping, central = 1e-3, False
    while cost > 0.0:
        jac = _jacobian(fun, p, r, lo, hi, central)
        a, g = jac.T @ jac, jac.T @ r  # half the gradient of the sum
        # held: at a bound, with descent (-g) pointing out of the box
        free = ~(((p <= lo) & (g > 0)) | ((p >= hi) & (g < 0)))
        if not free.any() or np.max(np.abs(g[free])) <= gtol * cost:
            break
        af, gf = a[np.ix_(free, free)], g[free]
        scale = np.maximum(np.diag(af), _EPS * max(1.0, float(np.max(np.diag(af)))))
        grow, accepted = 2.0, False
        while not accepted:  # damp until a step lowers the sum, or no step is left
            if count[0] >= max_evaluations:
                raise RuntimeError(f"least squares did not converge in {max_evaluations} evaluations")
            step = np.zeros(k)
            step[free] = np.linalg.solve(af + damping * np.diag(scale), -gf)
            p_new = np.clip(p + step, lo, hi)
            step = p_new - p
            if np.linalg.norm(step) <= xtol * (np.linalg.norm(p) + xtol):
                break
            r_new = fun(p_new)
            cost_new = float(r_new @ r_new) if np.all(np.isfinite(r_new)) else np.inf
            if cost_new < cost:
                predicted = -(2.0 * step @ g + step @ a @ step)
                rho = (cost - cost_new) / predicted if predicted > 0 else 1.0
                damping *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                accepted = True
            else:
                damping *= grow
                grow *= 2.0
        if not accepted:
            if central:
                break
            # a stall on a coarse Jacobian: again from here with central differences and a fresh damping
            central, damping = True, 1e-3
            continue
        small_gain = cost - cost_new <= ftol * cost
        small_step = np.linalg.norm(step) <= xtol * (np.linalg.norm(p) + xtol)
        p, r, cost = p_new, r_new, cost_new
        if small_gain or small_step:
            break
    return p, r, _jacobian(fun, p, r, lo, hi, central), count[0]


def covariance(jac: np.ndarray) -> np.ndarray:
    """``(J^T J)^-1`` (shape ``(k, k)``) by SVD, as ``scipy.optimize.curve_fit``; inf everywhere if a singular
    value is below eps max(n, k) s_max, i.e. the data leave a combination of the parameters undetermined
    (curve_fit's unbounded fit says so too; its bounded one gives the pseudo-inverse, whose zero error for
    such a parameter would read as a perfect determination)."""
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    if not s[0] > 0 or np.any(s <= _EPS * max(jac.shape) * s[0]):
        return np.full((jac.shape[1], jac.shape[1]), np.inf)
    return (vt.T / s**2) @ vt
