"""What a run will cost before it runs: the dataset's size on disk, the
peak host memory and a rough run time (``gg-taichi check``; ``gg-taichi run`` refuses a dataset that
would not fit on the disk).

Sizes are exact for the stored variables (uncompressed netCDF, the schema of
:mod:`.dataset`), within the few kB of coordinates and attributes. The time is rough: the expected
work (EDMD: collisions from kinetic theory, N/2 collisions per unit of each particle's collision
clock; SBM: particle-steps of its step schedule) at this card's measured rates, plus the host's
cost per sample and a compile.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import specs
from ..sbm.schedule import step_schedule
from ..theory import kinetic
from . import dataset
from .tasks import LOG_BLOCK, UNIFORM_BLOCK, n_particles

#: the engine's event loop on the paper scene (N = 1000, 2 threads; ``make bench``, 2-core AMD EPYC, 2026-12)
EDMD_COLLISIONS_PER_S = 4.9e5
#: the SBM's exact kernel, 2 threads (docs/performance.md, 10^6 walkers)
SBM_PARTICLE_STEPS_PER_S = 3.0e7
#: the cost per sample and particle of sampling inside the event loop (``make bench``'s sampling case: ~18 us per
#: sample of 4 x 1000 particles on one thread, 2-core AMD EPYC, 2026-12; a launch per sample: 268 us)
HOST_S_PER_PARTICLE_SAMPLE = 4.5e-9
#: the streaming TAMSD per uniform sample and particle (engine/tamsd_stream.py, 32 lags, 2 threads: 45-55 ns)
TAMSD_S_PER_PARTICLE_SAMPLE = 5e-8
#: start-up with the compile: ~4-5 s from Taichi's offline cache, ~16 s cold on this card (issue 19)
COMPILE_S = (4.0, 16.0)
#: the engine's state per particle (engine/state.py: records, heap, cells), f64 and f32
ENGINE_BYTES_PER_PARTICLE = {"f64": 160, "f32": 100}
#: the process itself: Python, NumPy, Taichi's runtime (a tiny run's peak RSS: 161 MB); SciPy and the analysis
#: on top when the run computes a TAMSD
PROCESS_BYTES, ANALYSIS_BYTES = 160e6, 80e6
#: the file's HDF5 structure and attributes beyond the spec's text (measured: 20-25 kB)
HEADER_BYTES = 24 << 10
#: kept free on the disk beyond the estimate (a full disk also breaks the next command)
DISK_MARGIN = 64 << 20


@dataclass(frozen=True)
class RunEstimate:
    """The cost of one (expanded) spec. Bytes are exact for the stored variables; seconds are rough."""

    dataset_bytes: int  #: the only file a run writes (the TAMSD accumulates during the run: no scratch file)
    memory_bytes: int  #: peak host memory of a local run (engine state, the recorder's arrays, the TAMSD)
    work: float  #: expected collisions (EDMD) or particle-steps (SBM)
    unit: str
    samples: int  #: output times (log and uniform grids merged)
    engine_s: float  #: work at the reference rate
    sampling_s: float  #: the samples' cost beyond the event loop, the streaming TAMSD's included

    def lines(self) -> list[str]:
        rate = EDMD_COLLISIONS_PER_S if self.unit == "collisions" else SBM_PARTICLE_STEPS_PER_S
        t_lo, t_hi = self.engine_s + self.sampling_s + COMPILE_S[0], self.engine_s + self.sampling_s + COMPILE_S[1]
        out = [f"dataset {_size(self.dataset_bytes)}",
               f"peak memory ~{_size(self.memory_bytes)}",
               f"run time ~{_seconds(t_lo)} to {_seconds(t_hi)}: engine {_seconds(self.engine_s)} "
               f"({self.work:.3g} {self.unit} at {rate:.2g}/s), sampling {_seconds(self.sampling_s)} "
               f"({self.samples} samples), compile {COMPILE_S[0]:g}-{COMPILE_S[1]:g} s",
               "(times at the rates of a 2-core AMD EPYC; `make bench` measures this machine's)"]
        return out


def _size(n: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} B"


def _seconds(s: float) -> str:
    return f"{s:.2g} s" if s < 100 else f"{s / 60:.3g} min"


def _tamsd_steps(n_uniform: int):
    """(lag steps, length steps) of the TAMSD grid that a run computes (tasks.tamsd_steps)."""
    from .tasks import tamsd_steps

    return tamsd_steps(n_uniform)


def _tamsd_cells(n_uniform: int) -> tuple[int, int]:
    """(lengths, lags) of the TAMSD grid that a run computes (log-spaced, distinct)."""
    lags, lengths = _tamsd_steps(n_uniform)
    return len(lengths), len(lags)


def _collisions(spec) -> float:
    """Expected collisions of the EDMD spec: N/2 per unit of each particle's collision clock, over R replicas.

    The clock is t/tau_c(0) elastic, rescaled_time(t)/tau_c(0) in Haff's cooling (tau_c grows as 1+t/tau0) and
    the viscoelastic clock 6 tau0 [(1+t/tau0)^(1/6) - 1] / tau_c(0)."""
    from ..theory.constant import rescaled_time  # the closed forms' modules import SciPy: only when asked
    from ..theory.viscoelastic import viscoelastic_clock, viscoelastic_tau0

    s, r, i = spec.system, spec.restitution, spec.initial or specs.Initial()
    t = spec.sampling.t_end
    tau_c = float(kinetic.collision_time(s.n_particles, s.box_length, s.radius, s.mass, i.temperature))
    if r.law == "constant" and r.value < 1.0:
        clock = float(rescaled_time(t, float(kinetic.haff_time(tau_c, float(r.value)))))
    elif r.law == "viscoelastic" and float(r.c1) > 0:
        tau0 = float(viscoelastic_tau0(s.n_particles, s.box_length, s.radius, s.mass, i.temperature, float(r.c1)))
        clock = float(viscoelastic_clock(t, tau0))
    else:
        clock = t
    return 0.5 * s.n_particles * spec.replicas * clock / tau_c


def _particle_steps(spec, grid) -> float:
    sb = spec.sbm
    steps = sum(len(step_schedule(a, b, sb.dt, sb.dt_growth)) - 1 for a, b in zip(grid[:-1], grid[1:]))
    return float(steps) * sb.n_particles * spec.replicas


def storage(spec) -> int:
    """The dataset's bytes of an expanded spec, from the dataset's schema; cheap (no SciPy), so ``run``
    checks the disk with it before anything runs."""
    n, R = n_particles(spec), spec.replicas
    t_log, t_uni = specs.log_times(spec), specs.uniform_times(spec)
    n_log, n_uni = len(t_log), (0 if t_uni is None else len(t_uni))
    sizes = {"replica": R, "time": n_log, "particle": n, "spatial": 3, "t_uniform": n_uni}
    names = dataset.stored_variables(spec, t_uni is not None, spec.output.trajectories)
    if t_uni is not None and n_uni > 1:
        sizes["length"], sizes["lag"] = _tamsd_cells(n_uni)
        names = names + ["tamsd", "tamsd_sem", "tamsd_eb", "tamsd_replica"]

    def nbytes(name):
        """Bytes on disk: HDF5 allocates whole chunks, so a chunked variable rounds up to its chunks."""
        dims, dtype = dataset.VARIABLES[name][:2]
        chunks = dataset.chunk_shape(R, n_uni, n) if name == "uniform_position" else (1,) * len(dims)
        return math.prod(-(-sizes[d] // c) * c for d, c in zip(dims, chunks)) * np.dtype(dtype).itemsize

    coords = 8 * (n_log + n_uni) + 4 * (R + n) + HEADER_BYTES + len(spec.to_yaml())
    return int(sum(nbytes(v) for v in names) + coords)


def estimate(spec) -> RunEstimate:
    """The cost of an expanded spec (one sweep point): :func:`storage`, memory and the work."""
    n, R = n_particles(spec), spec.replicas
    t_log, t_uni = specs.log_times(spec), specs.uniform_times(spec)
    n_log, n_uni = len(t_log), (0 if t_uni is None else len(t_uni))
    grid = np.union1d(t_log, t_uni) if t_uni is not None else t_log
    data = storage(spec)
    item = 8 if spec.backend.precision == "f64" else 4
    keep = spec.output.trajectories in ("log", "uniform")
    log_arrays = (4 + 3) * R * n_log * 8 + (2 * R * n_log * n * 3 * 8 if keep else 0)
    # a sampling block: uniform positions, log positions and velocities, in the working precision
    block = R * n * 3 * item * (min(UNIFORM_BLOCK, n_uni) + 2 * min(LOG_BLOCK, n_log))
    if spec.model == "sbm":
        work, unit, rate = _particle_steps(spec, grid), "particle-steps", SBM_PARTICLE_STEPS_PER_S
        state = 6 * 8 * R * n  # x, v and the snapshot copies
    else:
        work, unit, rate = _collisions(spec), "collisions", EDMD_COLLISIONS_PER_S
        state = ENGINE_BYTES_PER_PARTICLE[spec.backend.precision] * R * n
    tamsd_memory = 0.0
    if n_uni > 1:  # the streaming TAMSD's state and its traces, on the device and copied to the host
        from ..analysis.tamsd import lag_levels, stream_window

        lags, lengths = _tamsd_steps(n_uni)
        window = stream_window(R * n, lags, item)
        levels = int(lag_levels(lags, window).max()) + 1
        per_particle = item * (3 + 3 * levels * window + 3 * lags.size) + (item + 8) * lags.size * lengths.size
        tamsd_memory = ANALYSIS_BYTES + R * n * per_particle
        if spec.output.trajectories == "uniform":
            tamsd_memory += R * n * 3 * 8 * min(UNIFORM_BLOCK, n_uni)  # the block copied out in float64
    memory = PROCESS_BYTES + state + log_arrays + block + tamsd_memory
    return RunEstimate(dataset_bytes=data, memory_bytes=int(memory),
                       work=work, unit=unit, samples=int(grid.size), engine_s=work / rate,
                       sampling_s=R * n * (grid.size * HOST_S_PER_PARTICLE_SAMPLE + n_uni * TAMSD_S_PER_PARTICLE_SAMPLE))


def check_disk(spec, out: Path) -> None:
    """Refuse (SpecError, one line) a run whose dataset would not fit on the disk of ``out``."""
    data = storage(spec)
    folder = Path(out).parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    if data + DISK_MARGIN > free:
        raise specs.SpecError(
            f"{out}: the run needs {_size(data)} on disk and {folder} has {_size(free)} free; free space, "
            "write elsewhere with -o, or keep fewer trajectories (output.trajectories: log or none)")
