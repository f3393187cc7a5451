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
    position, velocity: (count, n_time, N, 3) or None (``output.trajectories: none``);
    uniform_position: (count, n_uniform, N, 3) or None (kept only at ``uniform``, when not streamed out).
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
    #: (count, N, n_lengths, n_lags) per-particle delta^2(lag; length) of Eq. 3, accumulated during the
    #: run (engine.tamsd_stream), with its grids in uniform samples; None without a uniform grid
    tamsd_traces: np.ndarray | None = None
    tamsd_lag_steps: np.ndarray | None = None
    tamsd_length_steps: np.ndarray | None = None


def engine_for(spec, replicas: int, **overrides):
    """An EDMD engine for the spec's scene (backend must be initialised), from :mod:`gg_taichi.engine.pool`.

    Only what the spec asks is compiled in: the TC model and the v* rule with
    ``restitution.tc`` / ``v_star``, the collision virial with ``output.invariants``.
    ``overrides``: further :class:`~gg_taichi.engine.EDMD` arguments (a study's
    ``momentum_tolerance=math.inf``, say: no drift removal).
    """
    from ..engine import pool

    box, law, kw = _engine_args(spec, overrides)
    # one compiled engine per configuration in a process: sweep points and specs of one scene share it
    return pool.edmd(box, law, replicas, **kw)


def _engine_args(spec, overrides=None):
    """(Box, law, keyword arguments) of the spec's EDMD."""
    from ..engine import Box, Regularization, restitution_law

    sysm, rest = spec.system, spec.restitution
    box = Box(sysm.n_particles, sysm.box_length, sysm.radius, sysm.mass)
    law = restitution_law(rest.law, value=rest.value, c1=rest.c1, c2=rest.c2)
    kw = dict(regularization=Regularization(tc=rest.tc, v_star=rest.v_star),
              track_virial=_invariants(spec))
    if spec.engine is not None:
        if spec.engine.cell_factor is not None:
            kw["cell_factor"] = spec.engine.cell_factor
        kw["max_event_rate"] = spec.engine.max_events_per_particle_per_time
    return box, law, {**kw, **(overrides or {})}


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


def prepare_backend(spec, arch: str | None = None):
    """:func:`ensure_backend` for a process that holds no Taichi object of its own (the command line,
    between specs and sweep points): Taichi starts afresh (``backend.shutdown``) for another backend, and
    for an EDMD configuration the engine pool has not compiled yet -- a new engine's fields would sit in a
    later SNode tree, which the offline cache never matches, and compile cold (engine.pool)."""
    from .. import backend
    from ..engine import pool

    cur = backend.current()
    if cur is not None:
        want = arch or spec.backend.arch
        other = not (want in ("auto", cur.arch) and cur.precision == spec.backend.precision)
        miss = False
        if spec.model == "edmd" and pool.size() > 0:
            box, law, kw = _engine_args(spec)
            miss = not pool.holds_edmd(box, law, spec.replicas, **kw)
        if other or miss:
            backend.shutdown()
    return ensure_backend(spec, arch)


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


#: uniform-grid samples per sampling block: one launch samples them, then the TAMSD kernel takes them in
#: and, at output.trajectories: uniform, they go to the sink (bounds memory: R x 256 x N x 3 floats)
UNIFORM_BLOCK = 256
#: log-grid samples per sampling block (their positions and velocities are held until the block ends)
LOG_BLOCK = 64


def tamsd_steps(n_uniform: int) -> tuple[np.ndarray, np.ndarray]:
    """(lag steps, length steps) of a run's TAMSD: the analysis's default log-spaced grids in samples
    (:func:`gg_taichi.analysis.tamsd`), fixed before the run since the TAMSD accumulates during it."""
    from ..analysis.tamsd import DEFAULT_LAGS, DEFAULT_LENGTHS, log_spaced_steps

    return log_spaced_steps(n_uniform - 1, DEFAULT_LAGS), log_spaced_steps(n_uniform - 1, DEFAULT_LENGTHS)


