"""The time-averaged MSD (paper Eq. 3) accumulated while a run samples, without its history.

On the uniform grid t_j = j dt the TAMSD of particle i for a lag m and a length K is the
trapezoid over origins k = 0 .. K - m of d_k = |x[k + m] - x[k]|^2
(:mod:`gg_taichi.analysis.tamsd`, the full-history oracle).  Here every uniform sample x[j]
goes once through a kernel that keeps, per particle, only

* a multiple-tau history (Ramirez, Sukumaran, Vorselaars & Likhtman, J. Chem. Phys. 133,
  154103, 2010): level l holds the last ``window`` positions at times that are multiples of
  h = 2^l;
* per lag: the running sum of d over its origins, the first and the last d.

A lag m is served by the finest level whose history reaches back m samples
(m <= (window - 1) h): at j with (j - m) a multiple of h, d_{j-m} = |x[j] - x[j-m]|^2 is
added.  So lags m < window are exact (h = 1: every origin, the oracle's sum); longer lags use
every h-th origin, h ~ m / window, which changes only the quadrature of the integral over
origins, not the increments.  At a length K (a requested one: j = K) each particle's
delta^2(m; K) is written, for every lag m <= K:

    h = 1:  [sum_{k=0}^{K-m} d_k - (d_0 + d_{K-m}) / 2] / (K - m)          (the oracle's trapezoid)
    h > 1:  [h (sum_o d_o - (d_0 + d_last) / 2) + d_last (K - m - k_last)] / (K - m)
            (trapezoid over the origins o = 0, h, .., k_last = h floor((K - m) / h), the
            remainder at d_last)
    m = K:  d_0 = |x[K] - x[0]|^2.

Memory per particle: levels x window positions and 3 numbers per lag, independent of the number
of uniform samples (levels grow as log2 of the longest lag); the values written are
(R, N, n_lengths, n_lags).  Positions are kept relative to x[0] (round-off).  The kernel runs
parallel over (replica, particle), each particle's samples in order: no atomics, the same bits on
every thread count.  Array shapes below: R replicas, N particles, B samples of a block.
"""

import numpy as np

from ..backend import ti

