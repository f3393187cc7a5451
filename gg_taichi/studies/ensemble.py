"""``edmd-ensemble-error``: wall time against the error of tau0 and of the TAMSD exponent.

The scene (the paper's: constant eps = 0.8, phi = 0.0654, T0 = 1) runs for every
combination of ``n_particles`` x ``replicas``; the box is scaled, L = L_scene (N /
N_scene)^(1/3), so the volume fraction and every kinetic time stay the same, and point p
has the seed ``scene.seed + p`` (independent ensembles).  At each point:

* Haff's tau0: OLS of T^(-1/2) against t over [2 tau_c(0), 3 tau0] on the log grid
  (:func:`gg_taichi.analysis.fit_haff`), with its delete-one jackknife SE over replicas;
* the Delta-exponent of the TAMSD: OLS slope of ln <delta^2(Delta; t)> against ln Delta
  over ``n_lags`` log-spaced lags in [10 tau0, t/10] (t = the uniform grid's length), with
  its jackknife SE over replicas.

Errors: |estimate - reference| with the reference of point p the pooled estimate of all
*other* points (weights N R, the expected inverse variance), so it is independent of p
(relative for tau0, absolute for the exponent); floor_* is the point's own jackknife SE (on
the same scale).  err_tau0_theory is |tau0 / tau0_kinetic - 1| against kinetic theory
(Enskog chi, Sonine a2), which has a known offset (the gas cools ~1.7 % slower at phi =
0.065) and so levels off there.  Expected: SE ~ 1 / sqrt(N R) at a cost ~ N R.
"""

from __future__ import annotations

import itertools
import time
from typing import Literal, Optional

import numpy as np
from pydantic import Field, conint, conlist

from .. import specs
from ..harness import tasks
from .common import StudyError, StudySpec, canonical, scene_with, write_dataset

NAME = "edmd-ensemble-error"


class Spec(StudySpec):
    study: Literal["edmd-ensemble-error"]
    n_particles: Optional[conlist(conint(ge=2), min_length=1)] = Field(
        None, description="N values; every N x replicas combination is a point")
    replicas: Optional[conlist(conint(ge=2), min_length=1)] = Field(
        None, description="R values (>= 2: the jackknife needs two replicas)")
    points: Optional[conlist(conlist(conint(ge=2), min_length=2, max_length=2), min_length=2)] = Field(
        None, description="explicit [N, R] points instead of n_particles x replicas")
    haff_t_min_tau_c: float = Field(2.0, gt=0, description="Haff fit from this many tau_c(0)")
    haff_t_max_tau0: float = Field(3.0, gt=0, description="Haff fit up to this many tau0")
    lag_min_tau0: float = Field(10.0, gt=0, description="TAMSD exponent from Delta = this many tau0")
    lag_max_fraction: float = Field(0.1, gt=0, le=1, description="... up to Delta = this fraction of t")
    n_lags: conint(ge=3) = Field(12, description="log-spaced lags in the exponent window")


def _check_scene(scene: specs.Spec, source: str):
    from ..theory import kinetic_parameters

    if scene.model != "edmd":
        raise StudyError(f"{source}: scene: the {NAME} study needs an EDMD scene (model: edmd)")
    r = scene.restitution
    if r.law != "constant" or not r.value < 1.0:
        raise StudyError(f"{source}: scene.restitution: the {NAME} study fits Haff's law, so it needs "
                         "law: constant with value < 1 (e.g. 0.8)")
    if scene.sampling.uniform_dt is None:
        raise StudyError(f"{source}: scene.sampling.uniform_dt: required for the TAMSD exponent; "
                         "set it (e.g. set: {sampling.uniform_dt: 10.0})")
    s = scene.system
    return kinetic_parameters(s.n_particles, s.box_length, s.radius, s.mass, scene.initial.temperature, r.value)


