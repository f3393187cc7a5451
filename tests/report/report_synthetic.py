"""Small synthetic datasets in the gg_taichi schema, built from the paper's formulas.

They let the report's checks be tested without running the engine: the correct
version of each follows the theory (with a little replica noise), and the tests
break one physical law at a time.
"""

import numpy as np
import xarray as xr

from gg_taichi import specs, theory

HAFF_SCENE = """
name: synthetic-haff
system: {{n_particles: {N}, box_length: {L}}}
restitution: {{law: constant, value: {eps}}}
sampling: {{t_end: {t_end}, log_samples: 60, uniform_dt: 10.0, uniform_t_max: {t_uni}}}
output: {{trajectories: false}}
replicas: {R}
seed: 1
backend: {{arch: cpu}}
"""

VISCO_SCENE = """
name: synthetic-visco
system: {n_particles: 1000, box_length: 40.0}
restitution: {law: viscoelastic, c1: 0.158, c2: 0.015}
sampling: {t_end: 1.0e5, log_samples: 60, uniform_dt: 1.0, uniform_t_max: 1.0e4}
output: {trajectories: false}
replicas: 4
seed: 1
backend: {arch: cpu}
"""

SBM_SCENE = """
name: synthetic-sbm
model: sbm
sbm:
  n_particles: 1000
  law: from_edmd
  tau_v: paper  # the synthetic gas (haff_dataset) is built with the paper's tau_v(0)
  dt: 0.05
  edmd:
    system: {{n_particles: {N}, box_length: {L}}}
    restitution: {{law: constant, value: {eps}}}
sampling: {{t_end: {t_end}, log_samples: 60, uniform_dt: 10.0, uniform_t_max: {t_uni}}}
replicas: {R}
seed: 1
backend: {{arch: cpu}}
"""

ATTRS = dict(gg_taichi_version="0.1.0", git_commit="synthetic", taichi_version="1.7.4", arch="cpu",
             precision="f64", seed=1, wall_time_s=1.0, collisions_per_s=1.0, complete="true",
             incomplete_reason="")


def _noise(rng, shape, rel):
    """Independent relative noise per replica (and sample)."""
    return 1.0 + rel * rng.standard_normal(shape)


def log_grid(t_end, n=60, t_first=0.1):
    return np.concatenate([[0.0], np.geomspace(t_first, t_end, n)])


def haff_dataset(*, N=300, L=26.7, eps=0.8, R=4, t_end=3.0e4, T_exponent=-2.0, tau0_factor=1.0, noise=1e-4,
                 tamsd=True, seed=0):
    """Constant eps: T from Haff's law (or with another exponent / a wrong tau0), <R^2> from Eq. 6,
    the TAMSD from Eqs. S1-S3 on a small (length, lag) grid; kinetic-theory parameters of the scene."""
    rng = np.random.default_rng(seed)
    spec_yaml = HAFF_SCENE.format(N=N, L=L, eps=eps, R=R, t_end=t_end, t_uni=t_end)
    spec = specs.parse_spec(spec_yaml)
    kp = theory.kinetic_parameters(N, L, 1.0, 1.0, 1.0, eps)
    t = log_grid(t_end)
    tau0 = kp.tau0 * tau0_factor
    T = (1 + t / tau0) ** T_exponent * _noise(rng, (R, t.size), noise)
    T[:, 0] = 1.0
    R2 = theory.msd(t, kp.tau0, kp.tau_v0, kp.D0) * _noise(rng, (R, t.size), 10 * noise)
    K = N / 2 * kp.tau0 / kp.tau_c0 * np.log1p(t / kp.tau0)  # collisions: rate N/(2 tau_c) sqrt(T/T0)
    data = {"temperature": (("replica", "time"), T), "msd": (("replica", "time"), R2),
            "n_collisions": (("replica", "time"), np.tile(K.astype(np.int64), (R, 1)))}
    coords = {"replica": np.arange(R), "time": t}
    if tamsd:
        lengths, lags, per = tamsd_grid(t_end, lambda lag, tl: theory.tamsd(lag, tl, kp.tau0, kp.tau_v0, kp.D0),
                                        R, rng)
        data.update(tamsd_from_replicas(per))
        coords.update(length=lengths, lag=lags)
    return xr.Dataset(data, coords=coords, attrs=dict(ATTRS, spec=spec.to_yaml())), kp


def tamsd_grid(t_end, law, R, rng):
    """(lengths, lags, per-replica TAMSD (R, length, lag)) of ``law(lags, length)`` with 1 % replica noise, on 6
    lengths and 18 lags up to t_end (NaN where lag > length)."""
    lengths = np.geomspace(100.0, t_end, 6)
    lags = np.unique(np.round(np.geomspace(10.0, t_end, 18), -1))
    base = np.full((lengths.size, lags.size), np.nan)
    for i, tl in enumerate(lengths):
        ok = lags <= tl
        base[i, ok] = law(lags[ok], tl)
    return lengths, lags, base[None] * _noise(rng, (R, 1, 1), 0.01)


