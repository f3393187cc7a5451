"""Underdamped scaled Brownian motion, the paper's effective single-particle model (Eq. 8).

Per Cartesian component  dv/dt + v / tau_v(t) = sqrt(2 D(t)) / tau_v(t) xi(t),  dx/dt = v,
with D(t) = D0 s^(alpha-1), tau_v(t) = tau_v0 s^(1-alpha), s = 1 + t/tau0 (alpha = 0: the
ultraslow case of constant eps; alpha = 1/6: the viscoelastic gas).  M independent walkers
per replica, started at x = 0 with thermal velocities <v_x^2> = D0/tau_v0.

Integrators (the coefficients of a step are taken at its midpoint and frozen):
- ``exact``: the Ornstein-Uhlenbeck update of (x, v) with its correlated Gaussian increments,
  exact for constant coefficients whatever the step;
- ``euler``: Euler-Maruyama, the cheap baseline (weak order 1).
The per-step constants are computed once per step in NumPy (shared by all walkers); the
walkers advance in a Taichi kernel, parallel over (replica, walker).  Gaussian numbers come
from Philox keyed by (seed, replica, walker, step), so results do not depend on thread order.
"""

import math
from dataclasses import dataclass

import numpy as np

from . import backend
from .backend import ti
from .engine import rng

STREAM_SBM = 7


@dataclass(frozen=True)
class SbmLaw:
    """D(t) = D0 s^(alpha-1), tau_v(t) = tau_v0 s^(1-alpha), s = 1 + t/tau0."""

    D0: float
    tau0: float
    tau_v0: float
    alpha: float = 0.0

    def diffusivity(self, t):
        return self.D0 * (1.0 + np.asarray(t) / self.tau0) ** (self.alpha - 1.0)

    def tau_v(self, t):
        return self.tau_v0 * (1.0 + np.asarray(t) / self.tau0) ** (1.0 - self.alpha)


def law_from_spec(sbm) -> SbmLaw:
    """The law of an ``sbm:`` block; ``from_edmd`` derives it from kinetic theory.

    Constant eps: the Haff case, alpha = 0, tau0 from Haff's law (with a2), D0 = T0 tau_v0 / m
    as in the paper, with tau_v0 the kinetic-theory candidate ``sbm.tau_v`` (default
    ``sonine``, 3 tau_c/2 x 4/(1+eps)^2: the one the EDMD gas's velocity correlations
    support, beta = 8.44 +- 0.15 measured against 9.02; the paper's 3 tau_c/2 gives 11.1).  Viscoelastic: alpha = 1/6 (T ~ t^-5/3, D ~ t^-5/6)
    with the leading-order viscoelastic tau0.
    """
    if sbm.law == "ultraslow":
        return SbmLaw(sbm.D0, sbm.tau0, sbm.tau_v0, 0.0)
    if sbm.law == "power":
        return SbmLaw(sbm.D0, sbm.tau0, sbm.tau_v0, sbm.alpha)
    from .theory import collision_time, kinetic_parameters, viscoelastic_tau0

    sc = sbm.edmd
    s, r, i = sc.system, sc.restitution, sc.initial
    if r.law == "constant":
        kp = kinetic_parameters(s.n_particles, s.box_length, s.radius, s.mass, i.temperature, r.value,
                                tau_v_factor=sbm.tau_v or "sonine")
        return SbmLaw(kp.D0, kp.tau0, kp.tau_v0, 0.0)
    tau_c = collision_time(s.n_particles, s.box_length, s.radius, s.mass, i.temperature)
    tau_v0 = 1.5 * tau_c
    return SbmLaw(i.temperature * tau_v0 / s.mass,
                  viscoelastic_tau0(s.n_particles, s.box_length, s.radius, s.mass, i.temperature, r.c1),
                  tau_v0, 1.0 / 6.0)


def step_schedule(t_start, t_stop, dt0, growth=1.0):
    """Step boundaries from t_start to t_stop (first t_start, last t_stop).

    The step containing time t has length dt0 * growth^k with k = floor(log_g(1 + t (g-1)/dt0)),
    i.e. the geometric grid t_k = dt0 (g^k - 1)/(g - 1); with growth = 1 a uniform dt0.  The
    last step is cut to land on t_stop, so every output time is hit exactly.
    """
    if t_stop <= t_start:
        return np.array([t_start])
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


