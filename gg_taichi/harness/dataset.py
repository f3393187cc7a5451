"""The dataset: a netCDF4 file with fixed names, CF-style attributes and provenance.

Written with netCDF4 directly so that a run streams into it task by task
(replica blocks land as they finish), and always to a temporary file in the
target folder that is renamed at the end: an interrupted run leaves either no
dataset or a complete one.  Read back with ``xarray.open_dataset``.

Schema (issue 3):
coords  replica, time (log grid with 0), particle, spatial (x, y, z),
        t_uniform (uniform grid), lag and length (time-averaged MSD)
data    temperature(replica, time), msd(replica, time), n_collisions, n_events;
        position/velocity(replica, time, particle, spatial) with output.trajectories
        log or uniform; uniform_position(replica, t_uniform, particle, spatial) with
        uniform and a uniform grid; tamsd(length, lag), tamsd_sem, tamsd_eb (accumulated
        during the run);
        min_gap, momentum, compressibility(replica, time) with output.invariants.
attrs   CF-1.10 globals, the spec (YAML) and its hash, versions, git commit,
        arch, precision, seed, wall time, collisions/s, host, complete.
"""

import datetime as _dt
import os
import platform
import subprocess
from pathlib import Path

import numpy as np

from .. import __version__
from .tasks import UNIFORM_BLOCK

REFERENCE = ("A. Bodrova, A. V. Chechkin, A. G. Cherstvy, R. Metzler, "
             "Nonergodic dynamics of force-free granular gases (2015)")
UNITS_NOTE = ("simulation units of the spec: lengths in the unit of system.box_length, "
              "masses in the unit of system.mass, energies with k_B = 1; "
              "time unit = length * sqrt(mass / energy)")

#: name -> (dims, dtype, units, long_name)
VARIABLES = {
    "temperature": (("replica", "time"), "f8", "energy", "granular temperature T = m <v^2> / 3"),
    "msd": (("replica", "time"), "f8", "length2", "ensemble mean squared displacement <R^2(t)> from t = 0"),
    "n_collisions": (("replica", "time"), "i8", "1", "collisions since t = 0"),
    "n_events": (("replica", "time"), "i8", "1", "events (collisions and cell crossings) since t = 0"),
    "position": (("replica", "time", "particle", "spatial"), "f8", "length", "unwrapped position"),
    "velocity": (("replica", "time", "particle", "spatial"), "f8", "length/time", "velocity"),
    "uniform_position": (("replica", "t_uniform", "particle", "spatial"), "f8", "length",
                         "unwrapped position on the uniform grid"),
    "min_gap": (("replica", "time"), "f8", "length",
                "min over pairs of |r_ij| - 2a (negative: overlap; NaN for N = 1)"),
    "momentum": (("replica", "time"), "f8", "length/time", "|sum_i v_i| / N, the mean velocity's magnitude"),
    "compressibility": (("replica", "time"), "f8", "1",
                        "Z = PV/(N T) from the collision virial over the interval ending at this time"),
    "tamsd": (("length", "lag"), "f8", "length2",
              "time-averaged MSD <delta^2(lag)> over trajectories of this length (paper Eq. 3)"),
    "tamsd_sem": (("length", "lag"), "f8", "length2", "standard error of tamsd"),
    "tamsd_eb": (("length", "lag"), "f8", "1", "ergodicity-breaking parameter EB of delta^2"),
    "tamsd_replica": (("replica", "length", "lag"), "f8", "length2", "time-averaged MSD of each replica"),
}


def stored_variables(spec, has_uniform: bool, trajectories: str) -> list[str]:
    """The data variables a run writes before its TAMSD, for ``output.trajectories`` (none | log |
    uniform). The TAMSD accumulates during the run: no positions are stored unless asked for, and no
    scratch file is written. :mod:`.estimate` sizes a run from this list."""
    names = ["temperature", "msd", "n_collisions", "n_events"]
    if spec.model == "edmd" and getattr(spec.output, "invariants", False):
        names += ["min_gap", "momentum", "compressibility"]
    if trajectories in ("log", "uniform"):
        names += ["position", "velocity"]
    if has_uniform and trajectories == "uniform":
        names.append("uniform_position")
    return names


