"""Underdamped scaled Brownian motion, the paper's effective single-particle model (Eq. 8).

Per Cartesian component  dv/dt + v / tau_v(t) = sqrt(2 D(t)) / tau_v(t) xi(t),  dx/dt = v,
with D(t) = D0 s^(alpha-1), tau_v(t) = tau_v0 s^(1-alpha), s = 1 + t/tau0 (alpha = 0: the
ultraslow case of constant eps; alpha = 1/6: the viscoelastic gas).  M independent walkers
per replica, started at x = 0 with thermal velocities <v_x^2> = D0/tau_v0.

Integrators (``sbm.integrator``):
- ``exact`` (default): the exact Gaussian transition of (x, v) over each step for the
  time-dependent coefficients (:mod:`gg_taichi.theory.sbm_transition`: closed forms for the
  ultraslow law, quadrature to round-off otherwise), so any step is exact and the default
  step schedule is the output grid itself (one step per output interval);
- ``midpoint``: the Ornstein-Uhlenbeck update with D and tau_v frozen at the step's
  midpoint: exact for constant coefficients only (error ~ h^2 in the coefficients' change);
- ``euler``: Euler-Maruyama, the cheap baseline (weak order 1).
``sbm.dt`` / ``sbm.dt_growth`` cap the step (required for midpoint and euler).
The per-step constants are computed once per step in NumPy (shared by all walkers); the
walkers advance in a Taichi kernel, parallel over (replica, walker).  Gaussian numbers come
from Philox keyed by (seed, replica, walker, step), so results do not depend on thread order:
by default a ziggurat on Philox4x32-7 words (:mod:`gg_taichi.sbm.normals`, ~4x cheaper than
Box-Muller per step, docs/performance.md), Box-Muller with ``normal_draw="box-muller"``.
"""

import math

import numpy as np

from .. import backend
from ..backend import ti
from ..engine import rng
from . import normals
from .law import SbmLaw

STREAM_SBM = 7


#: the integrators of ``sbm.integrator``; those that need a step cap ``sbm.dt``
INTEGRATORS = ("exact", "midpoint", "euler")
NEEDS_DT = ("midpoint", "euler")
#: the kernel's normal draws: ``ziggurat`` on Philox4x32-7 (default, :mod:`gg_taichi.sbm.normals`) or
#: ``box-muller`` on Philox4x32-10 (:func:`gg_taichi.engine.rng.normal4`, the draw before issue 17)
NORMAL_DRAWS = ("ziggurat", "box-muller")


def kernel_constants(tr) -> np.ndarray:
    """(K, 5) kernel constants of transitions ``tr`` (:class:`theory.sbm_transition.Transition`).

    decay phi_vv, drift phi_xv, sd_v = sqrt(Sigma_vv), c = Sigma_xv / sd_v and
    sd_x|v = sqrt(Sigma_xx - c^2): the kernel draws v-noise sd_v z_v and x-noise
    c z_v + sd_x|v z_x (z_v, z_x independent standard normals), which has covariance Sigma.
    """
    sd_v = np.sqrt(tr.var_v)
    c = np.where(sd_v > 0, tr.cov_xv / np.where(sd_v > 0, sd_v, 1.0), 0.0)
    return np.stack([tr.phi_vv, tr.phi_xv, sd_v, c, np.sqrt(np.maximum(tr.var_x - c**2, 0.0))], axis=-1)


def step_constants(law: SbmLaw, t0, t1, integrator: str) -> np.ndarray:
    """(K, 6) per-step constants for steps [t0_k, t1_k]: the five of :func:`kernel_constants`, h.

    exact: the exact transition of the time-dependent law (theory.sbm_transition).
    midpoint: the OU transition with D, tau_v frozen at the midpoint (theory.ou_transition).
    euler: 1 - h/tau_v, h, sqrt(2 D h)/tau_v, 0, 0 (midpoint coefficients).
    """
    from ..theory.sbm_transition import ou_transition, sbm_transition

    t0, t1 = np.asarray(t0, dtype=float), np.asarray(t1, dtype=float)
    h = t1 - t0
    out = np.zeros((len(h), 6))
    out[:, 5] = h
    if integrator == "exact":
        out[:, :5] = kernel_constants(sbm_transition(t0, t1, law.tau0, law.tau_v0, law.D0, law.alpha))
        return out
    tm = 0.5 * (t0 + t1)
    D, tv = law.diffusivity(tm), law.tau_v(tm)
    if integrator == "euler":
        out[:, 0] = 1.0 - h / tv
        out[:, 1] = h
        out[:, 2] = np.sqrt(2.0 * D * h) / tv
        return out
    if integrator != "midpoint":
        raise ValueError(f"sbm.integrator: unknown {integrator!r}; use one of {', '.join(INTEGRATORS)}")
    out[:, :5] = kernel_constants(ou_transition(h, D, tv))
    return out


@ti.kernel
def _start_kernel(x: ti.types.ndarray(ndim=3), v: ti.types.ndarray(ndim=3), seed_lo: ti.u32, seed_hi: ti.u32,
                  offset: ti.i32, v_sd: float):
    for r, i in ti.ndrange(x.shape[0], x.shape[1]):
        rr = ti.u32(r + offset)
        g0, g1 = rng.normal2(seed_lo, seed_hi, ti.u32(i), ti.u32(0xFFFFFFFF), rr, ti.u32(STREAM_SBM))
        g2, _g3 = rng.normal2(seed_lo, seed_hi, ti.u32(i), ti.u32(0xFFFFFFFE), rr, ti.u32(STREAM_SBM))
        g = ti.Vector([g0, g1, g2]) * v_sd
        for d in ti.static(range(3)):
            v[r, i, d] = g[d]
            x[r, i, d] = 0.0


@ti.func
def _step(xx, vv, coef: ti.template(), s, k, i, rr, seed_lo, seed_hi, zig: ti.template(), euler: ti.template(),
          ziggurat: ti.template()):
    """Walker i of replica rr: step number k (global: the RNG's key) with the constants coef[s]."""
    ks = ti.cast(k & ti.i64(0x7FFFFFFF), ti.u32)
    a, drift, sd_v = coef[s, 0], coef[s, 1], coef[s, 2]
    zv = ti.Vector([0.0, 0.0, 0.0])
    zx = ti.Vector([0.0, 0.0, 0.0])
    if ti.static(ziggurat):  # one Philox-7 word per normal (sbm.normals)
        w0, w1, w2, w3 = normals.philox4x32_7(ti.u32(i), ks, rr, ti.u32(STREAM_SBM), seed_lo, seed_hi)
        if ti.static(euler):
            z0, z1, z2 = normals.ziggurat3(w0, w1, w2, zig, seed_lo, seed_hi, ti.u32(i), ks, rr)
            zv = ti.Vector([z0, z1, z2])
        else:
            w4, w5, _w6, _w7 = normals.philox4x32_7(ti.u32(i), ks | ti.u32(0x80000000), rr,
                                                    ti.u32(STREAM_SBM), seed_lo, seed_hi)
            z0, z1, z2, z3, z4, z5 = normals.ziggurat6(w0, w1, w2, w3, w4, w5, zig, seed_lo, seed_hi,
                                                       ti.u32(i), ks, rr)
            zv = ti.Vector([z0, z1, z2])
            zx = ti.Vector([z3, z4, z5])
    else:  # Box-Muller on Philox-10 (engine.rng.normal4), the draw before issue 17
        z0, z1, z2, z3 = rng.normal4(seed_lo, seed_hi, ti.u32(i), ks, rr, ti.u32(STREAM_SBM))
        zv = ti.Vector([z0, z1, z2])
        if ti.static(not euler):
            z4, z5, _z6, _z7 = rng.normal4(seed_lo, seed_hi, ti.u32(i), ks | ti.u32(0x80000000), rr,
                                           ti.u32(STREAM_SBM))
            zx = ti.Vector([z3, z4, z5])
    if ti.static(euler):
        xx += vv * drift
        vv = vv * a + zv * sd_v
    else:
        c, sd_x = coef[s, 3], coef[s, 4]
        xx += vv * drift + zv * c + zx * sd_x
        vv = vv * a + zv * sd_v
    return xx, vv