@ti.data_oriented
class TamsdStream:
    """Per-particle delta^2(Delta; t) (Eq. 3) of R x N trajectories fed a block of uniform samples at a time.

    lag_steps, length_steps: sorted unique ints m and K (lags and lengths in samples,
    1 <= m, K <= n_uniform - 1); levels: each lag's level l (origins every 2^l samples; with m <=
    (window - 1) 2^l: :func:`gg_taichi.analysis.tamsd.lag_levels` chooses the finest); ``dtype``: the working precision (np.float64 or np.float32:
    an f32 run holds no f64).  Feed :meth:`add` with consecutive blocks (R, B, N, 3) of
    unwrapped positions; :meth:`values` gives (R, N, n_lengths, n_lags) with NaN where m > K.
    The state lives in fields (on the device of a GPU backend) whose shapes are compile-time
    constants: one compile per (R, N, lags, lengths), ~2x faster than runtime-shaped ndarrays.
    """

    def __init__(self, replicas: int, n_particles: int, n_uniform: int, lag_steps, length_steps, levels,
                 window: int, dtype=np.float64):
        self.R, self.N, self.n_uniform, self.window = int(replicas), int(n_particles), int(n_uniform), int(window)
        if self.window < 2 or self.window & (self.window - 1):
            raise ValueError(f"window {window}: a power of 2 >= 2")
        self.lag_steps = np.asarray(lag_steps, dtype=np.int64)
        self.length_steps = np.asarray(length_steps, dtype=np.int64)
        if self.length_steps.size == 0 or self.length_steps[-1] > self.n_uniform - 1 or self.length_steps[0] < 1:
            raise ValueError(f"TAMSD lengths must lie in [1, {self.n_uniform - 1}] samples")
        self.levels = np.asarray(levels, dtype=np.int64)
        if self.levels.shape != self.lag_steps.shape or np.any(self.lag_steps > (self.window - 1) << self.levels):
            raise ValueError("each lag m needs a level l with m <= (window - 1) 2^l")
        self.n_levels = int(self.levels.max()) + 1
        self.dtype = np.dtype(dtype)
        fp = ti.f64 if self.dtype == np.float64 else ti.f32
        self.fp = fp
        self.n_lag, self.n_len = self.lag_steps.size, self.length_steps.size
        self.n_exact = int((self.levels == 0).sum())  # the level-0 lags come first (lags sorted)
        if np.any(np.diff(self.lag_steps) <= 0):
            raise ValueError("lag steps must be sorted and distinct")
        R, N = self.R, self.N
        self.x0 = ti.Vector.field(3, fp, (R, N))  # x[0]: positions are kept relative to it
        self.ring = ti.Vector.field(3, fp, (R, N, self.n_levels * self.window))  # level l: l*window + slot
        self.acc = ti.Vector.field(3, fp, (R, N, self.n_lag))  # per lag: (sum of d, first d, last d)
        self.trace = ti.field(fp, (R, N, self.n_len, self.n_lag))  # delta^2_i(m; K)
        self.lag_m = ti.field(ti.i32, self.n_lag)
        self.lag_l = ti.field(ti.i32, self.n_lag)
        self.length_of = ti.field(ti.i32, self.n_uniform)  # sample j -> index of the length K = j, or -1
        self.length_k = ti.field(ti.i32, self.n_len)
        self.lag_m.from_numpy(self.lag_steps.astype(np.int32))
        self.lag_l.from_numpy(self.levels.astype(np.int32))
        length_of = np.full(self.n_uniform, -1, np.int32)
        length_of[self.length_steps] = np.arange(self.n_len, dtype=np.int32)
        self.length_of.from_numpy(length_of)
        self.length_k.from_numpy(self.length_steps.astype(np.int32))
        self.n_done = 0  # uniform samples fed so far

    def reset(self) -> None:
        """Empty again, as a new accumulator (another run of the same grids: :mod:`.pool`)."""
        self.acc.fill(0)
        self.trace.fill(0)
        self.n_done = 0

    def add(self, block, n: int | None = None) -> None:
        """The next uniform samples n_done .. n_done + n - 1: the first ``n`` rows (all by default) of
        ``block``, unwrapped positions as a Taichi vector field (R, rows, N) on the device (read there)
        or an array (R, B, N, 3)."""
        nb = int(block.shape[1]) if n is None else int(n)
        if self.n_done + nb > self.n_uniform:
            raise ValueError(f"{self.n_done + nb} uniform samples fed, the grid has {self.n_uniform}")
        if nb and isinstance(block, np.ndarray):
            self._accumulate_array(np.ascontiguousarray(block[:, :nb], dtype=self.dtype), nb, self.n_done)
        elif nb:
            self._accumulate_field(block, nb, self.n_done)
        self.n_done += nb

    def compile(self, block=None) -> None:
        """Compile the kernel for ``block`` (a field, or arrays when None) or load it from the offline cache,
        with a launch that takes no sample."""
        if block is None:
            self._accumulate_array(np.zeros((self.R, 1, self.N, 3), self.dtype), 0, self.n_done)
        else:
            self._accumulate_field(block, 0, self.n_done)

    @ti.kernel
    def _accumulate_array(self, xs: ti.types.ndarray(ndim=4), nb: ti.i32, j0: ti.i32):
        """Samples j0 .. j0+nb-1 of the array xs (R, B, N, 3)."""
        for r, i in ti.ndrange(self.R, self.N):
            if j0 == 0 and nb > 0:
                self.x0[r, i] = ti.Vector([xs[r, 0, i, 0], xs[r, 0, i, 1], xs[r, 0, i, 2]])
            origin = self.x0[r, i]
            for b in range(nb):
                self._take(r, i, j0 + b, ti.Vector([xs[r, b, i, 0], xs[r, b, i, 1], xs[r, b, i, 2]]) - origin)

    @ti.kernel
    def _accumulate_field(self, xs: ti.template(), nb: ti.i32, j0: ti.i32):
        """Samples j0 .. j0+nb-1 of the vector field xs (R, rows, N)."""
        for r, i in ti.ndrange(self.R, self.N):
            if j0 == 0 and nb > 0:
                self.x0[r, i] = xs[r, 0, i]
            origin = self.x0[r, i]
            for b in range(nb):
                self._take(r, i, j0 + b, xs[r, b, i] - origin)

    @ti.func
    def _take(self, r, i, j, xr):
        """Uniform sample j of particle i (xr = x[j] - x[0]): into the rings, the lag sums and, at a
        length, the traces."""
        W = ti.static(self.window)
        for l in range(ti.static(self.n_levels)):  # level l keeps the multiples of 2^l
            if j & ((1 << l) - 1) != 0:
                break  # no multiple of any coarser spacing either
            self.ring[r, i, l * W + ((j >> l) & (W - 1))] = xr
        for q in range(ti.static(self.n_exact)):  # level 0: every origin
            k = j - self.lag_m[q]
            if k >= 0:
                dx = xr - self.ring[r, i, (k & (W - 1))]
                self._add(r, i, q, k, dx.dot(dx))
        for q in range(ti.static(self.n_exact), ti.static(self.n_lag)):  # every 2^l-th origin
            k = j - self.lag_m[q]
            l = self.lag_l[q]
            if k >= 0 and k & ((1 << l) - 1) == 0:
                dx = xr - self.ring[r, i, l * W + ((k >> l) & (W - 1))]
                self._add(r, i, q, k, dx.dot(dx))
        L = self.length_of[j]
        if L >= 0:
            self._write_traces(r, i, L)

    @ti.func
    def _add(self, r, i, q, k, dd):
        """Lag q's increment of origin k: (sum, first, last) of its d updated (the sum starts at 0)."""
        self.acc[r, i, q][0] += dd
        self.acc[r, i, q][2] = dd
        if k == 0:
            self.acc[r, i, q][1] = dd

    @ti.func
    def _write_traces(self, r, i, L):
        """delta^2_i(m; K) of every lag m <= K at the length K = length_k[L] (the module docstring's
        trapezoids); 0 where m > K (masked on the host)."""
        K = self.length_k[L]
        for q in range(ti.static(self.n_lag)):
            m = self.lag_m[q]
            a = self.acc[r, i, q]
            v = a[1] * 0.0
            if m == K:
                v = a[1]
            elif m < K:
                l = self.lag_l[q]
                span = K - m
                k_last = (span >> l) << l
                if l == 0:
                    v = (a[0] - 0.5 * (a[1] + a[2])) / span
                elif k_last == 0:
                    v = a[1]
                else:
                    v = ((1 << l) * (a[0] - 0.5 * (a[1] + a[2])) + a[2] * (span - k_last)) / span
            self.trace[r, i, L, q] = v

    def values(self) -> np.ndarray:
        """(R, N, n_lengths, n_lags) float64 delta^2_i(m; K); NaN where m > K or K not reached yet."""
        v = self.trace.to_numpy().astype(np.float64)
        reached = self.length_steps <= self.n_done - 1
        mask = (self.lag_steps[None, :] > self.length_steps[:, None]) | ~reached[:, None]
        v[:, :, mask] = np.nan
        return v

    @property
    def nbytes(self) -> int:
        """Device bytes of the accumulator's state."""
        return self.dtype.itemsize * self.R * self.N * (3 + 3 * self.n_levels * self.window + 3 * self.n_lag
                                                        + self.n_len * self.n_lag)
