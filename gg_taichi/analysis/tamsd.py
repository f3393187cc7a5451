"""Time-averaged mean squared displacement, ergodicity breaking and aging.

Paper Eq. (3): for a trajectory ``R(t')`` of length ``t`` and lag ``Delta``

    delta^2(Delta; t) = 1/(t - Delta) * int_0^{t - Delta} [R(t' + Delta) - R(t')]^2 dt'

and ``<delta^2>`` is its average over the ``N`` particle traces.  On the
uniform sampling grid ``t_k = k dt`` (``k = 0 .. n_samples-1``) a trajectory of
length ``t = K dt`` uses the samples ``0..K`` and a lag ``Delta = m dt`` gives
the trapezoidal rule for the integral over t',

    delta^2_i(m; K) = 1/(K - m) * [ sum_{k=0}^{K-m} d_k - (d_0 + d_{K-m}) / 2 ],
    d_k = |x_i[k+m] - x_i[k]|^2,

and ``delta^2(m = K; K) = |x[K] - x[0]|^2 = R^2(t)`` (the paper's limit
``Delta -> t``).  The trapezoid matches Eq. 3 to O(dt^2): the plain mean over
k = 0..K-m overweights the start of the trajectory by ~ dt d_0 / (2 int d),
which in a cooling gas (d largest at t' = 0) is a bias of percents at dt ~ tau0/30.
Lengths are measured from the first uniform sample.

Algorithm: for every lag ``m`` the squared increments ``|x[k+m]-x[k]|^2`` are
summed over consecutive segments that end at the requested lengths
(:func:`numpy.add.reduceat`), and the cumulative sum over segments gives every
requested length at once: O(n_samples) work per particle per lag, i.e.
O(n_samples * n_lags) per particle, independent of the number of lengths.
Particles are processed in chunks whose size is chosen from ``max_memory``,
and only one chunk of the input is converted to float64 at a time, so a
memory-mapped / lazily loaded input (``np.memmap``, netCDF/xarray variable) of
any size goes through in bounded memory.

Statistics over particles are accumulated in one pass with the pairwise
(Chan/Pebay) update of the mean and of the 2nd-4th central moments, which gives
numerically stable standard errors and ergodicity-breaking parameters without
keeping per-particle values; these are kept only on request.

Error convention: as in :mod:`gg_taichi.analysis.observables` -- SE over
replicas (per-replica particle means) when ``R >= 2``, else over particles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .observables import Estimate
from .resampling import mean_sem

__all__ = [
    "TamsdResult",
    "log_spaced_steps",
    "tamsd",
    "tamsd_from_traces",
    "lag_levels",
    "stream_window",
    "WINDOW",
    "ergodicity_breaking",
    "eb_parameter",
    "amplitude_scatter",
    "aging",
]


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


#: the default grid of :func:`tamsd`: log-spaced lags and trajectory lengths
DEFAULT_LAGS, DEFAULT_LENGTHS = 32, 16


def log_spaced_steps(max_step: int, n: int, min_step: int = 1) -> np.ndarray:
    """Unique integers, approximately log-spaced in ``[min_step, max_step]``.

    At most ``n`` values (fewer when rounding makes small values coincide);
    ``min_step`` and ``max_step`` are always included.
    """
    max_step = int(max_step)
    min_step = int(min_step)
    if not 1 <= min_step <= max_step:
        raise ValueError("need 1 <= min_step <= max_step")
    if n < 2 or min_step == max_step:
        return np.array([max_step], dtype=np.int64)
    s = np.unique(np.rint(np.geomspace(min_step, max_step, n)).astype(np.int64))
    return s


class _Moments:
    """Running count, mean and central moment sums M2..M4 (Pebay 2008)."""

    def __init__(self, shape):
        self.n = 0
        self.mean = np.zeros(shape)
        self.m2 = np.zeros(shape)
        self.m3 = np.zeros(shape)
        self.m4 = np.zeros(shape)

    @staticmethod
    def of(values: np.ndarray) -> "_Moments":
        """Moments of ``values`` along axis 0."""
        mom = _Moments(values.shape[1:])
        mom.n = values.shape[0]
        mom.mean = values.mean(axis=0)
        d = values - mom.mean
        d2 = d * d
        mom.m2 = d2.sum(axis=0)
        mom.m3 = (d2 * d).sum(axis=0)
        mom.m4 = (d2 * d2).sum(axis=0)
        return mom

    def combine(self, other: "_Moments") -> None:
        na, nb = self.n, other.n
        if nb == 0:
            return
        if na == 0:
            self.n, self.mean, self.m2, self.m3, self.m4 = (
                other.n, other.mean.copy(), other.m2.copy(), other.m3.copy(), other.m4.copy())
            return
        n = na + nb
        delta = other.mean - self.mean
        d2 = delta * delta
        m4 = (self.m4 + other.m4
              + d2 * d2 * na * nb * (na * na - na * nb + nb * nb) / n**3
              + 6.0 * d2 * (na * na * other.m2 + nb * nb * self.m2) / n**2
              + 4.0 * delta * (na * other.m3 - nb * self.m3) / n)
        m3 = (self.m3 + other.m3
              + d2 * delta * na * nb * (na - nb) / n**2
              + 3.0 * delta * (na * other.m2 - nb * self.m2) / n)
        m2 = self.m2 + other.m2 + d2 * na * nb / n
        self.mean = self.mean + delta * nb / n
        self.m2, self.m3, self.m4, self.n = m2, m3, m4, n

    def eb(self) -> np.ndarray:
        """EB = <y^2>/<y>^2 - 1 = (M2/n) / mean^2 (population moments)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return (self.m2 / self.n) / self.mean**2

    def eb_sem(self) -> np.ndarray:
        """Delta-method (influence-function) SE of :meth:`eb`, samples independent.

        With ``mu`` the mean and ``mu_k`` the central moments,
        ``Var = [(mu4 - mu2^2)/mu^4 - 4 mu2 mu3/mu^5 + 4 mu2^3/mu^6] / n``.
        """
        n = self.n
        mu = self.mean
        mu2, mu3, mu4 = self.m2 / n, self.m3 / n, self.m4 / n
        with np.errstate(divide="ignore", invalid="ignore"):
            var = ((mu4 - mu2**2) / mu**4 - 4.0 * mu2 * mu3 / mu**5 + 4.0 * mu2**3 / mu**6) / n
        return np.sqrt(np.maximum(var, 0.0))


