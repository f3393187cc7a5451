"""From a validated spec to sampled arrays: tasks of replicas run by the engine.

A run is split into tasks, each a block of consecutive replicas.  A task
builds one engine, starts it with draws keyed by the ensemble's replica
numbers (``replica_offset``) and samples it on the merged time grid; since a
replica's evolution depends only on (spec, seed, replica), any split into
tasks gives the same bits.  Locally the whole ensemble is one task (the
kernel runs the replicas on all CPU threads); with a Dask scheduler each
replica is a task of its own.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .. import specs as specs_mod
from ..theory.kinetic import virial_compressibility


@dataclass
class TaskResult:
    """Arrays of replicas [start, start + count) on the spec's grids.

    temperature, msd: (count, n_time) -- T = m<v^2>/3 and <|r(t) - r(0)|^2>;
    n_collisions, n_events: (count, n_time) int64;
    min_gap, momentum, compressibility: (count, n_time) with ``output.invariants``
    (see :func:`invariants`), else None;
    position, velocity: (count, n_time, N, 3) or None (trajectories off);
    uniform_position: (count, n_uniform, N, 3) or None (no uniform grid).
    """

    start: int
    count: int
    temperature: np.ndarray
    msd: np.ndarray
    n_collisions: np.ndarray
    n_events: np.ndarray
    position: np.ndarray | None
    velocity: np.ndarray | None
    uniform_position: np.ndarray | None
    wall_s: float
    arch: str
    precision: str
    taichi_version: str
    min_gap: np.ndarray | None = None
    momentum: np.ndarray | None = None
    compressibility: np.ndarray | None = None
    incomplete: str | None = None  # why the run stopped early, if it did
    n_done: int = 0  # log-grid samples taken
    extra: dict = field(default_factory=dict)


def engine_for(spec, replicas: int, **overrides):
    """An EDMD engine for the spec's scene (backend must be initialised).

    Only what the spec asks is compiled in: the TC model and the v* rule with
    ``restitution.tc`` / ``v_star``, the collision virial with ``output.invariants``.
    ``overrides``: further :class:`~gg_taichi.engine.EDMD` arguments (a study's
    ``momentum_tolerance=math.inf``, say: no drift removal).
    """
    from ..engine import EDMD, Box, Regularization, restitution_law

    sysm, rest = spec.system, spec.restitution
    box = Box(sysm.n_particles, sysm.box_length, sysm.radius, sysm.mass)
    law = restitution_law(rest.law, value=rest.value, c1=rest.c1, c2=rest.c2)
    kw = dict(regularization=Regularization(tc=rest.tc, v_star=rest.v_star),
              track_virial=_invariants(spec))
    if spec.engine is not None:
        if spec.engine.cell_factor is not None:
            kw["cell_factor"] = spec.engine.cell_factor
        kw["max_event_rate"] = spec.engine.max_events_per_particle_per_time
    return EDMD(box, law, replicas=replicas, **{**kw, **overrides})


def _invariants(spec) -> bool:
    return bool(getattr(spec.output, "invariants", False))


def invariants(position, velocity, box_length: float, radius: float):
    """Per replica: (min gap [length], |mean velocity| [length/time]) of one sample.

    position, velocity: (R, N, 3), positions in any image.  min gap =
    min_{i<j} |r_i - r_j| (minimum image) - 2a, negative for an overlap, NaN when
    N = 1; found with a periodic k-d tree (O(N log N)), in float64.
    """
    from scipy.spatial import cKDTree

    R, N, _ = position.shape
    gap = np.full(R, np.nan)
    if N > 1:
        L = float(box_length)
        for r in range(R):
            x = np.mod(position[r], L)
            x[x >= L] -= L  # np.mod can round up to L
            d, _ = cKDTree(x, boxsize=L).query(x, k=2)
            gap[r] = d[:, 1].min() - 2.0 * radius
    return gap, np.linalg.norm(velocity.mean(axis=1), axis=-1)


def ensure_backend(spec, arch: str | None = None):
    """The backend the spec (or ``arch``) asks for.  A GPU backend must first run a small
    scene of the spec's model (:func:`smoke_test`): with ``auto`` one that cannot falls
    back to the next candidate (one line on stderr), an explicit one is a BackendError."""
    from .. import backend

    want = arch or spec.backend.arch
    cur = backend.current()
    if cur is not None and (want in ("auto", cur.arch)) and cur.precision == spec.backend.precision:
        return cur
    return backend.init(want, spec.backend.precision, probe=lambda: smoke_test(spec))


def smoke_test(spec) -> None:
    """Compile and run a small scene with the spec's model and collision law on the
    running backend; raises if a kernel fails to compile, or runs wrongly (no events,
    a truncated event loop: EventLoopFailure, or non-finite walkers)."""
    if spec.model == "sbm":
        from .. import sbm as sbm_mod

        model = sbm_mod.SBM(2, 8, spec.sbm.integrator)
        law = sbm_mod.SbmLaw(1.0, 1.0, 0.5, 0.0)
        model.start(law, 1)
        model.run(sbm_mod.step_constants(law, np.arange(4) * 0.1, np.arange(1, 5) * 0.1, spec.sbm.integrator))
        if not np.all(np.isfinite(model.positions())) or not np.any(model.positions() != 0):
            raise RuntimeError("the SBM kernel gave no finite motion")
        return
    from ..engine import EDMD, Box, Regularization, restitution_law

    rest = spec.restitution
    law = restitution_law(rest.law, value=rest.value, c1=rest.c1, c2=rest.c2)
    eng = EDMD(Box(32, 16.0), law, replicas=2, regularization=Regularization(tc=rest.tc, v_star=rest.v_star),
               track_virial=_invariants(spec))
    eng.initialize(1.0, "random", 1)
    eng.advance(2.0, chunk_events=64)  # chunks of 64 events: the popped-events check runs
    s = eng.snapshot(2.0)
    if not np.all(s.n_collisions > 0) or not np.all(np.isfinite(s.velocity)):
        raise RuntimeError("the event loop ran no collisions in a small gas")


#: uniform-grid samples buffered before they go to a sink (bounds memory)
UNIFORM_BLOCK = 256


class _Recorder:
    """The spec's sampling grids and the arrays a task fills, shared by EDMD and SBM.

    ``grid`` merges the log grid (T, MSD, counts, trajectories) and the uniform grid
    (positions for the TAMSD); uniform positions are held whole or streamed to
    ``uniform_sink`` in blocks of :data:`UNIFORM_BLOCK` samples.
    """

    def __init__(self, spec, start: int, count: int, n: int, mass: float, uniform_sink=None):
        self.start, self.count, self.mass, self.sink = start, count, mass, uniform_sink
        self.n = n
        self.t_log = specs_mod.log_times(spec)
        self.t_uni = specs_mod.uniform_times(spec)
        self.grid = np.union1d(self.t_log, self.t_uni) if self.t_uni is not None else self.t_log
        self.in_log = np.isin(self.grid, self.t_log)
        self.in_uni = (np.isin(self.grid, self.t_uni) if self.t_uni is not None
                       else np.zeros(self.grid.size, bool))
        self.idx_log = np.cumsum(self.in_log) - 1  # position of grid[k] in the log grid
        self.idx_uni = np.cumsum(self.in_uni) - 1
        nt = self.t_log.size
        keep = spec.output.trajectories
        self.temperature = np.full((count, nt), np.nan)
        self.msd = np.full((count, nt), np.nan)
        self.n_coll = np.zeros((count, nt), np.int64)
        self.n_ev = np.zeros((count, nt), np.int64)
        self.pos = np.full((count, nt, n, 3), np.nan) if keep else None
        self.vel = np.full((count, nt, n, 3), np.nan) if keep else None
        self.upos = None
        if self.t_uni is not None:
            rows = self.t_uni.size if uniform_sink is None else min(UNIFORM_BLOCK, self.t_uni.size)
            self.upos = np.full((count, rows, n, 3), np.nan)
        self.x0 = None
        self.n_done = 0
        self.box = None
        if spec.model == "edmd" and _invariants(spec):
            self.box = (spec.system.box_length, spec.system.radius)
            self.min_gap = np.full((count, nt), np.nan)
            self.momentum = np.full((count, nt), np.nan)
            self.compressibility = np.full((count, nt), np.nan)
            self._last = None  # (t, T, virial) at the previous log sample

    def record(self, k: int, position, velocity, n_collisions, n_events, virial=None) -> None:
        """Sample k of ``grid``: positions unwrapped (R, N, 3), velocities, counts (R,);
        ``virial`` (R,): the engine's collision virial sum, with invariants."""
        if self.x0 is None:
            self.x0 = position.copy()
        if self.in_log[k]:
            j = self.idx_log[k]
            self.temperature[:, j] = self.mass * (velocity**2).sum(-1).mean(-1) / 3.0
            self.msd[:, j] = ((position - self.x0) ** 2).sum(-1).mean(-1)
            self.n_coll[:, j] = n_collisions
            self.n_ev[:, j] = n_events
            if self.box is not None:
                self._record_invariants(j, position, velocity, virial)
            if self.pos is not None:
                self.pos[:, j] = position
                self.vel[:, j] = velocity
            self.n_done = j + 1
        if self.in_uni[k]:
            ku = self.idx_uni[k]
            if self.sink is None:
                self.upos[:, ku] = position
            else:
                b = ku % self.upos.shape[1]
                self.upos[:, b] = position
                if b == self.upos.shape[1] - 1 or ku == self.t_uni.size - 1:
                    self.sink(self.start, ku - b, self.upos[:, :b + 1])

    def _record_invariants(self, j, position, velocity, virial):
        """Min gap, momentum, and the compressibility Z from the collision virial over (t_prev, t]
        (``theory.kinetic.virial_compressibility``), T the interval's mean."""
        t, T = self.t_log[j], self.temperature[:, j]
        self.min_gap[:, j], self.momentum[:, j] = invariants(position, velocity, *self.box)
        if self._last is not None and t > self._last[0]:
            t0, T0, W0 = self._last
            self.compressibility[:, j] = virial_compressibility(virial - W0, self.n, 0.5 * (T + T0), t - t0)
        self._last = (t, T, np.asarray(virial, dtype=np.float64))

    def result(self, wall_s, info, incomplete=None, extra=None) -> TaskResult:
        upos = None if self.sink is not None else self.upos  # streamed out already
        inv = ((self.min_gap, self.momentum, self.compressibility) if self.box is not None
               else (None, None, None))
        return TaskResult(start=self.start, count=self.count, temperature=self.temperature, msd=self.msd,
                          n_collisions=self.n_coll, n_events=self.n_ev, position=self.pos,
                          velocity=self.vel, uniform_position=upos, wall_s=wall_s, arch=info.arch,
                          precision=info.precision, taichi_version=info.taichi_version,
                          min_gap=inv[0], momentum=inv[1], compressibility=inv[2],
                          incomplete=incomplete, n_done=self.n_done, extra=extra or {})


