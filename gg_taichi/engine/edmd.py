"""The event loop and the Python API of the event-driven engine.

Design (issue 2): one compiled kernel runs the whole event loop; its outermost
loop is over replicas, so CPU threads (and GPU threads) each advance whole
boxes while the loop inside is serial and exact.  Per replica:

1. pop the particle with the earliest predicted event from the heap;
2. a collision whose partner has collided since the prediction is stale: the
   particle is simply re-predicted (stale events are invalidated by the
   per-particle collision counter, never searched for);
3. otherwise the event is carried out -- a binary collision (both partners
   advanced to the contact time, normal relative velocity reversed and scaled
   by eps) or a cell crossing (list update, wrap and image count) -- and only
   the particles it touched are re-predicted.

Python only starts the loop, asks for samples and stops it: ``advance`` runs
until every replica has no event before the target time, then ``snapshot``
reads positions at that time without changing the event sequence.

This module holds the Python API and the kernels' orchestration (the loops over
replicas and particles, and what runs in which launch); each step is a ``ti.func``
over the state in the module of its concept: ``prediction`` (the cell scan, stale
predictions), ``collision`` (the restitution and its rules), ``cells`` (crossings),
``scheduling`` (the heap), ``placement`` (the initial state) and ``sampling``
(snapshots, the momentum drift).
"""


import math
import os
import time
from dataclasses import dataclass

import numpy as np

from .. import backend
from ..backend import ti
from ..theory.geometry import number_density, volume_fraction
from . import cells, collision, placement, prediction, rng, sampling
from .cells import CellGrid
from .collision import CollisionRules, EventLog
from .placement import PlacementError, fcc_positions
from .restitution import N_PARAMS, ConstantRestitution, Regularization, law_parameters
from .sampling import MOMENTUM_TOLERANCE
from .state import FieldTrees, State

__all__ = ["EDMD", "Box", "Sample", "SampleBlock", "RunStats", "CollapseError", "EventLoopFailure", "PlacementError",
           "fcc_positions", "COLLAPSE_REMEDY", "DEFAULT_CELL_FACTOR", "MOMENTUM_TOLERANCE"]

#: cell edge in sphere diameters; chosen by ``make bench`` (docs/performance.md)
DEFAULT_CELL_FACTOR = 1.0

#: below this many particles (all replicas), samples are written by a serial loop
SERIAL_OUTPUT_SIZE = 1 << 16


class CollapseError(RuntimeError):
    """The event rate diverged (inelastic collapse) or simulated time stalled."""


class EventLoopFailure(backend.BackendError):
    """The event loop carried out no event at all where it had events to do: the backend
    runs the kernel wrongly (a broken driver or kernel), not a physical stop."""


#: the remedy every collapse message names
COLLAPSE_REMEDY = ("regularise the collisions with restitution.tc (TC model) or restitution.v_star "
                   "(elastic below an impact speed), or lower the volume fraction")


@dataclass(frozen=True)
class Box:
    """N hard spheres of radius a and mass m in a periodic cube of edge L (3D)."""

    n_particles: int
    box_length: float
    radius: float = 1.0
    mass: float = 1.0

    def __post_init__(self):
        if self.n_particles < 1:
            raise ValueError("system.n_particles must be >= 1")
        if self.radius <= 0:
            raise ValueError("system.radius must be > 0")
        if self.mass <= 0:
            raise ValueError("system.mass must be > 0")
        if self.box_length <= 2 * self.radius:
            raise ValueError("system.box_length must exceed the sphere diameter 2 * radius")

    @property
    def volume_fraction(self) -> float:
        """phi = N (4/3) pi a^3 / L^3 (``theory.geometry``)."""
        return volume_fraction(self.n_particles, self.box_length, self.radius)

    @property
    def number_density(self) -> float:
        """N / L^3 [1 / length^3] (``theory.geometry``)."""
        return number_density(self.n_particles, self.box_length)


@dataclass
class Sample:
    """State of all replicas at one time.

    position: (R, N, 3) unwrapped positions [length]; velocity: (R, N, 3);
    n_collisions, n_crossings, n_events: (R,) counts since the start;
    virial: (R,) sum of r_ij . dp over collisions (None unless tracked).
    """

    time: float
    position: np.ndarray
    velocity: np.ndarray
    n_collisions: np.ndarray
    n_crossings: np.ndarray
    n_stale: np.ndarray
    virial: np.ndarray | None = None

    @property
    def n_events(self) -> np.ndarray:
        return self.n_collisions + self.n_crossings


@dataclass
class SampleBlock:
    """The arrays one :meth:`EDMD.advance_samples` launch writes, for B sample times.

    uslot, lslot: (B,) int32, each time's row in ``upos`` and in the log arrays, or -1;
    upos: a Taichi vector field (R, Bu, N) of unwrapped positions [length], on the device (the
    streaming TAMSD reads it there; ``upos.to_numpy()`` gives (R, Bu, N, 3)), reused block after
    block (:meth:`uniform_rows`); lpos, lvel: (R, Bl, N, 3) host arrays; lcounts: (R, Bl, 3) int64
    (collisions, crossings, stale events); lvirial: (R, Bl). All in the working precision (an f32
    run holds no f64).
    """

    uslot: np.ndarray
    lslot: np.ndarray
    upos: object
    lpos: np.ndarray
    lvel: np.ndarray
    lcounts: np.ndarray
    lvirial: np.ndarray

    @staticmethod
    def uniform_rows(replicas: int, rows: int, n_particles: int, dtype):
        """The device field (R, rows, N) of 3-vectors that blocks of up to ``rows`` uniform samples fill."""
        fp = ti.f64 if np.dtype(dtype) == np.float64 else ti.f32
        return ti.Vector.field(3, fp, (int(replicas), max(int(rows), 1), int(n_particles)))

    @classmethod
    def allocate(cls, replicas: int, n_particles: int, uslot, lslot, dtype, upos=None) -> "SampleBlock":
        """Host buffers sized for the log rows the slots name (one row at least: no empty kernel argument);
        ``upos``: the device field of :meth:`uniform_rows`; None: :func:`.pool.uniform_rows` of this shape, the
        rows every block of that shape shares (a new field would compile the event loop again: it is a
        template argument)."""
        uslot = np.ascontiguousarray(uslot, dtype=np.int32)
        lslot = np.ascontiguousarray(lslot, dtype=np.int32)
        nu, nl = max(int(uslot.max(initial=-1)) + 1, 1), max(int(lslot.max(initial=-1)) + 1, 1)
        R, N = int(replicas), int(n_particles)
        if upos is None:
            from . import pool

            upos = pool.uniform_rows(R, nu, N, dtype)
        elif upos.shape[1] < nu:
            raise ValueError(f"the uniform rows hold {upos.shape[1]} samples; this block has {nu}")
        return cls(uslot, lslot, upos, np.zeros((R, nl, N, 3), dtype), np.zeros((R, nl, N, 3), dtype),
                   np.zeros((R, nl, 3), np.int64), np.zeros((R, nl), dtype))


@dataclass
class RunStats:
    """Wall time of the event loop and kernel launches of everything ``advance`` did so far."""

    wall_s: float = 0.0
    calls: int = 0
    drift_removals: int = 0  # replicas whose round-off momentum drift was removed


@ti.data_oriented
class EDMD:
    """Event-driven MD of R replicas of a :class:`Box` with a restitution law.

    Parameters
    ----------
    box: the system (N, L, a, m).
    law: :class:`ConstantRestitution` or :class:`ViscoelasticRestitution`.
    replicas: R independent boxes advanced by the same kernel launch.
    cell_factor: cell edge >= cell_factor * 2a (>= 1; larger cells mean fewer
      crossings but more pairs to test).
    record_events: keep the first K collisions of each replica after each
      :meth:`set_state` (time, pair, post-collision velocities) -- a test aid,
      compiled in only when K > 0.
    track_virial: accumulate the collision virial for the pressure.
    regularization: :class:`Regularization` (TC model, v*), off by default.
    max_event_rate: stop with :class:`CollapseError` when a replica carries out
      more events (collisions + crossings) per particle per unit time than this.
    momentum_tolerance: at each :meth:`sample`, a replica whose mean velocity
      has drifted from its start by more than this times its thermal speed
      (round-off of many collisions, which dominates once the gas has cooled by
      ~1e-30) gets the drift removed -- a Galilean shift, invisible to the
      relative motion (:mod:`.sampling`).  None: the precision's default,
      ``MOMENTUM_TOLERANCE`` (1e4 ulp); ``math.inf``: never.

    One instance per configuration: Taichi compiles kernels per instance.
    Call :func:`gg_taichi.backend.init` first to choose arch/precision
    (otherwise CPU/f64 is started).
    """

    def __init__(self, box: Box, law=None, replicas: int = 1, cell_factor: float = DEFAULT_CELL_FACTOR,
                 record_events: int = 0, track_virial: bool = False,
                 regularization: Regularization | None = None, max_event_rate: float | None = None,
                 momentum_tolerance: float | None = None):
        self.info = backend.ensure()
        self.box = box
        self.law = law if law is not None else ConstantRestitution(1.0)
        self.R = int(replicas)
        if self.R < 1:
            raise ValueError("replicas must be >= 1")
        self.grid = CellGrid.for_box(box.box_length, box.radius, cell_factor)
        self.fp = self.info.fp
        self.tiny = self.grid.tiny
        self.track_virial = bool(track_virial)
        self.reg = regularization if regularization is not None else Regularization()
        self._tc_model = self.reg.tc is not None  # compile-time flags (ti.static)
        self._v_star_rule = self.reg.v_star is not None
        self.max_event_rate = max_event_rate
        self.momentum_tolerance = sampling.momentum_tolerance(self.info.precision, momentum_tolerance)
        N, M = box.n_particles, self.grid.cells_per_side
        # the scan gathers the occupied cells first while the state sits in a CPU core's cache
        # (prediction.predict; a remedy for the CPU's branch predictor, so not on GPUs)
        self._gather = self.info.arch == "cpu" and N <= prediction.GATHER_MAX_N
        self.st = State(self.R, N, M, self.fp, self.tiny, tc_model=self._tc_model, gather=self._gather,
                        records=self.info.arch == "cpu", box_length=float(box.box_length),
                        width=float(self.grid.width), sigma2=float((2 * box.radius) ** 2), mass=box.mass)
        self.rules = CollisionRules(kind=self.law.kind, v_star=self._v_star_rule, tc=self._tc_model,
                                    virial=self.track_virial, log=int(record_events))
        T = FieldTrees(separate=not self.st.records)  # SPIR-V: aligned trees (state.py)
        self.attempts = T.field(ti.i64, self.R)  # placement draws so far
        self.popped = T.field(ti.i64, self.R)  # events popped by the last _advance
        self.t_begin = T.field(self.fp, self.R)  # t_now when _advance last started
        self.log = EventLog(T, self.R, record_events, self.fp)
        self.done = T.field(ti.i32, self.R)
        self.jammed = T.field(ti.i32, self.R)  # 1: the replica's random placement jammed
        self.next_sample = T.field(ti.i32, self.R)  # the block's next sample (_advance_samples)
        self.drift_state = T.field(ti.i32, self.R)  # _advance_samples: 1 drifted (host removes it), 2 removed
        # particles 0..predicted[r]-1 have their events predicted since the last rebuild or drift removal; the
        # event loops predict the rest, in index order, before their next event (_carry_out's one call site of
        # predict: the rebuild kernel without a copy of the cell scan, issue 19)
        self.predicted = T.field(ti.i32, self.R)
        T.finalize()
        self._np_fp = np.float64 if self.fp == ti.f64 else np.float32  # host arrays the kernels see
        # the law's parameters reach st.law_p, and the mean velocity each replica should keep st.v_drift, with
        # the rebuild of initialize() or set_state() (_rebuild): only the host sets them
        self._v_drift = np.zeros((self.R, 3))
        self._N = N
        # Taichi's CPU backend hands each thread blocks of >= 512 iterations of a
        # parallel loop (adaptive block_dim), so 64 replicas would all land on one
        # thread: on the CPU each replica owns 512 iterations, 511 of them empty.
        # A parallel loop costs ~100 us of thread-pool dispatch per launch on the CPU
        # backend (a serial one ~25 us); sampling launches two kernels per sample, so
        # loops that cannot use a second thread are compiled serial (issue 8).
        cpu = self.info.arch == "cpu"
        threads = (self.info.threads or os.cpu_count() or 1) if cpu else 0
        self._serial = cpu and (threads == 1 or self.R == 1)  # the loops over replicas
        self._serial_out = cpu and (threads == 1 or self.R * N < SERIAL_OUTPUT_SIZE)  # over particles
        self._pad = 512 if cpu and not self._serial else 1
        # Work per launch where the backend caps the loop iterations of an invocation
        # (lavapipe: 65535 in all, then every loop exits silently; BackendInfo.loop_limit):
        # a prediction runs < ~400 iterations (27 cells of <= 8 spheres, heap sifts), an
        # event two predictions, a placement attempt < ~300
        limit = self.info.loop_limit
        self._predict_chunk = N if limit is None else max(1, limit // 800)
        self._place_chunk = N if limit is None else max(1, limit // 1200)
        self._event_chunk = None if limit is None else max(1, limit // 1600)
        self.stats = RunStats()
        self._initialised = False
        # >= every replica's t_now (the latest start or stop time asked for): a sampling time at or after it needs
        # no device read to be checked (a read is a kernel of Taichi's own, compiled and loaded at every start)
        self._t_bound = 0.0
        self._huge = False  # huge pages asked for (large states only, once)

    # ------------------------------------------------------------------ kernels
    @ti.kernel
    def _advance(self, t_stop: float, max_events: ti.i64) -> ti.i32:
        """Events up to t_stop, at most max_events per replica; returns replicas not done."""
        unfinished = 0
        ti.loop_config(serialize=ti.static(self._serial))
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            n = ti.i64(0)
            k = self.predicted[r]
            self.done[r] = 0
            self.t_begin[r] = self.st.t_now[r]
            while n < max_events:
                i = self.st.heap[r, 0]
                t = self.st.heap_t[r, 0]
                predicting = k < ti.static(self._N)
                if predicting:  # a rebuild's predictions first: not events (no budget, no time)
                    i = k
                    k += 1
                elif t > t_stop:
                    self.done[r] = 1
                    break
                else:
                    n += 1
                self._carry_out(r, i, t, predicting)
            self.predicted[r] = k
            self.popped[r] = n
            unfinished += 1 - self.done[r]
        return unfinished

    @ti.func
    def _carry_out(self, r, i, t, predicting):
        """Replica r's event of particle i at t (the heap's top): a crossing, a stale prediction renewed or a
        collision, then the particles it touched re-predicted; the one body of both event-loop kernels.
        predicting: no event, particle i's first prediction after a rebuild or a drift removal (full scan at
        t_now; the heap updated, as every prediction updates it)."""
        face = -1
        second = -1  # the other particle to re-predict, if any
        if not predicting:
            self.st.t_now[r] = t
            face = self.st.ev_x[r, i]
            if face >= 0:
                cells.cross(self.st, r, i, face, t)
            else:
                j = self.st.ev_j[r, i]
                if prediction.stale(self.st, r, i, j):
                    self.st.n_stale[r] = self.st.n_stale[r] + 1
                else:
                    collision.collide(self.st, self.rules, self.log, r, i, j, t)
                    second = j
        # one call site of predict keeps the kernels small (compile time)
        for q in range(2):
            p = i if q == 0 else second
            if p >= 0:
                prediction.predict(self.st, r, p, face if q == 0 else -1)

    @ti.kernel
    def _advance_samples(self, times: ti.types.ndarray(ndim=1), n_times: ti.i32, fresh: ti.i32,
                         max_events: ti.i64, tolerance: float,
                         upos: ti.template(), uslot: ti.types.ndarray(dtype=ti.i32, ndim=1),
                         lpos: ti.types.ndarray(ndim=4), lvel: ti.types.ndarray(ndim=4),
                         lcounts: ti.types.ndarray(dtype=ti.i64, ndim=3), lvirial: ti.types.ndarray(ndim=2),
                         lslot: ti.types.ndarray(dtype=ti.i32, ndim=1)) -> ti.i32:
        """The event loop through a block of sample times, each sample written where it falls.

        Per replica, as :meth:`_advance` does for one t_stop, but at each times[b] (sorted) the
        state is sampled before the next event: the drift check of :meth:`_drifted` (in the
        working precision; a replica that drifted stops there with drift_state 1, the host removes
        the drift with the kernels :meth:`sample` uses and relaunches, so the removal stays out of
        this kernel), then, with uslot[b] >= 0, the unwrapped positions into
        upos[r, uslot[b]] and, with lslot[b] >= 0, positions, velocities, counts (collisions,
        crossings, stale) and virial into lpos/lvel/lcounts/lvirial[r, lslot[b]].  At most
        max_events events per replica per launch; the next launch (fresh = 0) goes on where it
        stopped.  Returns the replicas that have not reached the block's end.
        """
        unfinished = 0
        ti.loop_config(serialize=ti.static(self._serial))
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            if fresh != 0:
                self.next_sample[r] = 0
                self.drift_state[r] = 0
            n = ti.i64(0)
            k = self.predicted[r]
            b = self.next_sample[r]
            self.t_begin[r] = self.st.t_now[r]
            while b < n_times and n < max_events:
                t_stop = ti.cast(times[b], self.fp)
                i = self.st.heap[r, 0]
                t = self.st.heap_t[r, 0]
                predicting = k < ti.static(self._N)
                if predicting:  # a rebuild's predictions first: not events (no budget, no time)
                    i = k
                    k += 1
                elif t > t_stop:  # no event before the sample: take it
                    if self._drifted_at(r, b, t_stop, tolerance, upos, uslot):
                        self.drift_state[r] = 1  # the host removes the drift, then the sample is taken
                        break
                    self._write_sample(r, b, t_stop, upos, uslot, lpos, lvel, lcounts, lvirial, lslot)
                    self.drift_state[r] = 0
                    b += 1
                    continue
                else:
                    n += 1
                self._carry_out(r, i, t, predicting)
            self.predicted[r] = k
            self.next_sample[r] = b
            self.done[r] = 1 if b >= n_times else 0
            self.popped[r] = n
            unfinished += 1 - self.done[r]
        return unfinished

    @ti.func
    def _drifted_at(self, r, b, t, tolerance, upos: ti.template(), uslot: ti.template()) -> ti.i32:
        """1 when replica r's mean velocity has drifted beyond the tolerance (sampling.drifted_replicas'
        test, in the working precision) and its drift was not just removed (drift_state 2).  In f64 at a
        uniform sample, the sums ride on the pass that writes the positions (they do not change when the
        drift is removed: every particle is moved to t first); f32 sums by blocks, in a pass of their own."""
        out = 0
        if ti.static(self.momentum_tolerance < math.inf and self._N > 1):
            if self.drift_state[r] != 2:
                sv = ti.Vector([0.0, 0.0, 0.0], dt=self.fp)
                sv2 = ti.cast(0.0, self.fp)
                if ti.static(self.fp == ti.f64) and uslot[b] >= 0:
                    u = uslot[b]
                    for i in range(self._N):  # velocity_sums' order (one block in f64)
                        v = self.st.vel[r, i] - ti.Vector([0.0, 0.0, 0.0], dt=self.fp)
                        upos[r, u, i] = sampling.unwrapped_position(self.st, r, i, t)
                        sv += v
                        sv2 += v.dot(v)
                else:
                    sv, sv2 = sampling.velocity_sums(self.st, r, ti.Vector([0.0, 0.0, 0.0], dt=self.fp))
                mean = sv / self._N
                drift = mean - self.st.v_drift[r]
                v_th = ti.sqrt(ti.max(sv2 / self._N - mean.dot(mean), 0.0))
                if ti.sqrt(drift.dot(drift)) > tolerance * v_th:
                    out = 1
        return out

    @ti.func
    def _write_sample(self, r, b, t, upos: ti.template(), uslot: ti.template(), lpos: ti.template(),
                      lvel: ti.template(), lcounts: ti.template(), lvirial: ti.template(), lslot: ti.template()):
        """Replica r's sample b at t (every event <= t done) into the block's rows."""
        u = uslot[b]
        # into a field on the device: the TAMSD kernel reads it there (3x the speed of an array); f64 with the
        # drift check wrote them already (_drifted_at), except right after a removal (the same values)
        written = ti.static(self.fp == ti.f64 and self.momentum_tolerance < math.inf and self._N > 1)
        if u >= 0 and (not written or self.drift_state[r] == 2):
            for i in range(self._N):
                upos[r, u, i] = sampling.unwrapped_position(self.st, r, i, t)
        k = lslot[b]
        if k >= 0:
            for i in range(self._N):
                sampling.write_position(self.st, lpos, r, k, i, t)
                v = self.st.vel[r, i]
                for d in ti.static(range(3)):
                    lvel[r, k, i, d] = v[d]
            lcounts[r, k, 0] = self.st.n_coll[r]
            lcounts[r, k, 1] = self.st.n_cross[r]
            lcounts[r, k, 2] = self.st.n_stale[r]
            lvirial[r, k] = self.st.virial[r]

    def _rebuild(self):
        """The host's values in (the law's parameters, each replica's mean velocity to keep), counters cleared,
        cells and identity heaps from pos/vel, all particles at t_now, and every particle's prediction pending:
        the event loops predict them, in index order, before their first event (each prediction updates the
        heap, so the heap is whole once they are done; the same pops, so the same bits, as a heap built after
        the predictions).

        One launch (:meth:`_rebuild_lists`): each kernel compiled apart costs Taichi's AST transform and the
        machine code of a module of its own at every start, and a copy of the cell scan in a kernel of its own
        costs its compile again (issue 19). Where the backend caps the loop iterations of an invocation
        (``BackendInfo.loop_limit``: lavapipe ends every loop of an invocation after 65535 in all) the host
        predicts in ranges instead (:meth:`_predict_pending`)."""
        host = (np.ascontiguousarray(law_parameters(self.law, self.reg), dtype=self._np_fp),
                np.ascontiguousarray(self._v_drift, dtype=self._np_fp))
        self._rebuild_lists(self._N, self.st.M ** 3, *host)
        self._predict_pending(np.ones(self.R, np.int32))

    def _predict_pending(self, which: np.ndarray) -> None:
        """Where the backend caps the loop iterations of an invocation: the pending predictions of the replicas
        with which[r] = 1 (after a rebuild or a drift removal, all of them), in launches of ``_predict_chunk``
        particles, in index order, as the event loops would make them. Elsewhere nothing: the event loops make
        them, and the cell scan is compiled into no other kernel."""
        if self.info.loop_limit is None:
            return
        for lo in range(0, self._N, self._predict_chunk):
            self._predict_range(lo, min(lo + self._predict_chunk, self._N), which)

    @ti.kernel
    def _rebuild_lists(self, n: ti.i32, n_cells: ti.i32, law_p: ti.types.ndarray(ndim=1),
                       v_drift: ti.types.ndarray(ndim=2)):
        """A rebuild, each step its own top-level loop: the host's values in (``law_p`` (N_PARAMS,), the law's
        parameters; ``v_drift`` (R, 3), each replica's mean velocity to keep: they ride on this launch, since a
        ``from_numpy`` is a kernel of Taichi's own to compile and load at every start), counters cleared, cell
        lists from the positions, identity heaps keyed INF, no prediction made (``predicted`` = 0).

        n = N and n_cells = M^3 are arguments, not constants: a compile-time trip count lets LLVM unroll the list
        insertion, which doubled the lists' compile and first launch (issue 19)."""
        M = ti.static(self.st.M)
        for k in range(law_p.shape[0]):
            self.st.law_p[k] = ti.cast(law_p[k], self.fp)
        for r in range(self.R):
            for d in ti.static(range(3)):
                self.st.v_drift[r][d] = ti.cast(v_drift[r, d], self.fp)
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            self.st.n_coll[r] = 0
            self.st.n_cross[r] = 0
            self.st.n_stale[r] = 0
            self.st.virial[r] = 0.0
            self.log.log_n[r] = 0
            self.predicted[r] = 0
            cells.cells_clear(self.st, r, n_cells)
            for i in range(n):
                self.st.tp[r, i] = self.st.t_now[r]
                self.st.count[r, i] = 0
                cc = cells.cell_of_position(self.st.pos[r, i], ti.static(self.st.width), M)
                cells.cell_insert(self.st, r, i, cells.cell_linear(cc, M))
                self.st.hpos[r, i] = i
                self.st.heap[r, i] = i
                self.st.heap_t[r, i] = prediction.INF
                self.st.ev_t[r, i] = prediction.INF
            for i in range(n):
                self.st.ev_j[r, i] = -1
                if ti.static(self.st.tc_model):
                    self.st.t_last[r, i] = -prediction.INF

    @ti.kernel
    def _predict_range(self, lo: ti.i32, hi: ti.i32, which: ti.types.ndarray()):
        """Full predictions of particles lo..hi-1 of the replicas with which[r] = 1 (the next pending ones:
        ``predicted`` = lo), for a backend that caps an invocation's loop iterations (:meth:`_predict_pending`)."""
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            if which[r] != 0:
                for i in range(lo, hi):
                    prediction.predict(self.st, r, i, -1)
                self.predicted[r] = hi

    @ti.kernel
    def _load(self, pos: ti.types.ndarray(), vel: ti.types.ndarray(), t0: float):
        """Set wrapped positions, images and velocities at time t0."""
        L = ti.static(self.st.box_length)
        for r, i in ti.ndrange(self.R, self._N):
            for d in ti.static(range(3)):
                x = ti.cast(pos[r, i, d], self.fp)
                k = ti.floor(x / L)
                xw = x - k * L
                if xw >= L:  # round-off at the upper face
                    xw -= L
                    k += 1
                self.st.pos[r, i][d] = xw
                self.st.img[r, i][d] = ti.cast(k, ti.i32)
                self.st.vel[r, i][d] = ti.cast(vel[r, i, d], self.fp)
        for r in range(self.R):
            self.st.t_now[r] = t0

    @ti.kernel
    def _place(self, seed_lo: ti.u32, seed_hi: ti.u32, offset: ti.i32, max_attempts: ti.i64,
               i0: ti.i32, i1: ti.i32, n_cells: ti.i32):
        """Random sequential addition of particles i0..i1-1 in every replica
        (:func:`placement.place_random`)."""
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            placement.place_random(self.st, self.attempts, self.jammed, r, seed_lo, seed_hi, offset,
                                   max_attempts, i0, i1, n_cells)

    @ti.kernel
    def _start(self, seed_lo: ti.u32, seed_hi: ti.u32, offset: ti.i32, temperature: float,
               remove_drift: ti.i32) -> ti.i32:
        """Gaussian velocities keyed by (seed, replica, particle), zero momentum and exactly
        T0, after the positions (:meth:`_place`, or loaded).  Returns the number of replicas
        whose placement jammed."""
        for r, i in ti.ndrange(self.R, self._N):
            placement.draw_velocity(self.st, r, i, seed_lo, seed_hi, offset)
        for r in range(self.R):  # serial sums per replica: reproducible bits
            placement.thermalize(self.st, r, temperature, remove_drift)
        failed = 0
        for r in range(self.R):  # the reduction at the top level of its own loop (see above)
            failed += self.jammed[r]
        return failed

    @ti.kernel
    def _remove_drift(self, t: float, which: ti.types.ndarray()):
        """Replicas with which[r] = 1: every particle moved to t, the mean velocity's
        drift from ``v_drift`` subtracted (serial sum) and every prediction pending again."""
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            if which[r] == 0:
                continue
            sampling.remove_drift(self.st, r, t)
            self.predicted[r] = 0  # every event predicted again, by the next event loop (or _predict_pending)

    @ti.kernel
    def _snapshot(self, t: float, pos: ti.types.ndarray(ndim=3), vel: ti.types.ndarray(ndim=3),
                  counts: ti.types.ndarray(dtype=ti.i64, ndim=2), virial: ti.types.ndarray(ndim=1),
                  moments: ti.types.ndarray(ndim=2)):
        """Everything a :class:`Sample` holds, written straight into NumPy arrays (of the
        working precision: an f32 run holds no f64) -- one launch per sample instead of one
        per field (each ``to_numpy`` is a launch).  moments[r] = (sum of v, sum of |v|^2),
        serial per replica (same bits every run)."""
        ti.loop_config(serialize=ti.static(self._serial_out))
        for r, i in ti.ndrange(self.R, self._N):
            sampling.write_particle(self.st, pos, vel, r, i, t)
        ti.loop_config(serialize=ti.static(self._serial_out))
        for r in range(self.R):
            sampling.write_replica(self.st, counts, virial, moments, r)

    # ------------------------------------------------------------------ Python API
    def configure(self, law, regularization: Regularization | None = None,
                  max_event_rate: float | None = None) -> None:
        """Another scene's runtime values on this compiled engine (:mod:`.pool`): the law's parameters
        and the regularisation's tc and v* (``law_p``) and the host's event-rate bound.  The law's kind
        and which rules are on are compiled in, so they must be this engine's.  Call :meth:`initialize`
        or :meth:`set_state` next: the run's counters and timers start again."""
        reg = regularization if regularization is not None else Regularization()
        if law.kind != self.law.kind or (reg.tc is None) != (self.reg.tc is None) or (
                reg.v_star is None) != (self.reg.v_star is None):
            raise ValueError("configure: the restitution law's kind and the tc and v* rules are compiled in; "
                             "build another EDMD for them")
        self.law, self.reg, self.max_event_rate = law, reg, max_event_rate  # into law_p at the next rebuild
        self.stats = RunStats()
        self._initialised = False

    def initialize(self, temperature: float = 1.0, placement: str = "random", seed: int = 0,
                   replica_offset: int = 0, max_attempts_per_particle: int = 10_000) -> None:
        """Non-overlapping start, Maxwellian velocities at exactly T0 = m<v^2>/3, t = 0.

        placement: ``random`` (random sequential addition; raises
        :class:`PlacementError` if it jams) or ``lattice`` (fcc sites, a random
        subset when N is not 4 k^3).  Draws are keyed by (seed, replica, ...),
        so each replica differs and a rerun gives the same bits; replica r of
        this engine is replica ``replica_offset + r`` of the ensemble, so an
        ensemble split over tasks gives the bits of one run.
        """
        lo, hi = rng.split_seed(seed)
        if placement == "lattice":
            pos = np.stack([fcc_positions(self.box, seed, replica_offset + r) for r in range(self.R)])
            pos = pos.astype(self._np_fp)
            self._load(pos, np.zeros_like(pos), 0.0)
        elif placement != "random":
            raise ValueError(f"initial.placement: unknown {placement!r}; use random or lattice")
        if placement == "random":
            for i0 in range(0, self._N, self._place_chunk):
                self._place(lo, hi, int(replica_offset), int(max_attempts_per_particle) * self._N, i0,
                            min(i0 + self._place_chunk, self._N), self.st.M ** 3)
        else:
            self.jammed.fill(0)
        failed = self._start(lo, hi, int(replica_offset), float(temperature), int(self._N > 1))
        if failed:
            raise PlacementError(
                f"random placement jammed at volume fraction {self.box.volume_fraction:.3f}; "
                "use initial.placement: lattice")
        # the momentum the start means to have: zero (round-off of the start is drift too)
        self._set_v_drift(np.zeros((self.R, 3)))
        self._rebuild()
        self._t_bound = 0.0
        self._initialised = True
        self._huge_pages()

    def _set_v_drift(self, v_drift: np.ndarray) -> None:
        """(R, 3) mean velocity each replica should keep: on the host for the drift check (a device read is a
        kernel launch), and on the device for the drift removal from the next rebuild (:meth:`_rebuild`) on."""
        self._v_drift = np.asarray(v_drift, dtype=np.float64)

    def _huge_pages(self) -> None:
        """Large states: map the field memory with huge pages (speed only; see backend)."""
        if not self._huge and self.info.arch == "cpu" and self.R * self._N * self.bytes_per_particle > (64 << 20):
            self._huge = True
            backend.advise_huge_pages()

    def set_state(self, position: np.ndarray, velocity: np.ndarray, t: float = 0.0) -> None:
        """Start all replicas from (R, N, 3) positions (any images) and velocities at time t."""
        position = np.ascontiguousarray(np.broadcast_to(position, (self.R, self._N, 3)), dtype=np.float64)
        velocity = np.ascontiguousarray(np.broadcast_to(velocity, (self.R, self._N, 3)), dtype=np.float64)
        self._t_bound = max(self._t_bound, float(t))  # an upper bound of t_now before, during and after the load
        self._load(position.astype(self._np_fp, copy=False), velocity.astype(self._np_fp, copy=False), float(t))
        self._set_v_drift(velocity.mean(axis=1))  # the momentum the caller set
        self._rebuild()
        self._t_bound = float(t)
        self._initialised = True
        self._huge_pages()

    def advance(self, t_stop: float, chunk_events: int | None = None) -> None:
        """Carry out every event with time <= t_stop in every replica.

        Runs the event loop in chunks of events; raises :class:`CollapseError`
        if a whole chunk passes without simulated time moving (events piling
        up at one instant) or, with ``max_event_rate``, if a chunk's events per
        particle per unit time exceed it.
        """
        self._t_bound = max(self._t_bound, float(t_stop))  # no replica's t_now passes it (events <= t_stop)
        self._drive(lambda chunk, first: self._advance(float(t_stop), chunk), t_stop, chunk_events)

    def advance_samples(self, times, block: "SampleBlock", chunk_events: int | None = None) -> int:
        """Run to each of the sorted ``times`` in one launch (a few where the event chunk ends first),
        writing each sample into ``block`` where its slots say (:class:`SampleBlock`); the same
        events, samples and drift removals as :meth:`sample`, without a launch per sample.
        Returns the drift removals."""
        times = np.ascontiguousarray(times, dtype=self._np_fp)
        if times.ndim != 1 or np.any(np.diff(times) < 0):  # the kernel walks them in order
            raise ValueError("sampling times must be a sorted 1-D list")
        if times.size and times[0] < self._t_bound and times[0] < float(self.st.t_now.to_numpy().max()):
            raise ValueError(f"sampling time {times[0]} is before the current time")
        if times.size:  # each replica stops at the block's last time at the latest (a drift removal: at a sample)
            self._t_bound = max(self._t_bound, float(times[-1]))
        if self.info.loop_limit is not None:  # a capped backend: one launch per sample (see _sample_each)
            return self._sample_each(times, block)
        tol = self.momentum_tolerance if self.momentum_tolerance < math.inf else 0.0
        removed = 0

        def launch(chunk, first):
            nonlocal removed
            unfinished = self._advance_samples(times, times.size, int(first), chunk, tol, block.upos, block.uslot,
                                               block.lpos, block.lvel, block.lcounts, block.lvirial, block.lslot)
            while unfinished and self.momentum_tolerance < math.inf and self._N > 1:
                drifted = self.drift_state.to_numpy() == 1  # replicas stopped at a sample to have drift removed
                if not drifted.any():
                    break
                at = np.full(self.R, np.nan)  # a finished replica's next sample is past the block's end
                at[drifted] = times[self.next_sample.to_numpy()[drifted]]
                for t in np.unique(at[drifted]):  # the removal of EDMD.sample: shift, every prediction pending
                    which = (drifted & (at == t)).astype(np.int32)
                    self._remove_drift(float(t), which)
                    self._predict_pending(which)
                removed += int(drifted.sum())
                self._mark_drift_removed(drifted.astype(np.int32))
                unfinished = self._advance_samples(times, times.size, 0, chunk, tol, block.upos, block.uslot,
                                                   block.lpos, block.lvel, block.lcounts, block.lvirial,
                                                   block.lslot)
            return unfinished

        self._drive(launch, float(times[-1]) if times.size else 0.0, chunk_events)
        self.stats.drift_removals += removed
        return removed

    @ti.kernel
    def _mark_drift_removed(self, which: ti.types.ndarray()):
        for r in range(self.R):
            if which[r] != 0:
                self.drift_state[r] = 2

    def _sample_each(self, times, block: "SampleBlock") -> int:
        """:meth:`advance_samples` by :meth:`sample`, a launch per sample: for backends that cap the
        loop iterations of an invocation (lavapipe), which a block's sample writes would exceed."""
        before = self.stats.drift_removals
        staged = None
        for b, s in enumerate(self.sample(np.asarray(times, dtype=float))):
            u, k = int(block.uslot[b]), int(block.lslot[b])
            if u >= 0:
                if staged is None:
                    staged = block.upos.to_numpy()
                staged[:, u] = s.position
            if k >= 0:
                block.lpos[:, k] = s.position
                block.lvel[:, k] = s.velocity
                block.lcounts[:, k] = np.stack([s.n_collisions, s.n_crossings, s.n_stale], axis=-1)
                if s.virial is not None:
                    block.lvirial[:, k] = s.virial
        if staged is not None:
            block.upos.from_numpy(staged)
        return self.stats.drift_removals - before

    def _drive(self, launch, t_stop: float, chunk_events: int | None = None) -> None:
        """Call ``launch(chunk, first)`` (an event-loop kernel: events up to ``chunk`` per replica,
        returns the replicas not done) until every replica is done, with the checks of
        :meth:`advance` between chunks."""
        if not self._initialised:
            raise RuntimeError("call initialize() or set_state() before advance()")
        chunk = int(chunk_events or max(100_000, 200 * self._N))
        if self._event_chunk is not None:  # a backend that caps the loop iterations of a launch
            chunk = min(chunk, self._event_chunk)
        t_start = time.perf_counter()
        rate_bound = self.max_event_rate is not None  # event counts read only when bounded
        events = self._events() if rate_bound else None
        first = True
        try:
            while True:
                unfinished = launch(chunk, first)
                first = False
                self.stats.calls += 1
                if unfinished == 0:
                    break
                # host reads only when a chunk did not finish (each read is a kernel launch)
                done = self.done.to_numpy()
                before = self.t_begin.to_numpy()
                after = self.st.t_now.to_numpy()
                now = self._events() if rate_bound else None
                busy = done == 0
                # a replica not done has popped the whole chunk; fewer (none, above all) is a
                # kernel that the backend ran wrongly, never physics (a silent loop cut-off)
                popped = self.popped.to_numpy()
                short = busy & (popped < chunk)
                if short.any():
                    k = int(np.argmax(short))
                    what = ("processed no events at all" if popped[k] == 0 else
                            f"stopped after {int(popped[k])} of {chunk} events")
                    raise EventLoopFailure(
                        f"backend.arch: the event loop on {self.info.arch} {what} (replica {k}, t = "
                        f"{after[k]:.6g}, t_stop = {t_stop:.6g}): this backend runs the engine's kernels "
                        "wrongly, not a physical stop; use arch: cpu")
                if rate_bound:
                    dt = after - before
                    rate = np.where(dt > 0, (now - events) / (self._N * np.where(dt > 0, dt, 1.0)), np.inf)
                    fast = busy & (rate > self.max_event_rate)
                    if fast.any():
                        k = int(np.argmax(fast))
                        # dt = 0: the chunk's every pop ran at one instant; count the pops, since at a
                        # collapse most are touching pairs found receding (round-off), neither collision nor crossing
                        what = (f"{rate[k]:.3g} events per particle per unit time at t = {after[k]:.6g} exceed"
                                if np.isfinite(rate[k]) else
                                f"{int(popped[k])} events ran without time advancing at t = {after[k]:.6g} "
                                f"({int(now[k] - events[k])} of them collisions or crossings), beyond")
                        raise CollapseError(
                            f"{what} engine.max_events_per_particle_per_time = {self.max_event_rate:g} "
                            f"(inelastic collapse); {COLLAPSE_REMEDY}")
                stalled = busy & (after <= before)
                if stalled.any():  # a whole chunk of events at one instant
                    raise CollapseError(
                        f"simulated time stalled at t = {after[stalled][0]:.6g} while events ran "
                        f"(inelastic collapse); {COLLAPSE_REMEDY}")
                events = now
        finally:
            self.stats.wall_s += time.perf_counter() - t_start

    def _events(self) -> np.ndarray:
        """(R,) events (collisions + crossings) carried out so far."""
        return self.st.n_coll.to_numpy() + self.st.n_cross.to_numpy()

    def snapshot(self, t: float) -> Sample:
        """The state at time t (all events <= t must have been processed)."""
        return self._snapshot_and_moments(t)[0]

    def _snapshot_and_moments(self, t: float):
        """(Sample at t, (R, 4) velocity moments: sum of v, sum of |v|^2) in one launch."""
        f = self._np_fp
        pos = np.empty((self.R, self._N, 3), f)
        vel = np.empty((self.R, self._N, 3), f)
        counts = np.empty((self.R, 3), np.int64)
        virial = np.empty(self.R, f)
        moments = np.empty((self.R, 4), f)
        self._snapshot(float(t), pos, vel, counts, virial, moments)
        if f is not np.float64:
            pos, vel, virial, moments = (a.astype(np.float64) for a in (pos, vel, virial, moments))
        return Sample(time=float(t), position=pos, velocity=vel, n_collisions=counts[:, 0].copy(),
                      n_crossings=counts[:, 1].copy(), n_stale=counts[:, 2].copy(),
                      virial=virial if self.track_virial else None), moments

    def sample(self, times):
        """Yield a :class:`Sample` at each of the sorted ``times`` (>= current time).

        Sampling never changes the event sequence: the loop stops before the
        first event after each time and positions are extrapolated.
        """
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or np.any(np.diff(times) < 0):
            raise ValueError("sampling times must be a sorted 1-D list")
        if times.size and times[0] < self._t_bound:  # only then can a replica's t_now be later (a device read)
            t_now = float(self.st.t_now.to_numpy().max())
            if times[0] < t_now:
                raise ValueError(f"sampling time {times[0]} is before the current time {t_now}")
        for t in times:
            self.advance(t)
            s, moments = self._snapshot_and_moments(t)
            if self.momentum_tolerance < math.inf and self._N > 1 and self._drifted(t, moments):
                s = self.snapshot(t)
            yield s

    def _drifted(self, t: float, moments: np.ndarray) -> bool:
        """Remove the round-off drift of the mean velocity where it exceeds the tolerance
        (:mod:`.sampling` says why), from the velocity moments of the snapshot at t; True
        when a replica was shifted (every prediction of it pending again)."""
        which = sampling.drifted_replicas(moments, self._v_drift, self._N, self.momentum_tolerance)
        if not which.any():
            return False
        self._remove_drift(float(t), which)
        self._predict_pending(which)  # a capped backend's; elsewhere the next event loop predicts them
        self.stats.drift_removals += int(which.sum())
        return True

    def event_log(self):
        """Recorded collisions per replica: list of dicts with t, i, j, v_i, v_j."""
        return self.log.read()

    @property
    def bytes_per_particle(self) -> float:
        return self.st.bytes_per_particle