@ti.kernel
def _steps_kernel(x: ti.types.ndarray(ndim=3), v: ti.types.ndarray(ndim=3), coef: ti.types.ndarray(),
                  n: ti.i32, k0: ti.i64, seed_lo: ti.u32, seed_hi: ti.u32, offset: ti.i32,
                  zig: ti.types.ndarray(ndim=2), euler: ti.template(), ziggurat: ti.template()):
    for r, i in ti.ndrange(x.shape[0], x.shape[1]):
        xx = ti.Vector([x[r, i, 0], x[r, i, 1], x[r, i, 2]])
        vv = ti.Vector([v[r, i, 0], v[r, i, 1], v[r, i, 2]])
        rr = ti.u32(r + offset)
        for s in range(n):
            xx, vv = _step(xx, vv, coef, s, k0 + s, i, rr, seed_lo, seed_hi, zig, euler, ziggurat)
        for d in ti.static(range(3)):
            x[r, i, d] = xx[d]
            v[r, i, d] = vv[d]


@ti.kernel
def _sampled_steps_kernel(x: ti.types.ndarray(ndim=3), v: ti.types.ndarray(ndim=3), coef: ti.types.ndarray(),
                          step_end: ti.types.ndarray(dtype=ti.i32, ndim=1), k0: ti.i64, seed_lo: ti.u32,
                          seed_hi: ti.u32, offset: ti.i32, zig: ti.types.ndarray(ndim=2),
                          upos: ti.types.ndarray(ndim=4), uslot: ti.types.ndarray(dtype=ti.i32, ndim=1),
                          lpos: ti.types.ndarray(ndim=4), lvel: ti.types.ndarray(ndim=4),
                          lslot: ti.types.ndarray(dtype=ti.i32, ndim=1), euler: ti.template(),
                          ziggurat: ti.template()):
    """The steps of a block of samples: sample b after the steps up to step_end[b] (exclusive, cumulative),
    written into upos[r, uslot[b]] and lpos/lvel[r, lslot[b]] where the slot is >= 0."""
    for r, i in ti.ndrange(x.shape[0], x.shape[1]):
        xx = ti.Vector([x[r, i, 0], x[r, i, 1], x[r, i, 2]])
        vv = ti.Vector([v[r, i, 0], v[r, i, 1], v[r, i, 2]])
        rr = ti.u32(r + offset)
        s = 0
        for b in range(step_end.shape[0]):
            while s < step_end[b]:
                xx, vv = _step(xx, vv, coef, s, k0 + s, i, rr, seed_lo, seed_hi, zig, euler, ziggurat)
                s += 1
            u = uslot[b]
            if u >= 0:
                for d in ti.static(range(3)):
                    upos[r, u, i, d] = xx[d]
            k = lslot[b]
            if k >= 0:
                for d in ti.static(range(3)):
                    lpos[r, k, i, d] = xx[d]
                    lvel[r, k, i, d] = vv[d]
        for d in ti.static(range(3)):
            x[r, i, d] = xx[d]
            v[r, i, d] = vv[d]