def run_task(spec_yaml: str, start: int, count: int, arch: str | None = None,
             progress=None, uniform_sink=None) -> TaskResult:
    """Run replicas [start, start+count) of the spec given as YAML text.

    Picklable entry point for Dask workers: the spec travels as YAML and each
    worker process initialises its Taichi backend once.  ``progress(t, work, loop_s)`` is
    called after each sample, if given, with the work so far (collisions of EDMD, particle-steps of
    the SBM) and the seconds spent in the engine's loop (compile and sampling I/O excluded).  Before
    the first compile it is called once as ``progress.compiling()`` when it has that method.  With ``uniform_sink(start, k0,
    block)`` the uniform-grid positions stream out in blocks of
    :data:`UNIFORM_BLOCK` samples (block: (count, n, N, 3), samples k0..k0+n-1)
    instead of being held until the end.
    """
    from ..engine import CollapseError

    spec = specs_mod.parse_spec(spec_yaml)
    info = ensure_backend(spec, arch)
    if spec.model == "sbm":
        return _run_sbm_task(spec, start, count, info, progress, uniform_sink)
    if hasattr(progress, "compiling"):
        progress.compiling()
    eng = engine_for(spec, count)
    eng.initialize(spec.initial.temperature, spec.initial.placement, spec.seed, replica_offset=start)
    rec = _Recorder(spec, start, count, spec.system.n_particles, spec.system.mass, uniform_sink)
    eng.advance(0.0)  # compiles the event loop outside the timed part (no events change)
    eng.stats.wall_s = 0.0
    incomplete = None
    w0 = time.perf_counter()
    try:
        for k, s in enumerate(eng.sample(rec.grid)):
            rec.record(k, s.position, s.velocity, s.n_collisions, s.n_events, s.virial)
            if progress is not None:
                progress(s.time, int(s.n_collisions.sum()), eng.stats.wall_s)
    except CollapseError as exc:
        incomplete = str(exc)
    return rec.result(time.perf_counter() - w0, info, incomplete,
                      {"event_loop_s": eng.stats.wall_s, "drift_removals": eng.stats.drift_removals})