def exponent_lags(run: specs.Spec, tau0: float, study: "Spec", source: str):
    """(lags, length): the exponent window [lag_min_tau0 tau0, lag_max_fraction t] on the grid."""
    t_uni = specs.uniform_times(run)
    dt = float(run.sampling.uniform_dt)
    length = float(t_uni[-1] - t_uni[0])
    lo, hi = study.lag_min_tau0 * tau0, study.lag_max_fraction * length
    if not hi > lo:
        raise StudyError(
            f"{source}: the TAMSD window [{study.lag_min_tau0:g} tau0, {study.lag_max_fraction:g} t] = "
            f"[{lo:.4g}, {hi:.4g}] is empty; raise scene sampling.uniform_t_max above "
            f"{lo / study.lag_max_fraction:.4g} (t_end too)")
    steps = np.unique(np.rint(np.geomspace(lo, hi, study.n_lags) / dt).astype(np.int64))
    steps = steps[steps >= 1]
    if steps.size < 3:
        raise StudyError(f"{source}: the TAMSD window [{lo:.4g}, {hi:.4g}] holds fewer than 3 lags on "
                         f"the uniform grid (dt = {dt:g}); lower sampling.uniform_dt")
    return steps * dt, length


def _slope(lags):
    lnx = np.log(lags)
    design = np.column_stack([np.ones_like(lnx), lnx])

    def estimator(curve):
        coef, *_ = np.linalg.lstsq(design, np.log(curve), rcond=None)
        return coef[1:2]
    return estimator


def measure_point(run: specs.Spec, study: "Spec", source: str) -> dict:
    """Run one ensemble and return its estimates and costs."""
    from ..analysis import fit_haff, jackknife, tamsd
    from ..theory import kinetic_parameters

    s = run.system
    kp = kinetic_parameters(s.n_particles, s.box_length, s.radius, s.mass, run.initial.temperature,
                            run.restitution.value)
    lags, length = exponent_lags(run, kp.tau0, study, source)
    res = tasks.run_task(run.to_yaml(), 0, run.replicas, keep_uniform=True)
    if res.incomplete:
        raise StudyError(f"{source}: point {run.name} stopped early ({res.incomplete}); shorten the scene")
    a0 = time.perf_counter()
    t = specs.log_times(run)
    fit = fit_haff(t, res.temperature, t_min=study.haff_t_min_tau_c * kp.tau_c0,
                   t_max=study.haff_t_max_tau0 * kp.tau0)
    haff_s = time.perf_counter() - a0
    a1 = time.perf_counter()
    tm = tamsd(res.uniform_position, float(run.sampling.uniform_dt), lags=lags, lengths=[length])
    rows = tm.per_replica[:, 0, :]
    theta, cov = jackknife(rows, _slope(tm.lags))
    tamsd_s = time.perf_counter() - a1
    return dict(tau0=float(fit["tau0"]), tau0_se=float(fit.error("tau0")), tau0_theory=kp.tau0,
                tamsd_exponent=float(theta[0]), tamsd_exponent_se=float(np.sqrt(cov[0, 0])),
                simulation_s=res.wall_s, event_loop_s=res.extra.get("event_loop_s", np.nan),
                haff_s=haff_s, tamsd_s=tamsd_s, wall_s=res.wall_s + haff_s + tamsd_s,
                collisions=float(res.n_collisions[:, -1].sum()),
                lag_min=float(tm.lags[0]), lag_max=float(tm.lags[-1]), n_lags=float(tm.lags.size),
                length=float(tm.lengths[0]))


def floor_scaling(floor, ensemble_size, replicas):
    """(k, SE of k, c): the weighted OLS slope k of ln floor against ln(N R), and c = floor sqrt(N R).

    Weights 2 (R - 1): the inverse variance of ln(jackknife SE) over R replicas.  The
    amplitude c is floor x sqrt(N R) averaged (in logs) with the same weights.
    """
    x, y = np.log(np.asarray(ensemble_size, float)), np.log(np.asarray(floor, float))
    w = 2.0 * (np.asarray(replicas, float) - 1.0)
    ok = np.isfinite(y) & (w > 0)
    x, y, w = x[ok], y[ok], w[ok]
    xm = (w * x).sum() / w.sum()
    sxx = (w * (x - xm) ** 2).sum()
    k = (w * (x - xm) * (y - (w * y).sum() / w.sum())).sum() / sxx
    return float(k), float(1 / np.sqrt(sxx)), float(np.exp(np.average(y + 0.5 * x, weights=w)))


