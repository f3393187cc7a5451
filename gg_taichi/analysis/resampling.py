"""Errors from replicas: mean and standard error, the delete-one jackknife, and the Student-t
level of an error estimated from R replicas.

An error estimated from R replicas has R - 1 degrees of freedom, so a "3 sigma" statement about it
is a Student-t quantile (9.2 at R = 4, 3.1 at R = 64), not 3.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .distributions import normal_quantile, normal_upper, t_quantile

__all__ = ["mean_sem", "jackknife", "slope_jackknife", "sigma_level", "t_quantile", "student_t_levels"]


def jackknife(rows: np.ndarray, estimator: Callable[[np.ndarray], np.ndarray]):
    """Delete-one jackknife over the rows (replicas) of ``rows``.

    ``estimator(mean_curve) -> parameter vector`` is applied to the mean over
    all rows (central value) and to the mean over the rows with row ``j`` left
    out.  Returns ``(theta, cov)`` with the jackknife covariance
    ``(n-1)/n sum_j (theta_j - theta_bar)(theta_j - theta_bar)^T``.
    """
    rows = np.asarray(rows, dtype=float)
    n = rows.shape[0]
    if n < 2:
        raise ValueError("jackknife needs at least two rows")
    theta = np.asarray(estimator(rows.mean(axis=0)), dtype=float)
    total = rows.sum(axis=0)
    thetas = np.array([estimator((total - rows[j]) / (n - 1)) for j in range(n)])
    d = thetas - thetas.mean(axis=0)
    cov = (n - 1) / n * d.T @ d
    return theta, np.atleast_2d(cov)


def _rows(data) -> np.ndarray:
    """(R, ...) rows of replicas: an :class:`~.observables.Estimate`'s ``per_replica``, or an array (one row if 1-D)."""
    if hasattr(data, "per_replica"):
        return np.asarray(data.per_replica, dtype=float)
    a = np.asarray(data, dtype=float)
    return a[np.newaxis] if a.ndim == 1 else a


def mean_sem(rows, skip_nan: bool = True):
    """Mean and standard error s / sqrt(R) over the first axis (R replicas), shape ``rows.shape[1:]``; SE NaN
    for one replica. ``skip_nan``: a replica that is NaN at an entry (a run stopped early) is left out there;
    False: NaN propagates (the analysis of complete data, in NumPy's own summation order)."""
    rows = np.asarray(rows, dtype=float)
    if not skip_nan:
        mean = rows.mean(axis=0)
        sem = (rows.std(axis=0, ddof=1) / np.sqrt(rows.shape[0]) if rows.shape[0] > 1
               else np.full_like(mean, np.nan))
        return mean, sem
    mean = np.nanmean(rows, axis=0)
    n = np.sum(np.isfinite(rows), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        sem = np.nanstd(rows, axis=0, ddof=1) / np.sqrt(n) if rows.shape[0] > 1 else np.full_like(mean, np.nan)
    return mean, sem


def slope_jackknife(x, per_replica, mask):
    """Slope of ln y against ln x of the replica mean over ``mask`` (a power law's exponent), with its
    delete-one jackknife error (:func:`jackknife`); NaN error for one replica. Returns (slope, error)."""
    lx = np.log(x[mask])

    def slope(curve):
        return np.polyfit(lx, np.log(curve[mask]), 1)[0]

    rows = np.asarray(per_replica, dtype=float)
    if rows.shape[0] < 2:
        return float(slope(rows.mean(0))), float("nan")
    theta, cov = jackknife(rows, slope)
    return float(theta), float(np.sqrt(cov[0, 0]))


def sigma_level(replicas=None) -> float:
    """The multiple of a standard error that covers 99.73 % (the "3 sigma" level).

    An error estimated from R replicas (standard error, jackknife) has R - 1 degrees of freedom, so the
    level is the Student-t quantile (9.2 for R = 4, 3.1 for R = 64); 3 for errors of other origin.
    """
    if replicas is None or replicas < 2:
        return 3.0
    return t_quantile(1 - 0.0027 / 2, replicas - 1)


def student_t_levels(replicas, face: float, n_tests: int):
    """(face-value level, Student-t level) of the same two-sided coverage as ``face`` sigma of a normal,
    shared (Bonferroni) over ``n_tests``; equal when the error has no replica spread behind it."""
    p = (0.0027 if face == 3.0 else 2 * normal_upper(face)) / n_tests  # 0.27 %: sigma_level's
    k_face = face if n_tests == 1 else -normal_quantile(p / 2)
    if replicas is None or replicas < 2:
        return k_face, k_face
    return k_face, t_quantile(1 - p / 2, replicas - 1)


#: no remedy is looked for beyond this ensemble size