def tasks_for(spec, distributed: bool) -> list[tuple[int, int]]:
    """(start, count) blocks: the whole ensemble locally, one replica per task on Dask."""
    if distributed:
        return [(r, 1) for r in range(spec.replicas)]
    return [(0, spec.replicas)]


def n_particles(spec) -> int:
    """Particles of an EDMD scene or walkers of an SBM run."""
    return spec.sbm.n_particles if spec.model == "sbm" else spec.system.n_particles


def _run_sbm_task(spec, start, count, info, progress, uniform_sink) -> TaskResult:
    """The SBM model on the same grids and in the same arrays as the EDMD runs.

    temperature holds <v^2>/3 (T/m: walkers have unit mass), n_events the steps taken,
    n_collisions zero.
    """
    from .. import sbm as sbm_mod

    if hasattr(progress, "compiling"):
        progress.compiling()
    sb = spec.sbm
    law = sbm_mod.law_from_spec(sb)
    model = sbm_mod.SBM(count, sb.n_particles, sb.integrator)
    model.start(law, spec.seed, replica_offset=start)
    rec = _Recorder(spec, start, count, sb.n_particles, 1.0, uniform_sink)
    w0 = time.perf_counter()
    loop_s = 0.0
    t_prev = 0.0
    zero = np.zeros(count, np.int64)
    for k, t in enumerate(rec.grid):
        edges = sbm_mod.step_schedule(t_prev, t, sb.dt, sb.dt_growth)
        coef = sbm_mod.step_constants(law, edges[:-1], edges[1:], sb.integrator)
        l0 = time.perf_counter()
        model.run(coef)
        x, v = model.positions(), model.velocities()
        loop_s += time.perf_counter() - l0
        t_prev = t
        rec.record(k, x, v, zero, zero + model.step)
        if progress is not None:
            progress(float(t), int(model.step) * count * sb.n_particles, loop_s)
    return rec.result(time.perf_counter() - w0, info, None,
                      {"event_loop_s": loop_s, "particle_steps": int(model.step) * count * sb.n_particles})