def tamsd_from_replicas(per):
    mean = per.mean(0)
    sem = per.std(0, ddof=1) / np.sqrt(per.shape[0])
    return {"tamsd_replica": (("replica", "length", "lag"), per), "tamsd": (("length", "lag"), mean),
            "tamsd_sem": (("length", "lag"), sem),
            "tamsd_eb": (("length", "lag"), np.full(mean.shape, 0.3))}


def visco_dataset(*, lag_exponent=None, R=4, seed=0):
    """Viscoelastic scene: T ~ (1+t/tau0)^(-5/3), <R^2> and the TAMSD from Eqs. S10-S11 at the scene's
    kinetic theory, or (``lag_exponent``) a TAMSD ~ Delta^e / t instead."""
    rng = np.random.default_rng(seed)
    spec = specs.parse_spec(VISCO_SCENE)
    tau_c = theory.collision_time(1000, 40.0, 1.0, 1.0, 1.0)
    tau0 = theory.viscoelastic_tau0(1000, 40.0, 1.0, 1.0, 1.0, 0.158)
    tv = 1.5 * tau_c
    t = log_grid(1.0e5)
    T = theory.viscoelastic_temperature(t, 1.0, tau0) * _noise(rng, (R, t.size), 1e-4)
    R2 = theory.viscoelastic_msd(t, tau0, tv, tv) * _noise(rng, (R, t.size), 1e-3)
    lengths = np.geomspace(100.0, 1.0e4, 9)
    lags = np.unique(np.round(np.geomspace(1.0, 1.0e4, 40)))
    base = np.full((lengths.size, lags.size), np.nan)
    for i, tl in enumerate(lengths):
        ok = lags <= tl
        if lag_exponent is None:
            base[i, ok] = theory.viscoelastic_tamsd(lags[ok], tl, tau0, tv, tv)
        else:
            base[i, ok] = lags[ok] ** lag_exponent / tl
    per = base[None] * _noise(rng, (R, 1, 1), 0.005)
    data = {"temperature": (("replica", "time"), T), "msd": (("replica", "time"), R2)}
    data.update(tamsd_from_replicas(per))
    coords = {"replica": np.arange(R), "time": t, "length": lengths, "lag": lags}
    return xr.Dataset(data, coords=coords, attrs=dict(ATTRS, spec=spec.to_yaml()))


def sbm_dataset(*, N=300, L=26.7, eps=0.8, R=4, t_end=3.0e4, seed=1):
    """The SBM (Eq. 8) of the haff_dataset scene: its exact MSD and TAMSD with the law from_edmd gives."""
    from gg_taichi import sbm as sbm_mod

    rng = np.random.default_rng(seed)
    spec = specs.parse_spec(SBM_SCENE.format(N=N, L=L, eps=eps, R=R, t_end=t_end, t_uni=t_end))
    law = sbm_mod.law_from_spec(spec.sbm)
    t = log_grid(t_end)
    R2 = theory.sbm_msd(t, law.tau0, law.tau_v0, law.D0) * _noise(rng, (R, t.size), 1e-3)
    v2 = theory.sbm_velocity_variance(t, law.tau0, law.tau_v0, law.D0) * _noise(rng, (R, t.size), 1e-3)
    lengths, lags, per = tamsd_grid(t_end, lambda lag, tl: theory.sbm_tamsd(lag, tl, law.tau0, law.tau_v0, law.D0),
                                    R, rng)
    data = {"temperature": (("replica", "time"), v2), "msd": (("replica", "time"), R2)}
    data.update(tamsd_from_replicas(per))
    coords = {"replica": np.arange(R), "time": t, "length": lengths, "lag": lags}
    return xr.Dataset(data, coords=coords, attrs=dict(ATTRS, spec=spec.to_yaml()))


ELASTIC_SCENE = """
name: synthetic-elastic
system: {{n_particles: {N}, box_length: {L}}}
restitution: {{law: constant, value: 1.0}}
initial: {{temperature: 1.0, placement: {placement}}}
sampling: {{t_end: 100.0, log_samples: 30}}
output: {{trajectories: false}}
replicas: {R}
seed: 1
backend: {{arch: cpu, precision: {precision}}}
"""