class _Recorder:
    """The spec's sampling grids, cut into blocks, and the arrays a task fills; shared by EDMD and SBM.

    ``grid`` merges the log grid (T, MSD, counts, trajectories) and the uniform grid (the TAMSD's
    input); :meth:`blocks` yields the grid in blocks with their :class:`~gg_taichi.engine.edmd.SampleBlock`
    buffers, and :meth:`take` records a filled block: log samples into the log arrays, uniform ones into
    the streaming TAMSD (:class:`~gg_taichi.engine.tamsd_stream.TamsdStream`) and, at
    ``output.trajectories: uniform`` (or ``keep_uniform``), to ``uniform_sink`` or into the result.
    """

    def __init__(self, spec, start: int, count: int, n: int, mass: float, dtype, uniform_sink=None,
                 keep_uniform: bool = False):
        from ..engine import pool

        self.start, self.count, self.mass, self.sink, self.dtype = start, count, mass, uniform_sink, dtype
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
        level = spec.output.trajectories
        self.temperature = np.full((count, nt), np.nan)
        self.msd = np.full((count, nt), np.nan)
        self.n_coll = np.zeros((count, nt), np.int64)
        self.n_ev = np.zeros((count, nt), np.int64)
        keep = level in ("log", "uniform")
        self.pos = np.full((count, nt, n, 3), np.nan) if keep else None
        self.vel = np.full((count, nt, n, 3), np.nan) if keep else None
        self.keep_uniform = self.t_uni is not None and (level == "uniform" or keep_uniform)
        self.upos = (np.full((count, self.t_uni.size, n, 3), np.nan)
                     if self.keep_uniform and uniform_sink is None else None)
        self.stream = None
        if self.t_uni is not None:
            from ..analysis.tamsd import lag_levels, stream_window

            lags, lengths = tamsd_steps(self.t_uni.size)
            # from the whole ensemble, not this task's replicas: any split into tasks gives the same bits
            window = stream_window(spec.replicas * n, lags, np.dtype(dtype).itemsize)
            self.stream = pool.tamsd_stream(count, n, self.t_uni.size, lags, lengths, lag_levels(lags, window),
                                            window, dtype=dtype)
        self.tamsd_s = 0.0  # seconds in the TAMSD kernel
        self.urows = None  # SampleBlock.uniform_rows, allocated by the first block
        self.x0 = None
        self.n_done = 0  # log samples taken
        self.n_grid_done = 0  # grid samples taken
        self.box = None
        if spec.model == "edmd" and _invariants(spec):
            self.box = (spec.system.box_length, spec.system.radius)
            self.min_gap = np.full((count, nt), np.nan)
            self.momentum = np.full((count, nt), np.nan)
            self.compressibility = np.full((count, nt), np.nan)
            self._last = None  # (t, T, virial) at the previous log sample

    def blocks(self):
        """(k0, k1, SampleBlock) over the grid: at most UNIFORM_BLOCK uniform and LOG_BLOCK log samples each,
        the uniform ones in device rows shared by every block."""
        from ..engine import pool
        from ..engine.edmd import SampleBlock

        if self.urows is None:  # the device rows every block's uniform samples go to, one field per shape
            rows = min(UNIFORM_BLOCK, self.t_uni.size) if self.t_uni is not None else 1
            self.urows = pool.uniform_rows(self.count, rows, self.n, self.dtype)
        k0, n = 0, self.grid.size
        cu = np.concatenate([[0], np.cumsum(self.in_uni)])
        cl = np.concatenate([[0], np.cumsum(self.in_log)])
        while k0 < n:
            k1 = min(int(np.searchsorted(cu, cu[k0] + UNIFORM_BLOCK, side="right")) - 1,
                     int(np.searchsorted(cl, cl[k0] + LOG_BLOCK, side="right")) - 1, n)
            k1 = max(k1, k0 + 1)
            sl = slice(k0, k1)
            uslot = np.where(self.in_uni[sl], self.idx_uni[sl] - cu[k0], -1)
            lslot = np.where(self.in_log[sl], self.idx_log[sl] - cl[k0], -1)
            yield k0, k1, SampleBlock.allocate(self.count, self.n, uslot, lslot, self.dtype, upos=self.urows)
            k0 = k1

    def compile(self, block) -> None:
        """Compile the TAMSD kernel for the blocks' rows (or load it from the offline cache) before the timed part."""
        if self.stream is not None:
            self.stream.compile(block.upos)

    def take(self, k0: int, block, n_taken: int | None = None, virial: bool = False) -> None:
        """Record grid samples k0 .. k0 + n_taken - 1 from a filled ``block`` (all of it by default)."""
        n_taken = block.uslot.size if n_taken is None else int(n_taken)
        if n_taken <= 0:
            return
        if self.x0 is None:  # the MSD's origin: the grid's first sample
            k = 0
            self.x0 = (block.lpos[:, block.lslot[k]] if block.lslot[k] >= 0
                       else block.upos.to_numpy()[:, block.uslot[k]]).astype(np.float64)
        for k in range(n_taken):
            row = block.lslot[k]
            if row >= 0:
                self._record_log(self.idx_log[k0 + k], block.lpos[:, row], block.lvel[:, row],
                                 block.lcounts[:, row], block.lvirial[:, row] if virial else None)
        rows = block.uslot[:n_taken]
        nu = int((rows >= 0).sum())
        if nu:
            ku = int(self.idx_uni[k0 + int(np.argmax(rows >= 0))])
            t0 = time.perf_counter()
            self.stream.add(block.upos, nu)
            self.tamsd_s += time.perf_counter() - t0
            if self.keep_uniform:
                x = block.upos.to_numpy()[:, :nu].astype(np.float64)
                if self.sink is not None:
                    self.sink(self.start, ku, x)
                else:
                    self.upos[:, ku:ku + nu] = x
        self.n_grid_done = k0 + n_taken

    def _record_log(self, j, position, velocity, counts, virial) -> None:
        """Log sample j: positions unwrapped (R, N, 3), velocities, counts (R, 3), virial (R,) or None."""
        position = position.astype(np.float64)
        velocity = velocity.astype(np.float64)
        self.temperature[:, j] = self.mass * (velocity**2).sum(-1).mean(-1) / 3.0
        self.msd[:, j] = ((position - self.x0) ** 2).sum(-1).mean(-1)
        self.n_coll[:, j] = counts[:, 0]
        self.n_ev[:, j] = counts[:, 0] + counts[:, 1]
        if self.box is not None:
            self._record_invariants(j, position, velocity, np.asarray(virial, dtype=np.float64))
        if self.pos is not None:
            self.pos[:, j] = position
            self.vel[:, j] = velocity
        self.n_done = j + 1

    def _record_invariants(self, j, position, velocity, virial):
        """Min gap, momentum, and the compressibility Z from the collision virial over (t_prev, t]
        (``theory.kinetic.virial_compressibility``), T the interval's mean."""
        t, T = self.t_log[j], self.temperature[:, j]
        self.min_gap[:, j], self.momentum[:, j] = invariants(position, velocity, *self.box)
        if self._last is not None and t > self._last[0]:
            t0, T0, W0 = self._last
            self.compressibility[:, j] = virial_compressibility(virial - W0, self.n, 0.5 * (T + T0), t - t0)
        self._last = (t, T, virial)

    def result(self, wall_s, info, incomplete=None, extra=None) -> TaskResult:
        inv = ((self.min_gap, self.momentum, self.compressibility) if self.box is not None
               else (None, None, None))
        traces = None
        if self.stream is not None and incomplete is None:
            traces = self.stream.values()
        return TaskResult(start=self.start, count=self.count, temperature=self.temperature, msd=self.msd,
                          n_collisions=self.n_coll, n_events=self.n_ev, position=self.pos,
                          velocity=self.vel, uniform_position=self.upos, wall_s=wall_s, arch=info.arch,
                          precision=info.precision, taichi_version=info.taichi_version,
                          min_gap=inv[0], momentum=inv[1], compressibility=inv[2],
                          incomplete=incomplete, n_done=self.n_done, extra=extra or {},
                          tamsd_traces=traces,
                          tamsd_lag_steps=None if self.stream is None else self.stream.lag_steps,
                          tamsd_length_steps=None if self.stream is None else self.stream.length_steps)