def step_constants(law: SbmLaw, t0, t1, integrator: str) -> np.ndarray:
    """(K, 6) per-step constants for steps [t0_k, t1_k] with midpoint-frozen coefficients.

    exact: decay E = exp(-h/tau_v), drift (1-E) tau_v, sd_v, c_xv / sd_v, sd_x|v (Eq. 8 OU
    solution: Var v = (D/tau_v)(1-E^2), Cov = D (1-E)^2, Var x = 2 D tau_v f(h/tau_v),
    f(u) = u - 2(1-e^-u) + (1-e^-2u)/2, by its series for small u).
    euler: 1 - h/tau_v, h, sqrt(2 D h)/tau_v, 0, 0.
    """
    h = t1 - t0
    tm = 0.5 * (t0 + t1)
    D, tv = law.diffusivity(tm), law.tau_v(tm)
    out = np.zeros((len(h), 6))
    out[:, 5] = h
    if integrator == "euler":
        out[:, 0] = 1.0 - h / tv
        out[:, 1] = h
        out[:, 2] = np.sqrt(2.0 * D * h) / tv
        return out
    u = h / tv
    one_minus_e = -np.expm1(-u)
    E = 1.0 - one_minus_e
    var_v = (D / tv) * one_minus_e * (1.0 + E)
    cov = D * one_minus_e**2
    series = u**3 / 3 - u**4 / 4 + 7 * u**5 / 60 - u**6 / 24
    direct = u - 2.0 * one_minus_e - 0.5 * np.expm1(-2.0 * u)
    f = np.where(u < 0.05, series, direct)
    var_x = 2.0 * D * tv * f
    sd_v = np.sqrt(var_v)
    c = np.where(sd_v > 0, cov / np.where(sd_v > 0, sd_v, 1.0), 0.0)
    out[:, 0] = E
    out[:, 1] = one_minus_e * tv
    out[:, 2] = sd_v
    out[:, 3] = c
    out[:, 4] = np.sqrt(np.maximum(var_x - c**2, 0.0))
    return out


@ti.data_oriented
class SBM:
    """R replicas of M walkers; x, v: (R, M) vec3 fields [length], [length/time]."""

    def __init__(self, replicas: int, n_walkers: int, integrator: str = "exact"):
        self.info = backend.ensure()
        self.R, self.M = int(replicas), int(n_walkers)
        self.euler = integrator == "euler"
        if integrator not in ("exact", "euler"):
            raise ValueError(f"sbm.integrator: unknown {integrator!r}; use exact or euler")
        fp = self.info.fp
        vec = ti.types.vector(3, fp)
        self.x = ti.field(vec, shape=(self.R, self.M))
        self.v = ti.field(vec, shape=(self.R, self.M))
        self.step = 0  # steps done (the RNG's step counter)

    @ti.kernel
    def _start(self, seed_lo: ti.u32, seed_hi: ti.u32, offset: ti.i32, v_sd: float):
        for r, i in ti.ndrange(self.R, self.M):
            rr = ti.u32(r + offset)
            g0, g1 = rng.normal2(seed_lo, seed_hi, ti.u32(i), ti.u32(0xFFFFFFFF), rr, ti.u32(STREAM_SBM))
            g2, _g3 = rng.normal2(seed_lo, seed_hi, ti.u32(i), ti.u32(0xFFFFFFFE), rr, ti.u32(STREAM_SBM))
            self.v[r, i] = ti.Vector([g0, g1, g2]) * v_sd
            self.x[r, i] = ti.Vector([0.0, 0.0, 0.0])

    @ti.kernel
    def _steps(self, coef: ti.types.ndarray(), n: ti.i32, k0: ti.i64, seed_lo: ti.u32, seed_hi: ti.u32,
               offset: ti.i32):
        for r, i in ti.ndrange(self.R, self.M):
            x = self.x[r, i]
            v = self.v[r, i]
            rr = ti.u32(r + offset)
            for s in range(n):
                k = k0 + s
                ks = ti.cast(k & ti.i64(0x7FFFFFFF), ti.u32)
                a, drift, sd_v = coef[s, 0], coef[s, 1], coef[s, 2]
                z0, z1, z2, z3 = rng.normal4(seed_lo, seed_hi, ti.u32(i), ks, rr, ti.u32(STREAM_SBM))
                if ti.static(self.euler):
                    x += v * drift
                    v = v * a + ti.Vector([z0, z1, z2]) * sd_v
                else:
                    c, sd_x = coef[s, 3], coef[s, 4]
                    z4, z5, _z6, _z7 = rng.normal4(seed_lo, seed_hi, ti.u32(i), ks | ti.u32(0x80000000), rr,
                                                   ti.u32(STREAM_SBM))
                    zv = ti.Vector([z0, z1, z2])
                    zx = ti.Vector([z3, z4, z5])
                    x += v * drift + zv * c + zx * sd_x
                    v = v * a + zv * sd_v
            self.x[r, i] = x
            self.v[r, i] = v

    def start(self, law: SbmLaw, seed: int, replica_offset: int = 0) -> None:
        self.seed = rng.split_seed(seed)
        self.offset = int(replica_offset)
        self._start(*self.seed, self.offset, math.sqrt(law.D0 / law.tau_v0))
        self.step = 0

    def run(self, coef: np.ndarray) -> None:
        """Apply the steps of ``coef`` ((K, 6) from :func:`step_constants`)."""
        fp = np.float64 if self.info.precision == "f64" else np.float32  # an f32 run holds no f64
        # launches of at most loop_limit / 2 steps where the driver caps the loop iterations
        # of an invocation (lavapipe); same bits: each step is keyed by its own number
        most = len(coef) if self.info.loop_limit is None else max(1, self.info.loop_limit // 2)
        for k in range(0, len(coef), max(most, 1)):
            part = coef[k:k + most]
            self._steps(np.ascontiguousarray(part, dtype=fp), len(part), self.step, *self.seed, self.offset)
            self.step += len(part)

    def positions(self) -> np.ndarray:
        return self.x.to_numpy().astype(np.float64)

    def velocities(self) -> np.ndarray:
        return self.v.to_numpy().astype(np.float64)
