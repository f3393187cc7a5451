"""``tamsd-grid``: the uniform-grid spacing of the time-averaged MSD against its error.

One set of uniform-grid positions -- a run of the ``scene`` (held in memory) or the
``uniform_position`` of an existing ``gg-taichi run`` dataset -- is analysed with
:func:`gg_taichi.analysis.tamsd` on every ``factors``-th sample, i.e. at spacing
dt x {1, 2, 4, ...}, for the same ``lags`` and the same trajectory length t (the grid's
length, cut to a multiple of the coarsest spacing).  Cost: the analysis wall time
(median of ``repeats`` calls) and its peak memory (tracemalloc, one extra call).

Error at each lag: |<delta^2(Delta)>_f / <delta^2(Delta)>_1 - 1| against the finest grid
(the first factor; NaN there); floor = the statistical uncertainty of <delta^2(Delta)> on
that grid, SEM over replicas (over particles with one replica), relative.  The error is a
discretisation bias of the trapezoidal time average (the statistical noise is shared, the
same trajectories enter every grid), so err < floor means the coarse grid costs nothing
that the ensemble can resolve.
"""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path
from typing import ClassVar, Literal, Optional

import numpy as np
from pydantic import Field, PositiveFloat, conint, conlist

from .. import specs
from ..harness import tasks
from .common import StudyError, StudySpec, canonical, write_dataset

NAME = "tamsd-grid"


class Spec(StudySpec):
    study: Literal["tamsd-grid"]
    needs_scene: ClassVar[bool] = False  # a dataset can stand in for the scene
    dataset: Optional[str] = Field(None, description="gg-taichi run dataset with uniform_position "
                                                     "(instead of running the scene)")
    factors: conlist(conint(ge=1), min_length=2) = [1, 2, 4, 8, 16, 32]
    lags: conlist(PositiveFloat, min_length=1) = Field(description="lags Delta (time) of the errors")
    repeats: conint(ge=1) = Field(3, description="timed analysis calls per spacing (median)")


def _source(study: "Spec", scene: Optional[specs.Spec], source: str):
    """(n_samples, dt, dataset path or None) of the uniform grid, before anything is read or run."""
    if (study.dataset is None) == (scene is None):
        raise StudyError(f"{source}: give exactly one of scene (run it) or dataset (a gg-taichi run "
                         "dataset with uniform_position)", path="scene", source=source)
    if scene is not None:
        if scene.sampling.uniform_dt is None:
            raise StudyError(f"{source}: scene.sampling.uniform_dt: required (the uniform grid to "
                             "coarsen); set it, e.g. set: {sampling.uniform_dt: 1.0}")
        return specs.uniform_times(scene).size, float(scene.sampling.uniform_dt), None
    import netCDF4

    path = Path(study.dataset)
    if not path.is_absolute():
        path = Path(source).parent / path
    try:
        nc = netCDF4.Dataset(path)
    except OSError as exc:
        raise StudyError(f"{source}: dataset: cannot open {path} ({exc}); give a gg-taichi run dataset",
                         path="dataset", source=source) from None
    with nc:
        if "uniform_position" not in nc.variables or "t_uniform" not in nc.variables:
            raise StudyError(f"{source}: dataset: {path} has no uniform_position; run a spec with "
                             "sampling.uniform_dt and output.trajectories: uniform", path="dataset", source=source)
        t = np.asarray(nc.variables["t_uniform"][:], float)
    if t.size < 2:
        raise StudyError(f"{source}: dataset: {path} has fewer than 2 uniform samples", path="dataset")
    return t.size, float(t[1] - t[0]), path


def _positions(scene: Optional[specs.Spec], path: Optional[Path], source: str):
    """(uniform positions (R, n, N, 3), scene spec or None, simulation wall time or nan)."""
    if path is None:
        res = tasks.run_task(scene.to_yaml(), 0, scene.replicas, keep_uniform=True)
        if res.incomplete:
            raise StudyError(f"{source}: the scene stopped early ({res.incomplete}); shorten it")
        return res.uniform_position, scene, res.wall_s
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        x = np.asarray(nc.variables["uniform_position"][:], dtype=np.float64)
        run_spec = specs.parse_spec(nc.getncattr("spec")) if "spec" in nc.ncattrs() else None
    if not np.all(np.isfinite(x)):
        raise StudyError(f"{source}: dataset: {path} has missing uniform positions (incomplete run)")
    return x, run_spec, np.nan