def run_task(spec_yaml: str, start: int, count: int, arch: str | None = None,
             progress=None, uniform_sink=None, keep_uniform: bool = False) -> TaskResult:
    """Run replicas [start, start+count) of the spec given as YAML text.

    Picklable entry point for Dask workers: the spec travels as YAML and each
    worker process initialises its Taichi backend once.  ``progress(t, work, loop_s)`` is
    called after each sampling block, if given, with the work so far (collisions of EDMD,
    particle-steps of the SBM) and the seconds spent in the engine's loop (compile and I/O
    excluded).  Before the first compile it is called once as ``progress.compiling()`` when it
    has that method.  The TAMSD accumulates during the run (``TaskResult.tamsd_traces``); the
    uniform-grid positions are kept only at ``output.trajectories: uniform`` or with
    ``keep_uniform``: streamed to ``uniform_sink(start, k0, block)`` (block: (count, n, N, 3),
    samples k0..k0+n-1) when given, else returned whole.
    """
    from ..engine import CollapseError

    spec = specs_mod.parse_spec(spec_yaml)
    info = ensure_backend(spec, arch)
    dtype = np.float64 if info.precision == "f64" else np.float32
    if spec.model == "sbm":
        return _run_sbm_task(spec, start, count, info, dtype, progress, uniform_sink, keep_uniform)
    if hasattr(progress, "compiling"):
        progress.compiling()
    eng = engine_for(spec, count)
    eng.initialize(spec.initial.temperature, spec.initial.placement, spec.seed, replica_offset=start)
    rec = _Recorder(spec, start, count, spec.system.n_particles, spec.system.mass, dtype, uniform_sink,
                    keep_uniform)
    c0 = time.perf_counter()  # compile (or load from the offline cache) outside the timed part
    first = next(rec.blocks())[2]
    eng.advance_samples(rec.grid[:0], first)  # no sample time: no event changes (nor the rebuild's predictions:
    # the first block makes them, in the event loop's time)
    rec.compile(first)
    eng.stats.wall_s = 0.0
    incomplete = None
    w0 = time.perf_counter()
    for k0, k1, block in rec.blocks():
        try:
            eng.advance_samples(rec.grid[k0:k1], block)
        except CollapseError as exc:  # the samples every replica reached are kept
            incomplete = str(exc)
            rec.take(k0, block, int(eng.next_sample.to_numpy().min()), virial=eng.track_virial)
            break
        rec.take(k0, block, virial=eng.track_virial)
        if progress is not None and getattr(progress, "enabled", True):  # a device read only for a shown line
            progress(float(rec.grid[k1 - 1]), int(eng.st.n_coll.to_numpy().sum()), eng.stats.wall_s)
    wall = time.perf_counter() - w0
    return rec.result(wall, info, incomplete,
                      {"event_loop_s": eng.stats.wall_s, "drift_removals": eng.stats.drift_removals,
                       "compile_s": w0 - c0, "tamsd_s": rec.tamsd_s,
                       "record_s": wall - eng.stats.wall_s - rec.tamsd_s})