def git_commit() -> str:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return out + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class DatasetWriter:
    """Create the dataset in a temporary file, fill it, then :meth:`commit` (rename).

    ``with DatasetWriter(path, ...) as w: ...`` removes the temporary file if
    the block raises (or is interrupted) and nothing is renamed.
    """

    def __init__(self, path, *, spec, spec_yaml: str, spec_hash: str, time, t_uniform,
                 n_particles: int, trajectories: str):
        import netCDF4

        self.path = Path(path)
        self.tmp = self.path.with_name(f".{self.path.name}.tmp-{os.getpid()}")
        self.nc = netCDF4.Dataset(self.tmp, "w", format="NETCDF4")
        nc = self.nc
        R = spec.replicas
        nc.createDimension("replica", R)
        nc.createDimension("time", len(time))
        nc.createDimension("particle", n_particles)
        nc.createDimension("spatial", 3)
        self._coord("replica", ("replica",), "i4", np.arange(R), "1", "replica index")
        self._coord("time", ("time",), "f8", time, "time", "sampling time (log grid, with 0)")
        self._coord("particle", ("particle",), "i4", np.arange(n_particles), "1", "particle index")
        v = nc.createVariable("spatial", str, ("spatial",))
        for k, c in enumerate("xyz"):
            v[k] = c
        v.long_name = "Cartesian component"
        v.units = "1"
        self.has_uniform = t_uniform is not None
        names = stored_variables(spec, self.has_uniform, trajectories)
        if self.has_uniform:
            nc.createDimension("t_uniform", len(t_uniform))
            self._coord("t_uniform", ("t_uniform",), "f8", t_uniform, "time", "uniform sampling grid")
        for name in names:
            dims, dtype, units, long_name = VARIABLES[name]
            chunks = chunk_shape(R, len(t_uniform), n_particles) if name == "uniform_position" else None
            var = nc.createVariable(name, dtype, dims, chunksizes=chunks,
                                    fill_value=(np.nan if dtype == "f8" else None))
            var.units = units
            var.long_name = long_name
        nc.setncatts({
            "title": f"gg_taichi {spec.model.upper()} run '{spec.name}'",
            "institution": "gg_taichi",
            "source": (f"gg_taichi {__version__} event-driven MD of inelastic hard spheres (Taichi)"
                       if spec.model == "edmd" else
                       f"gg_taichi {__version__} underdamped scaled Brownian motion, paper Eq. 8 (Taichi)"),
            "history": f"{_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')} "
                       f"gg-taichi run {spec.name}",
            "references": REFERENCE,
            "Conventions": "CF-1.10",
            "units_note": UNITS_NOTE,
            "spec": spec_yaml,
            "spec_hash": spec_hash,
            "gg_taichi_version": __version__,
            "git_commit": git_commit(),
            "seed": int(spec.seed),
            "host": platform.node(),
            "complete": "false",
        })

    def _coord(self, name, dims, dtype, values, units, long_name):
        v = self.nc.createVariable(name, dtype, dims)
        v[:] = values
        v.units = units
        v.long_name = long_name

    def write_task(self, res) -> None:
        """Write one task's replica block (a :class:`gg_taichi.harness.tasks.TaskResult`)."""
        sl = slice(res.start, res.start + res.count)
        for name in ("temperature", "msd", "n_collisions", "n_events", "position", "velocity",
                     "min_gap", "momentum", "compressibility"):
            value = getattr(res, name)
            if value is not None and name in self.nc.variables:
                self.nc.variables[name][sl] = value
        if res.uniform_position is not None and "uniform_position" in self.nc.variables:
            self.nc.variables["uniform_position"][sl] = res.uniform_position

    def write_uniform(self, start: int, k0: int, block) -> None:
        """Stream a block of uniform-grid samples (count, n, N, 3) of replicas start.."""
        self.nc.variables["uniform_position"][start:start + block.shape[0], k0:k0 + block.shape[1]] = block

    def write_tamsd(self, result) -> None:
        """The time-averaged MSD on its (length, lag) grid, from the analysis module."""
        nc = self.nc
        nc.createDimension("length", len(result.lengths))
        nc.createDimension("lag", len(result.lags))
        self._coord("length", ("length",), "f8", result.lengths, "time", "trajectory length t")
        self._coord("lag", ("lag",), "f8", result.lags, "time", "lag time Delta")
        for name, values in (("tamsd", result.mean), ("tamsd_sem", result.sem), ("tamsd_eb", result.eb),
                             ("tamsd_replica", result.per_replica)):
            dims, dtype, units, long_name = VARIABLES[name]
            var = nc.createVariable(name, dtype, dims, fill_value=np.nan)
            var[:] = values
            var.units = units
            var.long_name = long_name
        nc.tamsd_error_method = str(result.error_method)

    def set_attrs(self, **attrs) -> None:
        self.nc.setncatts({k: (v if not isinstance(v, bool) else str(v).lower()) for k, v in attrs.items()})

    def commit(self) -> Path:
        """Close and rename into place (atomic on one filesystem)."""
        self.nc.close()
        self.nc = None
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        if self.nc is not None:
            try:
                self.nc.close()
            except Exception:  # noqa: BLE001 - best effort while unwinding
                pass
            self.nc = None
        self.tmp.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.abort()
        return False


def chunk_shape(R, n_uniform, n_particles):
    """One replica, the runner's block of samples, up to 4096 particles per chunk.

    Samples arrive in time blocks (streamed); the TAMSD reads particle blocks
    over all times, touching each chunk once per pass.
    """

    return (1, min(UNIFORM_BLOCK, n_uniform), min(n_particles, 4096), 3)


def dataset_matches(path, spec_hash: str) -> bool:
    """An existing complete dataset of the same spec and code version (cache hit)."""
    import netCDF4

    try:
        with netCDF4.Dataset(path) as nc:
            return (getattr(nc, "spec_hash", None) == spec_hash
                    and getattr(nc, "gg_taichi_version", None) == __version__
                    and getattr(nc, "complete", "false") == "true")
    except OSError:
        return False