#: positions each level of a streaming TAMSD keeps at least (:mod:`gg_taichi.engine.tamsd_stream`): lags below
#: it are exact, longer ones average over >= WINDOW / 2 origins per lag (on the paper scene within 0.18 SE of
#: the full-history trapezoid, docs/performance.md; 32 positions gave 2.1 SE)
WINDOW = 128
#: the streaming history's memory that a larger window may fill: more lags exact where the scene is small
WINDOW_BUDGET = 128e6


def stream_window(n_traces: int, lag_steps, itemsize: int = 8, budget: float | None = None) -> int:
    """The window of a streaming TAMSD of ``n_traces`` = R x N trajectories: the largest power of 2 whose
    multiple-tau history (levels x window x 3 floats a trajectory) fits ``budget`` bytes, at least
    :data:`WINDOW`, and no larger than needed to make every lag exact; ``budget`` None: :data:`WINDOW_BUDGET`."""
    budget = WINDOW_BUDGET if budget is None else budget
    m = int(np.max(lag_steps))
    window = WINDOW
    while window <= m:  # lags >= window are not exact yet: try the next power of 2
        bigger = 2 * window
        levels = int(lag_levels(lag_steps, bigger).max()) + 1
        if n_traces * levels * bigger * 3 * itemsize > budget:
            break
        window = bigger
    return window


def lag_levels(lag_steps, window: int = WINDOW) -> np.ndarray:
    """(n_lags,) int: the multiple-tau level l of each lag m (origins every 2^l samples) for a
    streaming TAMSD that keeps ``window`` positions per level: the finest whose history reaches back m
    samples, m <= (window - 1) 2^l.  l = 0 (every origin, exact) for m < window."""
    m = np.asarray(lag_steps, dtype=np.int64)
    if np.any(m < 1):
        raise ValueError("lags must be >= 1 sample")
    levels = np.zeros(m.size, np.int64)
    while np.any(m > (window - 1) << levels):
        levels = np.where(m > (window - 1) << levels, levels + 1, levels)
    return levels