def leave_one_out(values, weights):
    """For each i, the weighted mean of the others."""
    v, w = np.asarray(values, float), np.asarray(weights, float)
    total, wsum = (w * v).sum(), w.sum()
    return (total - w * v) / (wsum - w)


def run(study: "Spec", scene: specs.Spec, out, log=print, source: str = "<study>"):
    kp0 = _check_scene(scene, source)
    n0, L0 = scene.system.n_particles, scene.system.box_length
    if (study.points is None) == (study.n_particles is None or study.replicas is None) or (
            study.points is not None and (study.n_particles or study.replicas)):
        raise StudyError(f"{source}: give either n_particles and replicas (every combination is a point) "
                         "or points: [[N, R], ...]", path="points", source=source)
    points = ([tuple(p) for p in study.points] if study.points is not None
              else list(itertools.product(study.n_particles, study.replicas)))
    if len(points) < 2:
        raise StudyError(f"{source}: n_particles x replicas: give at least two points (the reference of "
                         "each point is the pooled estimate of the others)")
    runs = []
    for p, (n, r) in enumerate(points):
        L = L0 * (n / n0) ** (1.0 / 3.0)
        runs.append(scene_with(scene.to_dict(), {
            "name": f"{scene.name}--N={n}--R={r}", "system.n_particles": n, "system.box_length": L,
            "replicas": r, "seed": scene.seed + p}, source, where=f"point N={n} x {r} replicas"))
    for run_spec in runs:  # every window exists before anything runs
        exponent_lags(run_spec, kp0.tau0, study, source)
    rows = []
    for (n, r), run_spec in zip(points, runs):
        m = measure_point(run_spec, study, source)
        rows.append(m)
        log(f"N={n:<6} R={r:<3} {m['wall_s']:7.2f} s  tau0 {m['tau0']:.3f} +- {m['tau0_se']:.3f}  "
            f"exponent {m['tamsd_exponent']:.4f} +- {m['tamsd_exponent_se']:.4f}")
    col = {k: np.array([row[k] for row in rows]) for k in rows[0]}
    w = np.array([n * r for n, r in points], float)
    ref_tau0 = leave_one_out(col["tau0"], w)
    ref_exp = leave_one_out(col["tamsd_exponent"], w)
    labels = [f"N={n} x {r} replicas" for n, r in points]
    default = f"N={n0} x {scene.replicas} replicas"
    data = {
        "wall_s": (col["wall_s"], "s", "cost: simulation (sampling loop, compile excluded) + Haff fit + TAMSD"),
        "simulation_s": (col["simulation_s"], "s", "simulation: sampling loop of the run"),
        "event_loop_s": (col["event_loop_s"], "s", "event-loop kernels"),
        "tamsd_s": (col["tamsd_s"], "s", "TAMSD analysis"),
        "haff_s": (col["haff_s"], "s", "Haff fit with jackknife"),
        "collisions": (col["collisions"], "1", "collisions, all replicas"),
        "err_tau0": (np.abs(col["tau0"] / ref_tau0 - 1), "1",
                     "|tau0 / tau0_reference - 1|, reference: pooled tau0 of the other points"),
        "floor_tau0": (col["tau0_se"] / col["tau0"], "1", "jackknife SE of tau0 over replicas, relative"),
        "err_tau0_theory": (np.abs(col["tau0"] / col["tau0_theory"] - 1), "1",
                            "|tau0 / tau0_kinetic_theory - 1| (known offset ~1.7 % at phi = 0.065)"),
        "err_tamsd_exponent": (np.abs(col["tamsd_exponent"] - ref_exp), "1",
                               "|exponent - exponent_reference|, reference: pooled exponent of the other points"),
        "floor_tamsd_exponent": (col["tamsd_exponent_se"], "1", "jackknife SE of the TAMSD exponent over replicas"),
        "tau0": (col["tau0"], "time", "Haff time tau0 (fit)"),
        "tau0_se": (col["tau0_se"], "time", "jackknife SE of tau0"),
        "tau0_reference": (ref_tau0, "time", "pooled tau0 of the other points (weights N R)"),
        "tau0_theory": (col["tau0_theory"], "time", "kinetic-theory tau0 (Enskog chi, Sonine a2)"),
        "tamsd_exponent": (col["tamsd_exponent"], "1", "slope of ln <delta^2> vs ln Delta over [10 tau0, t/10]"),
        "tamsd_exponent_se": (col["tamsd_exponent_se"], "1", "jackknife SE of the exponent"),
        "tamsd_exponent_reference": (ref_exp, "1", "pooled exponent of the other points (weights N R)"),
    }
    coords = {
        "n_particles": ([n for n, _ in points], "1", "spheres N"),
        "replicas": ([r for _, r in points], "1", "replicas R"),
        "ensemble_size": ([n * r for n, r in points], "1", "N x R"),
        "box_length": ([rs.system.box_length for rs in runs], "length", "box side L (phi fixed)"),
        "seed": ([rs.seed for rs in runs], "1", "seed of the point"),
    }
    spec_yaml, spec_hash = canonical(study, scene)
    w0, w1 = rows[0]["lag_min"], rows[0]["lag_max"]
    size, reps = [n * r for n, r in points], [r for _, r in points]
    summary = []
    for q, what in (("tau0", "relative"), ("tamsd_exponent", "absolute")):
        floor = data[f"floor_{q}"][0]
        if len(set(size)) >= 2:
            k, sk, c = floor_scaling(floor, size, reps)
            summary.append(f"floor_{q}: d ln floor / d ln(N R) = {k:.2f} +- {sk:.2f} (1/sqrt(N R): -0.5), "
                           f"floor ~ {c:.3g} / sqrt(N R) ({what})")
    summary = "; ".join(summary)
    log(summary)
    return write_dataset(
        out, study=NAME, spec_yaml=spec_yaml, spec_hash=spec_hash,
        title=f"EDMD ensemble size: wall time against the error of tau0 and the TAMSD exponent ({study.title_name})",
        comment=(
            f"Scene {scene.name} (eps = {scene.restitution.value:g}, phi = {kp0.phi:.4f}, T0 = "
            f"{scene.initial.temperature:g}) for N x R points at fixed phi (L scaled as N^(1/3)), seeds "
            f"scene.seed + point. tau0: OLS of T^-1/2 vs t over [{study.haff_t_min_tau_c:g} tau_c(0), "
            f"{study.haff_t_max_tau0:g} tau0]; TAMSD exponent: OLS slope of ln<delta^2> vs ln Delta over "
            f"{int(rows[0]['n_lags'])} lags in [{w0:.4g}, {w1:.4g}] ([{study.lag_min_tau0:g} tau0, "
            f"{study.lag_max_fraction:g} t], t = {rows[0]['length']:.4g}). err_* = |estimate - reference| "
            "(relative for tau0), reference = the pooled estimate of the other points (weights N R); "
            "floor_* = the point's jackknife SE over replicas (same scale); err_tau0_theory against kinetic "
            "theory, which the EDMD gas misses by ~1.7 % at this density. Expect floor ~ 1/sqrt(N R). "
            "wall_s = sampling loop (compile excluded) + analysis."),
        default=default, labels=labels, coords=coords, data=data,
        attrs={"tau0_theory": kp0.tau0, "tau_c0": kp0.tau_c0, "summary": summary})
