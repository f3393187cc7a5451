"""The sampling grids of a spec: t = 0 plus a log grid (or explicit times), and the uniform grid.

These grids fix the datasets' output times, so their arithmetic is part of the bits: the
default first log time is min(tau / 100, t_end * 1e-5) with tau the model's short time
(the initial Enskog collision time from :mod:`gg_taichi.theory.kinetic` for EDMD).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Optional

import numpy as np

from .blocks import DEFAULT_LOG_SAMPLES
from .derived import collision_time

if TYPE_CHECKING:  # annotations only: spec.py imports this module
    from .spec import Spec

#: the default t_min is at most this fraction of the model's short time scale
T_MIN_SHORT_FRACTION = 1e-2
#: ... and at most this fraction of t_end (so the grid spans >= 5 decades)
T_MIN_T_END_FRACTION = 1e-5


def _short_time(spec: Spec) -> float:
    if spec.model == "sbm" and spec.sbm is not None and spec.sbm.law != "from_edmd":
        return float(spec.sbm.tau_v0)  # type: ignore[arg-type]
    return collision_time(spec)


def _n_log(spec: Spec) -> int:
    n = spec.sampling.log_samples
    return DEFAULT_LOG_SAMPLES if n is None else n


def t_min(spec: Spec) -> float:
    """First log-spaced time: sampling.t_min, else min(tau / 100, t_end * 1e-5) with tau
    the model's short time (EDMD: initial Enskog collision time; SBM: tau_v0; SBM
    from_edmd: the collision time of sbm.edmd)."""
    if spec.sampling.t_min is not None:
        return spec.sampling.t_min
    return min(T_MIN_SHORT_FRACTION * _short_time(spec), T_MIN_T_END_FRACTION * spec.sampling.t_end)


def log_times(spec: Spec) -> np.ndarray:
    """Output times for T, MSD, VACF: 0, then sampling.times if given, else log_samples
    log-spaced times from t_min(spec) to t_end (just t_end when log_samples == 1)."""
    if spec.sampling.times is not None:
        return np.concatenate([[0.0], np.asarray(spec.sampling.times, dtype=np.float64)])
    n = _n_log(spec)
    t_end = spec.sampling.t_end
    if n == 1:
        return np.array([0.0, t_end])
    grid = np.geomspace(t_min(spec), t_end, n)
    grid[-1] = t_end
    return np.concatenate([[0.0], grid])


def uniform_times(spec: Spec) -> Optional[np.ndarray]:
    """The uniform grid k * uniform_dt, k = 0 .. floor(uniform_t_max / uniform_dt) (t_max
    defaults to t_end), or None without uniform_dt."""
    s = spec.sampling
    if s.uniform_dt is None:
        return None
    t_max = s.uniform_t_max if s.uniform_t_max is not None else s.t_end
    k = int(math.floor(t_max / s.uniform_dt * (1.0 + 1e-12)))
    return s.uniform_dt * np.arange(k + 1, dtype=np.float64)