def _to_steps(values, dt: float, name: str) -> np.ndarray:
    steps = np.unique(np.rint(np.asarray(values, dtype=float).ravel() / dt).astype(np.int64))
    if steps.size == 0:
        raise ValueError(f"no {name} given")
    return steps


# ---------------------------------------------------------------------------
# result container
# ---------------------------------------------------------------------------


@dataclass
class TamsdResult:
    """Time-averaged MSD ``<delta^2(Delta; t)>`` on a (length, lag) grid.

    Index order of all 2D arrays is ``[length, lag]``; entries with
    ``lag > length`` are NaN.

    Attributes
    ----------
    lags, lengths:
        Lag times ``Delta = m dt`` and trajectory lengths ``t = K dt`` (time
        units) actually used (requested values rounded to the grid).
    lag_steps, length_steps:
        The integers ``m`` and ``K``.
    dt:
        Uniform sampling interval.
    mean, sem:
        ``<delta^2>`` (length^2) and its SE, shape ``(n_lengths, n_lags)``.
    per_replica:
        Per-replica particle means, shape ``(R, n_lengths, n_lags)``.
    eb, eb_sem:
        Ergodicity-breaking parameter ``EB = <(delta^2)^2>/<delta^2>^2 - 1``
        over all ``R*N`` traces and its SE (see :func:`ergodicity_breaking`).
    eb_per_replica:
        EB within each replica, shape ``(R, n_lengths, n_lags)``.
    per_particle:
        ``delta^2_i`` with shape ``(R, N, n_lengths, n_lags)`` if requested,
        else ``None``.
    n_replicas, n_particles, error_method:
        As in :class:`gg_taichi.analysis.observables.Estimate`.
    """

    lags: np.ndarray
    lengths: np.ndarray
    lag_steps: np.ndarray
    length_steps: np.ndarray
    dt: float
    mean: np.ndarray
    sem: np.ndarray
    per_replica: np.ndarray
    eb: np.ndarray
    eb_sem: np.ndarray
    eb_per_replica: np.ndarray
    n_replicas: int
    n_particles: int
    error_method: str
    per_particle: np.ndarray | None = field(default=None, repr=False)

    def lag_index(self, lag: float) -> int:
        """Index of the lag nearest to ``lag`` (time units)."""
        return int(np.abs(self.lags - lag).argmin())

    def length_index(self, length: float) -> int:
        """Index of the trajectory length nearest to ``length`` (time units)."""
        return int(np.abs(self.lengths - length).argmin())

    def estimate(self) -> Estimate:
        """The mean TAMSD as an :class:`Estimate` (shape ``(n_lengths, n_lags)``)."""
        return Estimate(self.mean, self.sem, self.per_replica, self.n_replicas,
                        self.n_particles, self.error_method)

    def to_xarray(self):
        """Return an ``xarray.Dataset`` with coordinates ``length`` and ``lag``."""
        import xarray as xr

        coords = {"length": self.lengths, "lag": self.lags}
        data = {
            "tamsd": (("length", "lag"), self.mean),
            "tamsd_sem": (("length", "lag"), self.sem),
            "eb": (("length", "lag"), self.eb),
            "eb_sem": (("length", "lag"), self.eb_sem),
            "tamsd_per_replica": (("replica", "length", "lag"), self.per_replica),
        }
        if self.per_particle is not None:
            data["tamsd_per_particle"] = (("replica", "particle", "length", "lag"), self.per_particle)
        return xr.Dataset(data, coords=coords, attrs={
            "dt": self.dt, "error_method": self.error_method,
            "definition": "paper Eq. 3, trapezoidal rule over k=0..K-m of |x[k+m]-x[k]|^2"})


# ---------------------------------------------------------------------------
# main routine
# ---------------------------------------------------------------------------


