"""Run a spec end to end: sweep points -> tasks -> dataset files (with caching).

``run_spec`` is what ``gg-taichi run`` calls.  Each sweep point becomes its
own dataset ``<out_dir>/<run name>.nc``; a sweep also gets a combined dataset
along a ``run`` dimension.  A dataset that exists with the same spec hash and
code version is reused unless ``force``.
"""

import os
import time
from pathlib import Path

import numpy as np

from .. import specs
from ..files import OutputError, atomic_output, check_outputs
from . import dataset, tasks
from .estimate import check_disk
from .progress import Progress


class RunStopped(RuntimeError):
    """The run stopped for a physical reason (exit code 3); the dataset is kept, incomplete."""


def default_output(spec, out_dir="data") -> Path:
    return Path(out_dir) / f"{spec.name}.nc"


def check_writable(path: Path) -> None:
    """Refuse (SpecError, one line) a dataset path that cannot be written, creating nothing.

    The path must not be a folder or an existing file other than a gg-taichi dataset
    (:func:`gg_taichi.files.check_outputs`), and
    the nearest existing folder above it must take a new file (probed with an empty file,
    removed at once: root bypasses permission bits, so the probe is the real test).
    """
    path = Path(path)
    if path.is_dir():
        raise specs.SpecError(f"{path}: is a folder; give a dataset file path, e.g. -o {path / 'run.nc'}")
    folder = path.parent if str(path.parent) else Path(".")
    existing = next(p for p in (folder, *folder.parents, Path(".")) if p.exists() or p.is_symlink())
    if not existing.is_dir():
        raise specs.SpecError(f"{path}: {existing} is a file, not a folder; choose another -o path")
    probe = existing / f".gg-taichi-probe-{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise specs.SpecError(f"{path}: the folder {existing} is not writable ({exc.strerror}); "
                              "choose another -o path") from None
    try:  # an existing file: only an earlier dataset may be replaced (gg_taichi.files)
        check_outputs([("-o", path, "dataset")])
    except OutputError as exc:
        raise specs.SpecError(str(exc)) from None