def _analyse(x, dt, lags, length, repeats):
    from ..analysis import tamsd

    walls = []
    for _ in range(repeats):
        w0 = time.perf_counter()
        res = tamsd(x, dt, lags=lags, lengths=[length])
        walls.append(time.perf_counter() - w0)
    tracemalloc.start()
    try:
        tamsd(x, dt, lags=lags, lengths=[length])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return res, float(np.median(walls)), float(peak)


def _lag_name(lag: float) -> str:
    return f"lag{lag:g}".replace(".", "p").replace("+", "")


def run(study: "Spec", scene: Optional[specs.Spec], out, log=print, source: str = "<study>"):
    factors = list(study.factors)
    if sorted(set(factors)) != factors:
        raise StudyError(f"{source}: factors: give distinct factors in increasing order (the first, "
                         "finest, is the reference), e.g. [1, 2, 4, 8]", path="factors", source=source)
    n, dt, path = _source(study, scene, source)
    coarse = factors[-1]
    k_len = ((n - 1) // coarse) * coarse           # length in steps of dt, on every grid
    length = k_len * dt
    lags = np.asarray(study.lags, float)
    for lag in lags:
        m = lag / (coarse * dt)
        if abs(m - round(m)) > 1e-9 * max(1.0, m) or round(m) < 1:
            raise StudyError(f"{source}: lags: {lag:g} is not a multiple of the coarsest spacing "
                             f"{coarse} x dt = {coarse * dt:g}; use multiples of it", path="lags", source=source)
        if lag > length:
            raise StudyError(f"{source}: lags: {lag:g} is longer than the trajectories ({length:g})",
                             path="lags", source=source)
    x, run_spec, sim_s = _positions(scene, path, source)
    rows = []
    for f in factors:
        xf = x[:, :k_len + 1:f]
        res, wall, peak = _analyse(xf, f * dt, lags, length, study.repeats)
        rows.append(dict(mean=res.mean[0], sem=res.sem[0], wall=wall, peak=peak, n=xf.shape[1]))
        log(f"dt x {f:<3} {wall:7.3f} s  {peak / 1e6:8.1f} MB  " +
            "  ".join(f"{lg:g}: {v:.4g}" for lg, v in zip(lags, res.mean[0])))
    ref = rows[0]["mean"]
    labels = [f"dt={f * dt:g} (x{f})" for f in factors]
    data = {"wall_s": ([r["wall"] for r in rows], "s", "TAMSD analysis wall time (median of repeats)"),
            "peak_memory": ([r["peak"] for r in rows], "byte", "peak memory of the analysis (tracemalloc)")}
    for j, lag in enumerate(lags):
        nm = _lag_name(lag)
        err = [np.nan] + [abs(r["mean"][j] / ref[j] - 1) for r in rows[1:]]
        data[f"err_tamsd_{nm}"] = (err, "1", f"|<delta^2(Delta = {lag:g})> / finest-grid value - 1|")
        data[f"floor_tamsd_{nm}"] = ([r["sem"][j] / r["mean"][j] for r in rows], "1",
                                     f"SEM of <delta^2(Delta = {lag:g})>, relative")
        data[f"tamsd_{nm}"] = ([r["mean"][j] for r in rows], "length2", f"<delta^2(Delta = {lag:g}; t)>")
    coords = {"factor": (factors, "1", "grid spacing / dt"),
              "spacing": ([f * dt for f in factors], "time", "uniform-grid spacing"),
              "n_samples": ([r["n"] for r in rows], "1", "samples per trajectory")}
    R, N = x.shape[0], x.shape[2]
    spec_yaml, spec_hash = canonical(study, scene)
    name = run_spec.name if run_spec is not None else "dataset"
    return write_dataset(
        out, study=NAME, spec_yaml=spec_yaml, spec_hash=spec_hash,
        title=f"TAMSD uniform-grid spacing: analysis cost against error ({study.title_name})",
        comment=(
            f"Uniform positions of {name} ({R} replicas x {N} particles, dt = {dt:g}, "
            f"{'simulated in %.1f s' % sim_s if np.isfinite(sim_s) else 'from ' + str(study.dataset)}), "
            f"analysed at spacing dt x {factors} for lags {list(map(float, lags))} and length t = {length:g} "
            "(paper Eq. 3, trapezoidal rule). err_tamsd_lag* = |<delta^2>_f / <delta^2>_finest - 1| (a "
            "discretisation bias: the same trajectories enter every grid); floor_tamsd_lag* = SEM over "
            f"{'replicas' if R >= 2 else 'particles'}, relative. wall_s = analysis (median of "
            f"{study.repeats}); peak_memory by tracemalloc."),
        default=labels[0], labels=labels, coords=coords, data=data,
        attrs={"length": length, "dt": dt})