def _block_tamsd(x: np.ndarray, lag_steps: np.ndarray, length_steps: np.ndarray,
                 buf: np.ndarray, out: np.ndarray) -> None:
    """TAMSD of one block of particles, written into ``out``.

    ``x`` is ``(b, K_max + 1, d)`` float64 (particle first, C-contiguous),
    ``buf`` a scratch array of the same shape and ``out`` a ``(b, n_lengths,
    n_lags)`` array pre-filled with NaN.
    """
    for j, m in enumerate(lag_steps):
        valid = length_steps >= m
        if not np.any(valid):
            continue
        ks = length_steps[valid]
        ends = ks - m + 1                      # exclusive ends of the k-ranges
        n_inc = int(ends[-1])
        d = buf[:, :n_inc]
        np.subtract(x[:, m:m + n_inc], x[:, :n_inc], out=d)
        np.square(d, out=d)
        starts = np.concatenate(([0], ends[:-1]))
        seg = np.add.reduceat(d, starts, axis=1).sum(axis=-1)   # (b, n_seg)
        np.cumsum(seg, axis=1, out=seg)
        first = d[:, 0].sum(axis=-1)[:, None]                      # d_0
        last = d[:, ends - 1].sum(axis=-1)                          # d_{K-m} of each length
        width = np.maximum(ends - 1, 1)
        trapezoid = (seg - 0.5 * (first + last)) / width
        out[:, valid, j] = np.where(ends >= 2, trapezoid, seg)


def tamsd(
    uniform_position,
    dt: float = 1.0,
    lags=None,
    lengths=None,
    *,
    n_lags: int = DEFAULT_LAGS,
    n_lengths: int = DEFAULT_LENGTHS,
    keep_per_particle: bool = False,
    max_memory: float = 512e6,
    chunk_size: int | None = None,
    block_bytes: float = 2e6,
    block_size: int | None = None,
) -> TamsdResult:
    """Time-averaged MSD (paper Eq. 3) for log-spaced lags and lengths.

    Parameters
    ----------
    uniform_position:
        Unwrapped positions on the uniform grid,
        ``[replica, t_uniform, particle, d]`` or ``[t_uniform, particle, d]``
        (length units).  Any array-like supporting basic slicing
        (``np.ndarray``, ``np.memmap``, ``xarray.DataArray``, netCDF variable);
        it is read one particle chunk at a time and never converted as a whole.
    dt:
        Uniform sampling interval (time units).
    lags, lengths:
        Lag times ``Delta`` and trajectory lengths ``t`` in time units; they
        are rounded to integer multiples of ``dt`` and deduplicated.  Defaults:
        ``n_lags`` log-spaced lags in ``[dt, t_max]`` and ``n_lengths``
        log-spaced lengths in ``[dt, t_max]``, with ``t_max = (n_samples-1) dt``.
        Each needs ``1 <= m`` and ``K <= n_samples - 1``.
    keep_per_particle:
        Also return ``delta^2_i`` of every trace (``R*N*n_lengths*n_lags``
        floats), needed for :func:`amplitude_scatter` and for bootstrap over
        particles.
    max_memory:
        Budget in bytes for the working arrays: the float64 copy of one
        particle chunk (``24 * (K_max+1)`` bytes per particle for ``d = 3``),
        its TAMSD values with the moment temporaries (``~ 48 * n_lengths *
        n_lags`` bytes per particle) and the block scratch (``block_bytes``).
        Sets the chunk size (particles read from the input at a time) unless
        ``chunk_size`` is given.  Measured: N = 1e4 particles x 1e4 samples
        (float32 memmap input, 30 lags x 16 lengths) runs with a tracemalloc
        peak of 0.54 GB at the default 512 MB, in ~30 s on 2 cores.  Outputs come on top: ``~ 7 * 8 * R * n_lengths * n_lags``
        bytes, plus ``8 * R * N * n_lengths * n_lags`` for
        ``keep_per_particle``.
    block_bytes, block_size:
        Within a chunk the increments are computed for blocks of particles of
        about ``block_bytes`` (default 2 MB, cache-sized; or exactly
        ``block_size`` particles), which keeps the arithmetic in cache.

    Returns
    -------
    TamsdResult
        ``mean``, ``sem`` (``[length, lag]``), EB and optional per-particle
        values.
    """
    arr = uniform_position
    ndim = np.ndim(arr) if not hasattr(arr, "ndim") else arr.ndim
    if ndim == 3:
        single = True
        n_time, n_part, dim = arr.shape
        n_rep = 1
    elif ndim == 4:
        single = False
        n_rep, n_time, n_part, dim = arr.shape
    else:
        raise ValueError("uniform_position must be [replica, time, particle, d] or [time, particle, d]")
    if n_time < 2:
        raise ValueError("need at least two uniform samples")
    dt = float(dt)
    if not dt > 0:
        raise ValueError("dt must be positive")

    k_last = n_time - 1
    lag_steps = (log_spaced_steps(k_last, n_lags) if lags is None else _to_steps(lags, dt, "lags"))
    length_steps = (log_spaced_steps(k_last, n_lengths) if lengths is None
                    else _to_steps(lengths, dt, "lengths"))
    if lag_steps[0] < 1:
        raise ValueError("lags must be >= dt")
    if length_steps[0] < 1 or length_steps[-1] > k_last:
        raise ValueError(f"lengths must lie in [dt, {k_last} dt]")
    k_max = int(length_steps[-1])
    n_use = k_max + 1

    row_bytes = 8.0 * dim * n_use            # one particle trajectory in float64
    if block_size is None:
        block_size = int(block_bytes // row_bytes)
    block_size = max(1, min(int(block_size), n_part))
    if chunk_size is None:
        avail = max_memory - block_size * row_bytes
        chunk_size = int(avail // (row_bytes + 8.0 * 6 * length_steps.size * lag_steps.size))
    chunk_size = max(1, min(int(chunk_size), n_part))
    block_size = min(block_size, chunk_size)

    n_len, n_lag = length_steps.size, lag_steps.size
    per_rep_mom = []
    per_particle = (np.empty((n_rep, n_part, n_len, n_lag)) if keep_per_particle else None)
    xbuf = np.empty((chunk_size, n_use, dim))      # particle-major float64 copy of a chunk
    buf = np.empty((block_size, n_use, dim))       # cache-sized scratch for the increments
    vbuf = np.empty((chunk_size, n_len, n_lag))

    for r in range(n_rep):
        mom = _Moments((n_len, n_lag))
        for p0 in range(0, n_part, chunk_size):
            p1 = min(p0 + chunk_size, n_part)
            c = p1 - p0
            raw = arr[:n_use, p0:p1, :] if single else arr[r, :n_use, p0:p1, :]
            x = xbuf[:c]
            x[...] = np.swapaxes(np.asarray(raw), 0, 1)
            x -= x[:, 0:1].copy()       # shift origin: reduces round-off, same increments
            vals = vbuf[:c]
            vals.fill(np.nan)
            for b0 in range(0, c, block_size):
                b1 = min(b0 + block_size, c)
                _block_tamsd(x[b0:b1], lag_steps, length_steps, buf[: b1 - b0], vals[b0:b1])
            mom.combine(_Moments.of(vals))
            if per_particle is not None:
                per_particle[r, p0:p1] = vals
        per_rep_mom.append(mom)

    return _summarize(per_rep_mom, lag_steps, length_steps, dt, n_part, per_particle)


def tamsd_from_traces(traces, dt: float, lag_steps, length_steps) -> TamsdResult:
    """The :class:`TamsdResult` of per-particle values delta^2_i(m; K), computed elsewhere (during a
    run, :mod:`gg_taichi.engine.tamsd_stream`): the same statistics as :func:`tamsd`.

    traces: (R, N, n_lengths, n_lags), NaN where the lag exceeds the length; lag_steps,
    length_steps: the integers m and K (uniform samples); dt: the uniform spacing [time].
    """
    traces = np.asarray(traces, dtype=np.float64)
    if traces.ndim != 4:
        raise ValueError("traces must be [replica, particle, length, lag]")
    lag_steps = np.asarray(lag_steps, dtype=np.int64)
    length_steps = np.asarray(length_steps, dtype=np.int64)
    if traces.shape[2:] != (length_steps.size, lag_steps.size):
        raise ValueError(f"traces of shape {traces.shape} do not match {length_steps.size} lengths x "
                         f"{lag_steps.size} lags")
    per_rep_mom = [_Moments.of(traces[r]) for r in range(traces.shape[0])]
    return _summarize(per_rep_mom, lag_steps, length_steps, float(dt), traces.shape[1], None)


def _summarize(per_rep_mom, lag_steps, length_steps, dt, n_part, per_particle) -> TamsdResult:
    """Mean, SE and EB from each replica's moments over its particles (error convention: module docstring)."""
    n_rep = len(per_rep_mom)
    n_len, n_lag = length_steps.size, lag_steps.size
    per_rep_mean = np.stack([m.mean for m in per_rep_mom])
    if n_rep >= 2:
        mean, sem = mean_sem(per_rep_mean, skip_nan=False)
        method = "replicas"
    else:
        mean = per_rep_mean[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            sem = (np.sqrt(np.maximum(per_rep_mom[0].m2, 0) / (n_part - 1) / n_part)
                   if n_part > 1 else np.full_like(mean, np.nan))
        method = "particles"

    pooled = _Moments((n_len, n_lag))
    for m in per_rep_mom:
        pooled.combine(m)
    eb_rep = np.stack([m.eb() for m in per_rep_mom])
    eb = pooled.eb()
    if n_rep >= 2:
        eb_sem = eb_rep.std(axis=0, ddof=1) / np.sqrt(n_rep)
    else:
        eb_sem = pooled.eb_sem()

    return TamsdResult(
        lags=lag_steps * dt, lengths=length_steps * dt, lag_steps=lag_steps,
        length_steps=length_steps, dt=dt, mean=mean, sem=sem, per_replica=per_rep_mean,
        eb=eb, eb_sem=eb_sem, eb_per_replica=eb_rep, n_replicas=n_rep, n_particles=n_part,
        error_method=method, per_particle=per_particle)


# ---------------------------------------------------------------------------
# derived quantities
# ---------------------------------------------------------------------------


def eb_parameter(samples, axis: int = 0) -> np.ndarray:
    """``EB = <(delta^2)^2> / <delta^2>^2 - 1`` of per-trace values along ``axis``."""
    y = np.asarray(samples, dtype=float)
    m = y.mean(axis=axis)
    return np.mean((y - np.expand_dims(m, axis)) ** 2, axis=axis) / m**2


def ergodicity_breaking(result: TamsdResult) -> Estimate:
    """Ergodicity-breaking parameter ``EB(Delta; t)`` with its standard error.

    ``EB = <(delta^2)^2> / <delta^2>^2 - 1`` with ``<.>`` the average over all
    ``R*N`` particle traces (population moments).  EB -> 0 for an ergodic
    process with self-averaging time averages (e.g. Brownian motion,
    ``EB ~ 4 Delta / (3 t)`` in 1D), EB > 0 quantifies the amplitude scatter.

    SE: if ``R >= 2``, the scatter of the per-replica EB values divided by
    ``sqrt(R)``; if ``R == 1``, the delta-method (influence-function) error
    from the 2nd-4th central moments over particles, treated as independent.

    Returns an :class:`Estimate` of shape ``(n_lengths, n_lags)`` whose
    ``per_replica`` holds the within-replica EB values.
    """
    return Estimate(result.eb, result.eb_sem, result.eb_per_replica, result.n_replicas,
                    result.n_particles, result.error_method)


def amplitude_scatter(result: TamsdResult, length: float, lag: float) -> np.ndarray:
    """Amplitude ratios ``xi_i = delta^2_i / <delta^2>`` of all ``R*N`` traces.

    Evaluated at the stored (length, lag) nearest to the requested values; the
    distribution of ``xi`` (mean 1, variance EB) is the amplitude scatter.
    Requires ``tamsd(..., keep_per_particle=True)``.
    """
    if result.per_particle is None:
        raise ValueError("per-particle values not kept: call tamsd(..., keep_per_particle=True)")
    il, jl = result.length_index(length), result.lag_index(lag)
    y = result.per_particle[:, :, il, jl].ravel()
    return y / y.mean()


def aging(result: TamsdResult, lag: float):
    """Aging curve: ``<delta^2(Delta)>`` versus trajectory length ``t`` at fixed lag.

    This is the quantity of the paper's lower panels of Figs. 2-3 (expected
    ``~ 1/t`` for constant restitution, Eq. 7).  Uses the stored lag nearest
    to ``lag``.

    Returns
    -------
    lengths, mean, sem:
        Arrays over the lengths with ``t >= Delta`` (time units, length^2).
    """
    j = result.lag_index(lag)
    ok = result.length_steps >= result.lag_steps[j]
    return result.lengths[ok], result.mean[ok, j], result.sem[ok, j]