def _make_folder(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise specs.SpecError(f"{path}: cannot create the folder {path.parent} ({exc.strerror}); "
                              "choose another -o path") from None


def run_one(spec, out: Path, *, arch=None, force=False, client=None, progress=True,
            restart=False) -> tuple[Path, bool]:
    """Run one (expanded) spec into ``out``; returns (path, ran) -- ran False on a cache hit.

    restart: Taichi may start afresh for this spec (:func:`tasks.prepare_backend`); only for a caller that
    holds no Taichi object of its own, as the command line."""
    h = specs.spec_hash(spec)
    if out.exists() and not force and dataset.dataset_matches(out, h):
        return out, False
    check_writable(out)
    check_disk(spec, out)  # a dataset that cannot fit fails before anything runs
    if client is None:  # a backend that cannot start (arch, f64) fails before any file exists
        (tasks.prepare_backend if restart else tasks.ensure_backend)(spec, arch)
    _make_folder(out)
    _remove_stale_temporaries(out)
    yaml_text = spec.to_yaml()
    t_log = specs.log_times(spec)
    t_uni = specs.uniform_times(spec)
    blocks = tasks.tasks_for(spec, distributed=client is not None)
    bar = Progress(spec, progress and client is None)
    wall0 = time.perf_counter()
    writer = dataset.DatasetWriter(out, spec=spec, spec_yaml=yaml_text, spec_hash=h, time=t_log,
                                   t_uniform=t_uni, n_particles=tasks.n_particles(spec),
                                   trajectories=spec.output.trajectories)
    keep_uniform = t_uni is not None and spec.output.trajectories == "uniform"
    with writer:
        results, traces = [], []
        write_s = 0.0  # the dataset's writes (the streamed uniform positions are in the tasks' record_s)
        if client is None:
            for start, count in blocks:
                res = tasks.run_task(yaml_text, start, count, arch, progress=bar,
                                     uniform_sink=writer.write_uniform if keep_uniform else None)
                t_w = time.perf_counter()
                writer.write_task(res)
                write_s += time.perf_counter() - t_w
                results.append(_summary(res))
                traces.append((res.start, res.tamsd_traces, res.tamsd_lag_steps, res.tamsd_length_steps))
        else:
            from distributed import as_completed

            futures = [client.submit(tasks.run_task, yaml_text, s, c, arch, pure=False) for s, c in blocks]
            for fut in as_completed(futures):
                res = fut.result()
                writer.write_task(res)
                results.append(_summary(res))
                traces.append((res.start, res.tamsd_traces, res.tamsd_lag_steps, res.tamsd_length_steps))
                del res
        bar.close()
        incomplete = [r["incomplete"] for r in results if r["incomplete"]]
        if t_uni is not None and not incomplete:  # the TAMSD accumulated by the tasks, replicas in order
            from ..analysis import tamsd_from_traces

            t_w = time.perf_counter()
            traces.sort(key=lambda r: r[0])
            writer.write_tamsd(tamsd_from_traces(np.concatenate([r[1] for r in traces]), spec.sampling.uniform_dt,
                                                 traces[0][2], traces[0][3]))
            write_s += time.perf_counter() - t_w
        del traces
        collisions = int(sum(r["collisions"] for r in results))
        engine_wall = max(r["wall_s"] for r in results)
        loop_s = sum(r["event_loop_s"] for r in results)
        first = results[0]
        writer.set_attrs(
            taichi_version=first["taichi"], arch=first["arch"], precision=first["precision"],
            wall_time_s=float(time.perf_counter() - wall0), engine_wall_time_s=float(engine_wall),
            collisions=collisions, event_loop_s=float(loop_s),
            collisions_per_s=float(collisions / max(loop_s, 1e-12)),
            compile_s=float(sum(r["compile_s"] for r in results)),
            tamsd_s=float(sum(r["tamsd_s"] for r in results)),
            sampling_s=float(sum(r["record_s"] for r in results)), write_s=float(write_s),
            particle_steps_per_s=float(sum(r["particle_steps"] for r in results) / max(loop_s, 1e-12)),
            tasks=len(blocks), complete=("false" if incomplete else "true"),
            incomplete_reason=(incomplete[0] if incomplete else ""))
        path = writer.commit()
    if incomplete:
        raise RunStopped(f"{spec.name}: {incomplete[0]}; dataset {path} kept, marked incomplete")
    return path, True


def _remove_stale_temporaries(out: Path) -> None:
    """Temporary files of runs killed outright (SIGKILL) before they could clean up."""
    import os

    for tmp in out.parent.glob(f".{out.name}.*-*"):
        pid = tmp.name.rsplit("-", 1)[-1]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            tmp.unlink(missing_ok=True)
        except PermissionError:  # a live process of another user
            pass


def _summary(res) -> dict:
    return dict(collisions=int(res.n_collisions[:, max(res.n_done - 1, 0)].sum()),
                wall_s=res.wall_s, event_loop_s=res.extra.get("event_loop_s", res.wall_s),
                compile_s=res.extra.get("compile_s", 0.0), tamsd_s=res.extra.get("tamsd_s", 0.0),
                record_s=res.extra.get("record_s", 0.0),
                particle_steps=res.extra.get("particle_steps", 0), arch=res.arch, precision=res.precision,
                taichi=res.taichi_version, incomplete=res.incomplete)


def run_spec(spec, out=None, *, out_dir="data", arch=None, force=False, scheduler=None,
             progress=True, log=print, restart=False) -> list[Path]:
    """Run every sweep point of ``spec``; returns the dataset paths (combined one last).  Sweep points
    of one scene share its compiled engine (engine.pool); ``restart``: see :func:`run_one`."""
    runs = specs.expand_sweep(spec)
    client = None
    if scheduler:
        from distributed import Client

        client = Client(scheduler, timeout="30s")
    try:
        if len(runs) > 1:  # the combined dataset's path too, before any point runs
            check_writable(Path(out) if out else default_output(spec, out_dir))
        paths = []
        for run in runs:
            target = Path(out) if (out and len(runs) == 1) else (
                (Path(out).with_suffix("") / f"{run.name}.nc") if out else default_output(run, out_dir))
            path, ran = run_one(run, target, arch=arch, force=force, client=client, progress=progress,
                                restart=restart)
            log(f"{'wrote' if ran else 'up to date'}: {path}")
            paths.append(path)
        if len(runs) > 1:
            combined = (Path(out) if out else default_output(spec, out_dir))
            combine(paths, runs, spec.sweep, combined)
            log(f"wrote: {combined}")
            paths.append(combined)
        return paths
    finally:
        if client is not None:
            client.close()


def combine(paths, runs, sweep, out: Path) -> Path:
    """One dataset with a ``run`` dimension and the swept values as coordinates."""
    import xarray as xr

    parts = []
    for p in paths:
        with xr.open_dataset(p) as ds:
            keep = [v for v in ("temperature", "msd", "n_collisions", "n_events", "tamsd",
                                "tamsd_sem", "tamsd_eb") if v in ds]
            parts.append(ds[keep].load())
    ds = xr.concat(parts, dim="run", join="outer", combine_attrs="drop_conflicts")
    ds = ds.assign_coords(run=[r.name for r in runs])
    for key in sweep:
        vals = [float(v) if isinstance(v, (int, float)) else str(v) for v in
                (_get(r, key) for r in runs)]
        ds = ds.assign_coords({key.replace(".", "_"): ("run", np.array(vals))})
    ds.attrs["sweep"] = ", ".join(sweep)
    ds.attrs["runs"] = ", ".join(str(p) for p in paths)
    with atomic_output(out) as tmp:  # interrupted or failed: no half-written combined dataset
        ds.to_netcdf(tmp)
    return out


def _get(spec, dotted: str):
    obj = spec
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj
