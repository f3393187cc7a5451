"""Speed against error: the SBM integrators over a range of step sizes.

``gg-taichi study SPEC -o OUT.nc`` (``make sbm-speed-error``) takes an SBM spec, runs it
with the three integrators (``exact``: exact transitions of the time-dependent law;
``midpoint``: coefficients frozen at each step's midpoint; ``euler``: Euler-Maruyama) for
every step cap of ``dt`` (default: the spec's ``sbm.dt`` times 1, 2, 4, ... 64), and the
exact integrator also without a cap (``dt = inf``: one step per output interval, its
default), and records for each run the wall time and the relative error of T(t) = <v^2>/3,
<R^2(t)> and <delta^2(Delta)> at the last sampled time against the exact theory
(:mod:`gg_taichi.theory.sbm`), with the statistical floor of M walkers (1 standard error
relative to the value), and the worst error of <R^2> over all log times in floors
(``msd_pull_max``).  The dataset has dimensions (integrator, dt); midpoint and euler at
dt = inf are not run (NaN).  The report plots it as error against cost.
"""
import time
from pathlib import Path

import numpy as np

from .. import specs
from ..harness import tasks
from ..files import atomic_output


def _errors(spec, res, law):
    from ..analysis import tamsd
    from ..theory import sbm_msd, sbm_tamsd, sbm_velocity_variance

    t = specs.log_times(spec)
    k = len(t) - 1
    T = res.temperature[:, k]
    R2 = res.msd[:, k]
    th_all = np.asarray(sbm_msd(t[1:], law.tau0, law.tau_v0, law.D0, alpha=law.alpha))
    th_T = float(sbm_velocity_variance(t[k], law.tau0, law.tau_v0, law.D0, alpha=law.alpha))
    th_R2 = float(sbm_msd(t[k], law.tau0, law.tau_v0, law.D0, alpha=law.alpha))
    M = spec.sbm.n_particles * spec.replicas
    out = dict(err_temperature=abs(T.mean() / th_T - 1), err_msd=abs(R2.mean() / th_R2 - 1),
               # floors: relative SE of a mean of M chi^2_3-like values
               floor_temperature=np.sqrt(2 / (3 * M)), floor_msd=np.sqrt(2 / (3 * M)),
               msd_pull_max=float(np.max(np.abs(res.msd[:, 1:].mean(0) / th_all - 1)) / np.sqrt(2 / (3 * M))))
    if res.uniform_position is not None:
        dt_u = spec.sampling.uniform_dt
        length = dt_u * (res.uniform_position.shape[1] - 1)
        lag = max(dt_u, round(length / 100 / dt_u) * dt_u)
        tm = tamsd(res.uniform_position, dt_u, lags=[lag], lengths=[length])
        th = float(sbm_tamsd(tm.lags[0], tm.lengths[0], law.tau0, law.tau_v0, law.D0, alpha=law.alpha))
        # the floor from the scatter of the R x N walkers' own TAMSDs (independent walkers): the
        # SE over R replicas that tamsd() reports is itself noisy for R = 2
        m = int(round(lag / dt_u))
        pos = res.uniform_position
        per_walker = ((pos[:, m:] - pos[:, :-m]) ** 2).sum(-1).mean(1)  # (R, N)
        se = per_walker.std() / np.sqrt(per_walker.size)
        out.update(err_tamsd=abs(tm.mean[0, 0] / th - 1), floor_tamsd=float(se / th), tamsd_lag=lag)
    return out


