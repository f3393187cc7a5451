"""Ensemble observables on the logarithmic sampling grid.

Paper: Bodrova, Chechkin, Cherstvy, Metzler, "Nonergodic dynamics of force-free
granular gases" (``shared/seed/000_2de2e4811a52c743.txt``).  Conventions follow
``shared/notes/kinetic-theory.md``: the granular temperature is
``T = m <v^2> / d`` with ``d = 3`` (so that Eq. 5, ``<v_x v_x> = T0/m`` per
component, and the ballistic limit of Eq. 6 are consistent; the paper's text
``T = m<v^2>/2`` is a slip).

Array layout (NumPy arrays; xarray ``DataArray`` objects are accepted and
converted with :func:`numpy.asarray`):

* ``velocity[replica, time, particle, 3]`` -- velocities, length/time units;
* ``position[replica, time, particle, 3]`` -- *unwrapped* positions, length
  units;
* ``time[time]`` -- sample times, starting at 0.

A single run may be given without the replica axis (``[time, particle, 3]``);
it is then treated as ``R = 1``.

Error convention (used by every estimator in :mod:`gg_taichi.analysis`)
-----------------------------------------------------------------------
Each quantity is first averaged over the particles of each replica, giving the
per-replica means ``per_replica[r, ...]``.  The reported ``mean`` is the average
of the per-replica means (equal to the pooled average over all particles, since
all replicas hold the same number of particles).  The standard error ``sem`` is

* for ``R >= 2``: ``std(per_replica, ddof=1) / sqrt(R)`` -- the scatter of
  independent runs, which includes the collective fluctuations of a finite
  system (e.g. of its total kinetic energy);
* for ``R == 1``: ``std(per_particle, ddof=1) / sqrt(N)`` -- particles treated
  as independent samples.  This ignores inter-particle correlations (momentum
  conservation, the shared cooling history of one finite system) and is
  therefore a lower bound on the ensemble error.

``Estimate.error_method`` records which of the two was used.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .resampling import mean_sem

__all__ = [
    "Estimate",
    "mean_and_sem",
    "temperature",
    "kinetic_energy_per_particle",
    "msd",
    "velocity_correlation",
    "split_particles",
    "nearest_index",
]


@dataclass(frozen=True)
class Estimate:
    """A mean with its standard error.

    Attributes
    ----------
    mean, sem:
        Estimate and its standard error (same shape).
    per_replica:
        Per-replica particle averages, shape ``(R,) + mean.shape``.
    n_replicas, n_particles:
        ``R`` and ``N`` (particles per replica).
    error_method:
        ``"replicas"`` (SE from the scatter of per-replica means, ``R >= 2``)
        or ``"particles"`` (SE from the scatter over particles, ``R == 1``).
    """

    mean: np.ndarray
    sem: np.ndarray
    per_replica: np.ndarray
    n_replicas: int
    n_particles: int
    error_method: str


def _as_replicated(a, ndim_single: int) -> np.ndarray:
    """Return ``a`` as a float array with a leading replica axis."""
    a = np.asarray(a, dtype=float)
    if a.ndim == ndim_single:
        a = a[np.newaxis]
    if a.ndim != ndim_single + 1:
        raise ValueError(
            f"expected an array with {ndim_single} or {ndim_single + 1} dimensions, got shape {a.shape}"
        )
    return a


def mean_and_sem(per_replica_mean, per_replica_m2, n_particles: int):
    """Combine per-replica particle statistics into ``(mean, sem, method)``.

    Parameters
    ----------
    per_replica_mean:
        Particle average per replica, shape ``(R, ...)``.
    per_replica_m2:
        Sum over particles of squared deviations from the replica mean,
        shape ``(R, ...)``; only used when ``R == 1``.
    n_particles:
        Particles per replica ``N``.

    Returns
    -------
    mean, sem, error_method
        See the module docstring for the convention.
    """
    per_replica_mean = np.asarray(per_replica_mean, dtype=float)
    n_rep = per_replica_mean.shape[0]
    if n_rep >= 2:
        mean, sem = mean_sem(per_replica_mean, skip_nan=False)
        method = "replicas"
    else:
        mean = per_replica_mean.mean(axis=0)
        if n_particles < 2:
            sem = np.full_like(mean, np.nan)
        else:
            m2 = np.maximum(np.asarray(per_replica_m2, dtype=float)[0], 0.0)
            sem = np.sqrt(m2 / (n_particles - 1) / n_particles)
        method = "particles"
    return mean, sem, method


def _estimate_from_particle_values(values: np.ndarray, particle_axis: int) -> Estimate:
    """Build an :class:`Estimate` from ``values[replica, ...]`` with a particle axis."""
    n_rep = values.shape[0]
    n_part = values.shape[particle_axis]
    per_rep = values.mean(axis=particle_axis)
    dev = values - np.expand_dims(per_rep, particle_axis)
    m2 = np.sum(dev * dev, axis=particle_axis)
    mean, sem, method = mean_and_sem(per_rep, m2, n_part)
    return Estimate(mean, sem, per_rep, n_rep, n_part, method)


def kinetic_energy_per_particle(velocity, mass=1.0) -> np.ndarray:
    """Per-particle kinetic energy ``m v^2 / 2``.

    Parameters
    ----------
    velocity:
        ``[..., particle, 3]`` velocities (length/time).
    mass:
        Scalar or per-particle masses broadcastable to ``[..., particle]``.

    Returns
    -------
    ndarray ``[..., particle]`` in energy units (mass * length^2 / time^2).
    """
    v = np.asarray(velocity, dtype=float)
    return 0.5 * np.asarray(mass, dtype=float) * np.einsum("...d,...d->...", v, v)


def temperature(velocity, mass=1.0) -> Estimate:
    """Granular temperature ``T(t) = m <v^2> / d`` (d = 3; cf. paper Eq. 1).

    The paper's Haff law, Eq. (1), ``T(t) = T0 / (1 + t/tau0)^2``, refers to this
    quantity; with this convention Eq. (5) gives ``<v_x v_x> = T/m`` per
    component.  No mean flow is subtracted (the homogeneous cooling state has
    zero total momentum; see :mod:`gg_taichi.analysis.hcs` for the flow field).

    Parameters
    ----------
    velocity:
        ``velocity[replica, time, particle, d]`` (or ``[time, particle, d]``),
        length/time.
    mass:
        Scalar mass or per-particle masses of shape ``(particle,)``.

    Returns
    -------
    Estimate
        ``mean``/``sem`` of shape ``(time,)`` in energy units; ``per_replica``
        of shape ``(R, time)``.  Errors as in the module docstring.
    """
    v = _as_replicated(velocity, 3)
    dim = v.shape[-1]
    m = np.asarray(mass, dtype=float)
    # per-particle "temperatures" m v^2 / d, [R, T, N]
    t_part = m * np.einsum("rtnd,rtnd->rtn", v, v) / dim
    return _estimate_from_particle_values(t_part, particle_axis=2)


def msd(position, reference_index: int = 0) -> Estimate:
    """Ensemble mean squared displacement ``<R^2(t)> = <|r(t) - r(t_ref)|^2>``.

    This is the ensemble MSD of the paper (Eq. 6 for constant restitution;
    compared with the time average of Eq. 3 in Figs. 2-3).  Positions must be
    *unwrapped* (no periodic jumps).

    Parameters
    ----------
    position:
        ``position[replica, time, particle, 3]`` (or ``[time, particle, 3]``),
        length units.
    reference_index:
        Time index of the origin ``r(0)``; ``0`` for ``time[0] = 0``.

    Returns
    -------
    Estimate
        ``mean``/``sem`` of shape ``(time,)`` in length^2; ``per_replica`` of
        shape ``(R, time)``.
    """
    x = _as_replicated(position, 3)
    disp = x - x[:, reference_index : reference_index + 1]
    r2 = np.einsum("rtnd,rtnd->rtn", disp, disp)
    return _estimate_from_particle_values(r2, particle_axis=2)


def velocity_correlation(
    velocity,
    t1_index: int | Sequence[int],
    *,
    per_component: bool = False,
    normalize: bool = False,
) -> Estimate:
    """Velocity correlation ``C(t1, t2) = <v(t1) . v(t2)>`` (paper Eq. 5).

    Parameters
    ----------
    velocity:
        ``velocity[replica, time, particle, d]`` (or ``[time, particle, d]``).
    t1_index:
        Index (or indices) into the time axis for ``t1``; ``t2`` runs over the
        whole time axis (Eq. 5 is written for ``t2 >= t1``; values for
        ``t2 < t1`` are returned as well, the correlator being symmetric).
    per_component:
        If true, divide by ``d`` (= 3): ``<v_x(t1) v_x(t2)>`` averaged over the
        components, which is the quantity of Eq. 5 (``T0/m * ...``, with
        ``T = m<v^2>/3``).  Units length^2/time^2.
    normalize:
        If true, return ``C(t1, t2) / C(t1, t1)`` (dimensionless, equal to
        ``((1+t2/tau0)/(1+t1/tau0))^{-beta-1}`` for Eq. 5); then
        ``per_component`` is irrelevant.  The ratio is formed from pooled
        means and its SE by the delta method, ``std(a_u - rho b_u)/sqrt(n)/|b|``
        over the sampling units ``u`` (replicas if ``R >= 2``, else particles).

    Returns
    -------
    Estimate
        ``mean``/``sem`` of shape ``(n_t1, time)`` (``(time,)`` for scalar
        ``t1_index``); ``per_replica`` of shape ``(R, n_t1, time)`` (or
        ``(R, time)``).
    """
    v = _as_replicated(velocity, 3)
    n_rep, n_time, n_part, dim = v.shape
    scalar = np.ndim(t1_index) == 0
    idx = np.atleast_1d(np.asarray(t1_index, dtype=int))
    if np.any(idx < -n_time) or np.any(idx >= n_time):
        raise IndexError("t1_index out of range")
    scale = dim if per_component else 1.0

    per_rep = np.empty((n_rep, idx.size, n_time))
    m2 = np.empty((n_rep, idx.size, n_time))
    per_rep_b = np.empty((n_rep, idx.size))
    # delta-method ingredients for R == 1 (particle units)
    ratio_m2 = np.empty((idx.size, n_time))
    for r in range(n_rep):
        # c[j, t, n] = v(t1_j) . v(t) for particle n
        c = np.einsum("jnd,tnd->jtn", v[r, idx], v[r]) / scale
        mr = c.mean(axis=2)
        per_rep[r] = mr
        dev = c - mr[..., None]
        m2[r] = np.sum(dev * dev, axis=2)
        b = np.einsum("jnd,jnd->jn", v[r, idx], v[r, idx]) / scale
        per_rep_b[r] = b.mean(axis=1)
        if normalize and n_rep == 1:
            rho = mr / per_rep_b[r][:, None]
            u = c - rho[..., None] * b[:, None, :]
            du = u - u.mean(axis=2, keepdims=True)
            ratio_m2[:] = np.sum(du * du, axis=2)

    if not normalize:
        mean, sem, method = mean_and_sem(per_rep, m2, n_part)
        out_per_rep = per_rep
    else:
        a_bar = per_rep.mean(axis=0)
        b_bar = per_rep_b.mean(axis=0)
        mean = a_bar / b_bar[:, None]
        if n_rep >= 2:
            u = per_rep - mean[None] * per_rep_b[:, :, None]
            sem = u.std(axis=0, ddof=1) / np.sqrt(n_rep) / np.abs(b_bar[:, None])
            method = "replicas"
        else:
            sem = np.sqrt(ratio_m2 / (n_part - 1) / n_part) / np.abs(b_bar[:, None])
            method = "particles"
        out_per_rep = per_rep / per_rep_b[:, :, None]

    if scalar:
        mean, sem, out_per_rep = mean[0], sem[0], out_per_rep[:, 0]
    return Estimate(mean, sem, out_per_rep, n_rep, n_part, method)


def split_particles(array, n_blocks: int) -> np.ndarray:
    """Split the particles of a single run into ``n_blocks`` pseudo-replicas.

    ``array[time, particle, ...]`` or ``array[1, time, particle, ...]`` becomes
    ``array[n_blocks, time, particle // n_blocks, ...]`` (trailing particles
    that do not fill a block are dropped).  The blocks share the collective
    fluctuations of one finite system, so errors derived from them (e.g. the
    jackknife of :func:`gg_taichi.analysis.fits.fit_haff`) are approximate.
    """
    a = np.asarray(array)
    if a.ndim >= 1 and a.shape[0] == 1 and a.ndim >= 4:
        a = a[0]
    n_time, n_part = a.shape[0], a.shape[1]
    size = n_part // n_blocks
    if size < 1:
        raise ValueError("more blocks than particles")
    a = a[:, : size * n_blocks]
    a = a.reshape((n_time, n_blocks, size) + a.shape[2:])
    return np.moveaxis(a, 1, 0)


def nearest_index(time, t) -> np.ndarray:
    """Indices of the samples of ``time`` nearest to the requested times ``t``."""
    time = np.asarray(time, dtype=float)
    t = np.asarray(t, dtype=float)
    return np.abs(time[..., None] - t.ravel()[None, :]).argmin(axis=0).reshape(t.shape)