def tasks_for(spec, distributed: bool) -> list[tuple[int, int]]:
    """(start, count) blocks: the whole ensemble locally, one replica per task on Dask."""
    if distributed:
        return [(r, 1) for r in range(spec.replicas)]
    return [(0, spec.replicas)]


def n_particles(spec) -> int:
    """Particles of an EDMD scene or walkers of an SBM run."""
    return spec.sbm.n_particles if spec.model == "sbm" else spec.system.n_particles


def _run_sbm_task(spec, start, count, info, dtype, progress, uniform_sink, keep_uniform) -> TaskResult:
    """The SBM model on the same grids and in the same arrays as the EDMD runs.

    temperature holds <v^2>/3 (T/m: walkers have unit mass), n_events the steps taken,
    n_collisions zero.  Each block of samples is one launch (:meth:`SBM.run_samples`).
    """
    from .. import sbm as sbm_mod

    if hasattr(progress, "compiling"):
        progress.compiling()
    sb = spec.sbm
    law = sbm_mod.law_from_spec(sb)
    model = sbm_mod.SBM(count, sb.n_particles, sb.integrator)
    model.start(law, spec.seed, replica_offset=start)
    rec = _Recorder(spec, start, count, sb.n_particles, 1.0, dtype, uniform_sink, keep_uniform)
    c0 = time.perf_counter()  # compile outside the timed part: a block of no sample, no step
    first = next(rec.blocks())[2]
    model.run_samples(np.zeros((0, 6)), np.zeros(0, np.int32), first)
    rec.compile(first)
    w0 = time.perf_counter()
    loop_s = 0.0
    t_prev = 0.0
    for k0, k1, block in rec.blocks():
        coefs, ends = [], []
        for t in rec.grid[k0:k1]:  # constants per output interval, as one launch per sample had them:
            # the numeric transition's reductions depend on the batch's size, and the datasets keep their bits
            e = sbm_mod.step_schedule(t_prev, t, sb.dt, sb.dt_growth)
            coefs.append(sbm_mod.step_constants(law, e[:-1], e[1:], sb.integrator))
            ends.append(len(e) - 1)
            t_prev = t
        coef = np.concatenate(coefs)
        step0 = model.step
        l0 = time.perf_counter()
        model.run_samples(coef, np.cumsum(ends), block)
        loop_s += time.perf_counter() - l0
        n_steps = np.cumsum(ends) + step0
        for k in range(k1 - k0):
            row = block.lslot[k]
            if row >= 0:
                block.lcounts[:, row, 0] = 0
                block.lcounts[:, row, 1] = n_steps[k]  # events = steps taken
        rec.take(k0, block)
        if progress is not None:
            progress(float(rec.grid[k1 - 1]), int(model.step) * count * sb.n_particles, loop_s)
    wall = time.perf_counter() - w0
    return rec.result(wall, info, None,
                      {"event_loop_s": loop_s, "particle_steps": int(model.step) * count * sb.n_particles,
                       "compile_s": w0 - c0, "tamsd_s": rec.tamsd_s, "record_s": wall - loop_s - rec.tamsd_s})