def sbm_speed_error(spec, dts, out: Path, log=print) -> Path:
    """Run the study and write its dataset (atomically)."""
    import xarray as xr

    from .. import sbm as sbm_mod

    if spec.model != "sbm":
        raise specs.SpecError("study: the spec must have model: sbm")
    law = sbm_mod.law_from_spec(spec.sbm)
    integrators = list(sbm_mod.INTEGRATORS)
    dts = sorted(float(d) for d in dts) + [float("inf")]  # inf: no cap (exact only)
    rows = {}
    for integ in integrators:
        # untimed warm-up: the kernel of this integrator compiled before the first timed run
        warm = sbm_mod.SBM(1, 1, integ)
        warm.start(law, 0)
        warm.run(sbm_mod.step_constants(law, np.array([0.0]), np.array([spec.sampling.t_end]), integ))
        for dt in dts:
            if not np.isfinite(dt) and integ in sbm_mod.NEEDS_DT:
                continue
            data = spec.to_dict()
            data["sbm"]["integrator"] = integ
            if np.isfinite(dt):
                data["sbm"]["dt"] = float(dt)
            else:  # no cap, hence no growth of the cap either
                data["sbm"]["dt"] = None
                data["sbm"].pop("dt_growth", None)
            run = specs.parse_spec(data)
            w0 = time.perf_counter()
            res = tasks.run_task(run.to_yaml(), 0, run.replicas, keep_uniform=True)
            wall = time.perf_counter() - w0
            e = _errors(run, res, law)
            e.update(wall_s=wall, integration_s=res.extra["event_loop_s"],
                     particle_steps_per_s=res.extra["particle_steps"] / max(res.extra["event_loop_s"], 1e-12))
            rows[(integ, dt)] = e
            log(f"{integ:8} dt = {dt:<8g} {wall:7.2f} s  err T {e['err_temperature']:.2e}  "
                f"R2 {e['err_msd']:.2e}  tamsd {e.get('err_tamsd', float('nan')):.2e}")
    names = sorted(next(iter(rows.values())).keys())
    ds = xr.Dataset(
        {n: (("integrator", "dt"), np.array([[rows.get((i, d), {}).get(n, np.nan) for d in dts] for i in integrators]))
         for n in names},
        coords={"integrator": integrators, "dt": np.asarray(dts, dtype=float)},
        attrs={"study": "sbm-speed-error", "spec": spec.to_yaml(), "spec_hash": specs.spec_hash(spec),
               "Conventions": "CF-1.10",
               "title": f"SBM integrators: speed against error ({spec.name})",
               "comment": ("relative errors at the last sampled time against the exact SBM theory; "
                           "floor_* = one standard error of the M-walker mean, relative; dt = inf: no step cap "
                           "(the exact integrator's default, one step per output interval); midpoint and euler "
                           "need a cap (NaN there)")})
    for n in names:
        ds[n].attrs.update(units="s" if n.endswith("_s") else "1", long_name=n.replace("_", " "))
    ds["dt"].attrs.update(units="time", long_name="(initial) step cap (inf: one step per output interval)")
    ds["integrator"].attrs.update(units="1", long_name="integrator")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(out) as tmp:
        ds.to_netcdf(tmp)
    return out


# ------------------------------------------------------------------ study spec
from typing import Literal, Optional  # noqa: E402

from pydantic import Field, PositiveFloat, conlist  # noqa: E402

from .common import StudyError, StudySpec  # noqa: E402


class Spec(StudySpec):
    """``study: sbm-speed-error`` with an SBM ``scene``; ``dt`` (step caps) defaults to sbm.dt x 1 ... 64
    (required when the scene has no sbm.dt)."""

    study: Literal["sbm-speed-error"]
    dt: Optional[conlist(PositiveFloat, min_length=1)] = Field(None, description="step sizes")


def run(study, scene, out, log=print, source="<study>", dt=None):
    if scene is None or scene.model != "sbm":
        raise StudyError(f"{source}: scene: the sbm-speed-error study needs an SBM spec (model: sbm)",
                         path="scene", source=source)
    if not (dt or study.dt) and scene.sbm.dt is None:
        raise StudyError(f"{source}: dt: required when the scene has no sbm.dt; add step caps, e.g."
                         " dt: [0.02, 0.04, 0.08]", path="dt", source=source)
    dts = dt or study.dt or [scene.sbm.dt * 2**k for k in range(7)]
    return sbm_speed_error(scene, list(dts), out, log=log)
