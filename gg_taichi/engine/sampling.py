"""Samples of the state, and the removal of the round-off drift of the momentum.

A sample at time t reads every particle at t without changing the event sequence
(positions extrapolated along the free flight, unwrapped by the images crossed).  Sums
over a replica's particles run serially in a fixed order, so they give the same bits on
every run and backend thread count (float atomics would not).

Momentum drift: each collision conserves momentum only to the round-off of the speeds
of its time, so the early, fast collisions leave a mean velocity ~1e-17 that a gas
cooled by 1e-34 no longer dwarfs; it then carries every particle across cells together.
Per-particle time stamps keep times well conditioned, so this drift is the one thing to
undo: where |<v> - v_drift| exceeds ``tolerance`` times the thermal speed, the drift is
subtracted from every velocity -- a Galilean shift, invisible to the relative motion.
"""

import numpy as np

from ..backend import ti
from .state import move_to, position_at

#: drift of the mean velocity, relative to the thermal speed, that is removed at a sample;
#: 1e4 ulp: far above one collision's round-off, far below anything physical
MOMENTUM_TOLERANCE = {"f64": 1e4 * 2.0**-52, "f32": 1e4 * 2.0**-23}


def momentum_tolerance(precision: str, tolerance: float | None = None) -> float:
    """The drift tolerance an engine of ``precision`` uses: ``tolerance``, or the precision's
    MOMENTUM_TOLERANCE when None; ``math.inf`` never removes the drift."""
    if tolerance is None:
        return MOMENTUM_TOLERANCE[precision]
    tolerance = float(tolerance)
    if not tolerance >= 0:  # also NaN
        raise ValueError(f"momentum_tolerance: {tolerance} must be >= 0 (math.inf: never remove the drift)")
    return tolerance


def drifted_replicas(moments: np.ndarray, v_drift: np.ndarray, n: int, tolerance: float) -> np.ndarray:
    """(R,) int32, 1 where the mean velocity has drifted from ``v_drift`` (R, 3) by more than
    ``tolerance`` times the thermal speed.  ``moments`` (R, 4): per replica the sum of v
    (3) and of |v|^2 over its ``n`` particles (the snapshot's serial device sums: NumPy's
    reductions over the particle axis cost more than the event loop between close samples)."""
    mean = moments[:, :3] / n
    drift = mean - v_drift
    v_th = np.sqrt(np.maximum(moments[:, 3] / n - (mean**2).sum(-1), 0.0))
    return (np.linalg.norm(drift, axis=-1) > tolerance * v_th).astype(np.int32)


@ti.func
def velocity_sums(st: ti.template(), r, mean):
    """(sum of v - mean, sum of |v - mean|^2) over replica r, serial: reproducible bits.

    In the working precision (an f32 run holds no f64).  f32 sums by blocks of 1024
    (round-off ~ (1024 + N / 1024) ulp instead of ~ N ulp); f64 in one pass."""
    B = ti.static(1024 if st.fp == ti.f32 else st.N)
    sv = ti.Vector([0.0, 0.0, 0.0], dt=st.fp)
    sv2 = ti.cast(0.0, st.fp)
    for b in range((st.N + B - 1) // B):
        pv = ti.Vector([0.0, 0.0, 0.0], dt=st.fp)
        pv2 = ti.cast(0.0, st.fp)
        if ti.static(B == st.N):  # one block: the sums themselves (no partial to add)
            pv = sv
            pv2 = sv2
        for i in range(b * B, ti.min(b * B + B, st.N)):
            v = st.vel[r, i] - mean
            pv += v
            pv2 += v.dot(v)
        if ti.static(B == st.N):
            sv = pv
            sv2 = pv2
        else:
            sv += pv
            sv2 += pv2
    return sv, sv2


@ti.func
def remove_drift(st: ti.template(), r, t):
    """Replica r: every particle moved to t and the mean velocity's drift from ``v_drift``
    subtracted (serial sum); the caller leaves every prediction pending (``EDMD.predicted`` = 0)."""
    sv, _sv2 = velocity_sums(st, r, ti.Vector([0.0, 0.0, 0.0], dt=st.fp))
    drift = sv / st.N - st.v_drift[r]
    st.t_now[r] = t
    for i in range(st.N):
        move_to(st, r, i, t)
        st.vel[r, i] = st.vel[r, i] - drift


@ti.func
def write_particle(st: ti.template(), pos: ti.template(), vel: ti.template(), r, i, t):
    """pos[r, i] = unwrapped position of particle i at t, vel[r, i] = its velocity."""
    L = ti.static(st.box_length)
    x = position_at(st, r, i, t) + ti.cast(st.img[r, i], st.fp) * L
    v = st.vel[r, i]
    for d in ti.static(range(3)):
        pos[r, i, d] = x[d]
        vel[r, i, d] = v[d]


@ti.func
def unwrapped_position(st: ti.template(), r, i, t):
    """The unwrapped position of particle i of replica r at t (the images crossed added back)."""
    return position_at(st, r, i, t) + ti.cast(st.img[r, i], st.fp) * ti.static(st.box_length)


@ti.func
def write_position(st: ti.template(), out: ti.template(), r, k, i, t):
    """out[r, k, i, :] = the unwrapped position of particle i at t (sample k of a block, an array)."""
    x = unwrapped_position(st, r, i, t)
    for d in ti.static(range(3)):
        out[r, k, i, d] = x[d]


@ti.func
def write_replica(st: ti.template(), counts: ti.template(), virial: ti.template(), moments: ti.template(), r):
    """counts[r] = (collisions, crossings, stale), virial[r], moments[r] = (sum of v, sum of |v|^2)."""
    counts[r, 0] = st.n_coll[r]
    counts[r, 1] = st.n_cross[r]
    counts[r, 2] = st.n_stale[r]
    virial[r] = st.virial[r]
    sv, sv2 = velocity_sums(st, r, ti.Vector([0.0, 0.0, 0.0], dt=st.fp))
    for d in ti.static(range(3)):
        moments[r, d] = sv[d]
    moments[r, 3] = sv2