def elastic_dataset(*, phi=0.3, N=500, R=4, Z_factor=1.0, min_gap=1e-14, momentum_rel=1e-16, T_drift=0.0,
                    precision="f64", complete=True, reason="", seed=0):
    """eps = 1 with the invariants of output.invariants: gap, momentum (a drift reaching ``momentum_rel`` of the
    thermal speed at the end), compressibility (Carnahan-Starling with 0.3 % replica scatter, times ``Z_factor``),
    and a constant T (plus ``T_drift`` relative at the end)."""
    from gg_taichi.theory.kinetic import carnahan_starling_z

    rng = np.random.default_rng(seed)
    L = float((N * np.pi * 8 / 6 / phi) ** (1 / 3))  # phi = N pi (2a)^3 / (6 L^3), a = 1
    placement = "lattice" if phi >= 0.25 else "random"
    spec = specs.parse_spec(ELASTIC_SCENE.format(N=N, L=L, R=R, placement=placement, precision=precision))
    t = log_grid(100.0, 30, 0.01)
    T = np.ones((R, t.size)) * (1 + T_drift * t / t[-1])
    K = (np.outer(np.ones(R), t) * N * 3).astype(np.int64)
    Z = carnahan_starling_z(phi) * Z_factor * _noise(rng, (R, t.size), 0.003)
    Z[:, 0] = np.nan
    data = {"temperature": (("replica", "time"), T),
            "msd": (("replica", "time"), np.outer(np.ones(R), 3 * t ** 2 / (1 + t))),
            "n_collisions": (("replica", "time"), K),
            "min_gap": (("replica", "time"), np.full((R, t.size), min_gap)),
            # a drift growing from P = 0: |P|/N = momentum_rel sqrt(T/m) t / t_end
            "momentum": (("replica", "time"), momentum_rel * np.sqrt(T) * t / t[-1]),
            "compressibility": (("replica", "time"), Z)}
    attrs = dict(ATTRS, spec=spec.to_yaml(), precision=precision, complete="true" if complete else "false",
                 incomplete_reason=reason)
    ds = xr.Dataset(data, coords={"replica": np.arange(R), "time": t}, attrs=attrs)
    if not complete:  # samples after the stop stay NaN (the writer's fill value)
        for v in ("temperature", "msd", "min_gap", "momentum", "compressibility"):
            ds[v][:, -5:] = np.nan
    return ds


def clustered_dataset(*, t_break=300.0, N=200, R=2, seed=0):
    """A Haff-cooling gas whose particles gather in one cluster from ``t_break`` on (S(k_min) >> 1)."""
    rng = np.random.default_rng(seed)
    ds, kp = haff_dataset(N=N, L=23.7, R=R, tamsd=True, seed=seed)
    t = ds.time.values
    L = 23.7
    pos = rng.uniform(0, L, (R, t.size, N, 3))
    cluster = L / 2 + rng.normal(0, 0.5, (R, t.size, N, 3))
    pos[:, t >= t_break] = cluster[:, t >= t_break]
    v0 = rng.standard_normal((R, 1, N, 3))
    vel = v0 * np.sqrt(ds.temperature.values)[:, :, None, None] * (1 + t / kp.tau0)[None, :, None, None] ** -1
    spec = specs.parse_spec(ds.attrs["spec"]).to_dict()
    spec["system"]["box_length"] = L
    spec["output"]["trajectories"] = True
    ds = ds.assign(position=(("replica", "time", "particle", "spatial"), pos),
                   velocity=(("replica", "time", "particle", "spatial"), vel))
    ds.attrs["spec"] = specs.parse_spec(spec).to_yaml()
    return ds


def study_dataset(*, default="attr"):
    """A generic study: err_q and floor_q of two methods over a step, cost wall_s, default marked."""
    steps = np.array([0.01, 0.02, 0.04, 0.08])
    methods = ["a", "b"]
    err = np.array([np.full(steps.size, 0.002), 0.002 + steps])  # method a at the floor, b biased ~ step
    ds = xr.Dataset({"err_tau0": (("method", "step"), err),
                     "floor_tau0": (("method", "step"), np.full(err.shape, 0.002)),
                     "wall_s": (("method", "step"), np.array([1 / steps, 0.5 / steps]))},
                    coords={"method": methods, "step": steps},
                    attrs={"study": "synthetic-study", "title": "a synthetic study"})
    if default == "attr":
        ds.attrs["default"] = "method=b, step=0.02"
    elif default == "variable":
        ds["default"] = (("method", "step"), np.array([[0, 0, 0, 0], [0, 1, 0, 0]]))
    return ds


BENCH = {"host": "test", "machine": "x86_64", "cpus": 2, "python": "3.11", "date": "2026-01-01",
         "compile_cold_s": 3.0, "compile_warm_s": 0.6, "repeats": 5,
         "results": [dict(case=f"elastic-{n:g}", n_particles=n, restitution=1.0, replicas=1, threads=1,
                          collisions_per_s=c, collisions_per_s_min=0.9 * c, collisions_per_s_max=1.1 * c,
                          ns_per_collision=1e9 / c, compile_s=1.0)
                     for n, c in ((1000, 5e5), (100000, 3e5), (1000000, 1e5))]
         + [dict(case="ensemble64-2threads", n_particles=1000, restitution=1.0, replicas=64, threads=2,
                 collisions_per_s=1.2e6, collisions_per_s_min=1.1e6, collisions_per_s_max=1.3e6,
                 ns_per_collision=800.0, compile_s=2.0)],
         "sbm": [dict(case="sbm-exact-1e6", walkers=1000000, integrator="exact", threads=2, compile_s=0.8,
                      particle_steps_per_s=3e7, particle_steps_per_s_min=2.9e7, particle_steps_per_s_max=3.1e7)]}