class SBM:
    """R replicas of M walkers; x, v: (R, M, 3) NumPy arrays [length], [length/time].

    The state lives in NumPy arrays that the kernels (module-level, so compiled once per
    process and dtype, not once per model) update in place: a snapshot is a copy, and the
    exact integrator, one step per output sample, pays no field-to-NumPy transfer.
    """

    def __init__(self, replicas: int, n_walkers: int, integrator: str = "exact", normal_draw: str = "ziggurat"):
        self.info = backend.ensure()
        self.R, self.M = int(replicas), int(n_walkers)
        self.euler = integrator == "euler"
        if integrator not in INTEGRATORS:
            raise ValueError(f"sbm.integrator: unknown {integrator!r}; use one of {', '.join(INTEGRATORS)}")
        if normal_draw not in NORMAL_DRAWS:
            raise ValueError(f"normal_draw: unknown {normal_draw!r}; use one of {', '.join(NORMAL_DRAWS)}")
        self.ziggurat = normal_draw == "ziggurat"
        dtype = np.float64 if self.info.fp == ti.f64 else np.float32
        self.zig = normals.ziggurat_tables(dtype)
        self.x = np.zeros((self.R, self.M, 3), dtype)
        self.v = np.zeros((self.R, self.M, 3), dtype)
        self.step = 0  # steps done (the RNG's step counter)
        self._staged = None  # run_samples' host rows of uniform positions

    def start(self, law: SbmLaw, seed: int, replica_offset: int = 0) -> None:
        self.seed = rng.split_seed(seed)
        self.offset = int(replica_offset)
        _start_kernel(self.x, self.v, *self.seed, self.offset, math.sqrt(law.D0 / law.tau_v0))
        self.step = 0

    def run(self, coef: np.ndarray) -> None:
        """Apply the steps of ``coef`` ((K, 6) from :func:`step_constants`)."""
        fp = np.float64 if self.info.precision == "f64" else np.float32  # an f32 run holds no f64
        # launches of at most loop_limit / 2 steps where the driver caps the loop iterations
        # of an invocation (lavapipe); same bits: each step is keyed by its own number
        most = len(coef) if self.info.loop_limit is None else max(1, self.info.loop_limit // 2)
        for k in range(0, len(coef), max(most, 1)):
            part = np.ascontiguousarray(coef[k:k + most], dtype=fp)
            _steps_kernel(self.x, self.v, part, len(part), self.step, *self.seed, self.offset, self.zig,
                          self.euler, self.ziggurat)
            self.step += len(part)

    def run_samples(self, coef: np.ndarray, step_end, block) -> None:
        """The steps of ``coef`` ((K, 6)), sampled after the first step_end[b] of them into ``block``
        (an :class:`gg_taichi.engine.edmd.SampleBlock`: uslot, lslot, upos (a device field), lpos, lvel): one launch for
        the block, the same bits as :meth:`run` and a copy per sample.  Backends that cap the loop
        iterations of an invocation (lavapipe) take a launch per sample."""
        step_end = np.ascontiguousarray(step_end, dtype=np.int32)
        if self.info.loop_limit is not None:
            done, staged = 0, None
            for b, end in enumerate(step_end):
                self.run(coef[done:end])
                done = int(end)
                if block.uslot[b] >= 0:
                    staged = block.upos.to_numpy() if staged is None else staged
                    staged[:, block.uslot[b]] = self.x
                if block.lslot[b] >= 0:
                    block.lpos[:, block.lslot[b]] = self.x
                    block.lvel[:, block.lslot[b]] = self.v
            if staged is not None:
                block.upos.from_numpy(staged)
            return
        fp = np.float64 if self.info.precision == "f64" else np.float32
        part = np.ascontiguousarray(coef if len(coef) else np.zeros((1, 6)), dtype=fp)
        # the uniform rows through a host array, then to the device field: a field argument changes how
        # LLVM contracts the position update (round-off: the datasets would lose their bits)
        staged = np.zeros(block.upos.shape + (3,), fp) if self._staged is None else self._staged
        self._staged = staged
        _sampled_steps_kernel(self.x, self.v, part, step_end, self.step, *self.seed, self.offset, self.zig,
                              staged, block.uslot, block.lpos, block.lvel, block.lslot, self.euler,
                              self.ziggurat)
        if np.any(block.uslot >= 0):
            block.upos.from_numpy(staged)
        self.step += int(step_end[-1]) if step_end.size else 0

    def positions(self) -> np.ndarray:
        """(R, M, 3) float64, a copy."""
        return self.x.astype(np.float64)

    def velocities(self) -> np.ndarray:
        return self.v.astype(np.float64)
