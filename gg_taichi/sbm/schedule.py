"""The SBM's time steps between output times: one step per interval, or capped by ``dt`` growing by
``dt_growth``. Pure NumPy: the run-size estimate counts steps without Taichi."""

import math

import numpy as np


def step_schedule(t_start, t_stop, dt0=None, growth=1.0):
    """Step boundaries from t_start to t_stop (first t_start, last t_stop).

    ``dt0`` None: one step (the exact integrator's default: a step per output interval).
    Otherwise the step containing time t has length dt0 * growth^k with
    k = floor(log_g(1 + t (g-1)/dt0)), i.e. the geometric grid t_k = dt0 (g^k - 1)/(g - 1);
    with growth = 1 a uniform dt0.  The last step is cut to land on t_stop, so every output
    time is hit exactly.
    """
    if t_stop <= t_start:
        return np.array([t_start])
    if dt0 is None:
        return np.array([t_start, t_stop], dtype=float)
    if growth == 1.0:
        n = max(1, int(math.ceil((t_stop - t_start) / dt0 - 1e-9)))
        edges = t_start + dt0 * np.arange(n + 1, dtype=float)
        edges[-1] = t_stop
        return edges
    edges = [t_start]
    t = t_start
    lg = math.log(growth)
    while t < t_stop:
        k = math.floor(math.log1p(t * (growth - 1) / dt0) / lg + 1e-9)
        t = min(t + dt0 * growth**k, t_stop)
        edges.append(t)
    return np.array(edges)
