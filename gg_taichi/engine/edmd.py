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
"""


import math
import os
import time
from dataclasses import dataclass

import numpy as np

from .. import backend
from ..backend import ti
from . import cells, prediction, rng, scheduling
from .cells import CellGrid
from .restitution import ConstantRestitution, Regularization, below_v_star, restitution
from .state import FieldTrees, State

#: cell edge in sphere diameters; chosen by ``make bench`` (docs/performance.md)
DEFAULT_CELL_FACTOR = 1.0

STREAM_POSITION = 1
STREAM_VELOCITY = 2


#: up to this many particles the cell scan gathers the occupied cells before testing pairs:
#: faster while the state (~160 B per particle) fits in a core's L2 cache, slower beyond
#: (10^3 and 10^4: +4 %; 10^5: -11 %; 10^6: -9 %; docs/performance.md, lever 20)
GATHER_MAX_N = 1 << 14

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

#: drift of the mean velocity, relative to the thermal speed, that is removed at a sample;
#: 1e4 ulp: far above one collision's round-off, far below anything physical
MOMENTUM_TOLERANCE = {"f64": 1e4 * 2.0**-52, "f32": 1e4 * 2.0**-23}


class PlacementError(ValueError):
    """Random placement could not fit the spheres (use a lattice)."""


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
        return self.n_particles * 4.0 / 3.0 * math.pi * self.radius**3 / self.box_length**3

    @property
    def number_density(self) -> float:
        return self.n_particles / self.box_length**3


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
class RunStats:
    """Wall time of the event loop and kernel launches of everything ``advance`` did so far."""

    wall_s: float = 0.0
    calls: int = 0
    drift_removals: int = 0  # replicas whose round-off momentum drift was removed


@ti.func
def _offset(o):
    """The o-th of the 27 neighbour offsets in {-1, 0, 1}^3."""
    return ti.Vector([o // 9 - 1, (o // 3) % 3 - 1, o % 3 - 1])


@ti.func
def _wrap(c, M):
    """Cell coordinate c in [-1, M] wrapped into the grid, and the image it crossed (-1, 0, 1)."""
    k = 0
    if c < 0:
        k = -1
    elif c >= M:
        k = 1
    return c - k * M, k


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
      relative motion; None: never.  Default: 1e4 ulp of the precision.

    One instance per configuration: Taichi compiles kernels per instance.
    Call :func:`gg_taichi.backend.init` first to choose arch/precision
    (otherwise CPU/f64 is started).
    """

    def __init__(self, box: Box, law=None, replicas: int = 1, cell_factor: float = DEFAULT_CELL_FACTOR,
                 record_events: int = 0, track_virial: bool = False,
                 regularization: Regularization | None = None, max_event_rate: float | None = None,
                 momentum_tolerance: float | None | str = "auto"):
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
        self.momentum_tolerance = (MOMENTUM_TOLERANCE[self.info.precision] if momentum_tolerance == "auto"
                                   else momentum_tolerance)
        N, M = box.n_particles, self.grid.cells_per_side
        # the scan gathers the occupied cells first while the state sits in a CPU core's cache
        # (see _predict; a remedy for the CPU's branch predictor, so not on GPUs)
        self._gather = self.info.arch == "cpu" and N <= GATHER_MAX_N
        self.st = State(self.R, N, M, self.fp, self.tiny, tc_model=self.reg.tc is not None, gather=self._gather,
                        records=self.info.arch == "cpu")
        T = FieldTrees(separate=not self.st.records)  # SPIR-V: aligned trees (state.py)
        kk = max(int(record_events), 1)
        self.attempts = T.field(ti.i64, self.R)  # placement draws so far
        self.popped = T.field(ti.i64, self.R)  # events popped by the last _advance
        self.t_begin = T.field(self.fp, self.R)  # t_now when _advance last started
        self.log_t = T.field(self.fp, (self.R, kk))
        self.log_v = T.field(self.fp, (self.R, kk), n=6)
        self.K = int(record_events)
        self.log_ij = T.field(ti.i32, (self.R, kk), n=2)
        self.log_n = T.field(ti.i32, self.R)
        self.done = T.field(ti.i32, self.R)
        self.jammed = T.field(ti.i32, self.R)  # 1: the replica's random placement jammed
        T.finalize()
        params = np.concatenate([self.law.params(), [self.reg.v_star or 0.0, self.reg.tc or 0.0]])
        self._np_fp = np.float64 if self.fp == ti.f64 else np.float32  # host arrays the kernels see
        self.st.law_p.from_numpy(params.astype(self._np_fp))
        # the mean velocity each replica should keep (host copy of st.v_drift: only the host sets it)
        self._v_drift = np.zeros((self.R, 3))
        self._N, self._L, self._M = N, float(box.box_length), M
        self._w = float(self.grid.width)
        self._sigma2 = float((2 * box.radius) ** 2)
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
        self._heap_chunk = N if limit is None else max(1, limit // (4 * max(1, N.bit_length())))
        self._place_chunk = N if limit is None else max(1, limit // 1200)
        self._event_chunk = None if limit is None else max(1, limit // 1600)
        self.stats = RunStats()
        self._initialised = False
        self._huge = False  # huge pages asked for (large states only, once)

    # ------------------------------------------------------------------ kernels' helpers
    @ti.func
    def _position_at(self, r, i, t):
        return self.st.pos[r, i] + self.st.vel[r, i] * (t - self.st.tp[r, i])

    @ti.func
    def _neighbour(self, cc, o):
        """Cell o (offset in {-1,0,1}^3) next to cc: its linear index and image shift."""
        M = ti.static(self._M)
        L = ti.static(self._L)
        nc = cc + o
        shift = ti.Vector([0.0, 0.0, 0.0], dt=self.fp)
        ks = ti.Vector([0, 0, 0])
        for d in ti.static(range(3)):
            if nc[d] < 0:
                nc[d] += M
                shift[d] = -L
                ks[d] = -1
            elif nc[d] >= M:
                nc[d] -= M
                shift[d] = L
                ks[d] = 1
        return cells.cell_linear(nc, M), shift, ks

    @ti.func
    def _test_cell(self, r, i, j, t, xi, vi, ks, best, partner, best_k):
        """Pair tests of i (at xi, vi at time t) against the list of a cell from its first
        particle j, the cell's image offset ks; the earliest collision so far is kept."""
        shift = ti.cast(ks, self.fp) * ti.static(self._L)
        while j >= 0:
            if j != i:
                xj = self._position_at(r, j, t) + shift
                dt = prediction.pair_collision_dt(xi - xj, vi - self.st.vel[r, j], self._sigma2)
                if dt < prediction.INF and t + dt < best:
                    best = t + dt
                    partner = j
                    if ti.static(self.tiny):
                        best_k = self.st.img[r, i] - self.st.img[r, j] + ks
            j = self.st.nxt[r, j]
        return best, partner, best_k

    @ti.func
    def _predict(self, r, i, face):
        """Earliest event of particle i from the replica's current time; heap updated.

        face < 0: full scan of the 27 cells around i.  face = 2 d + up >= 0:
        i has just crossed that face, its trajectory is unchanged, so a still
        valid collision candidate is kept and only the 9 newly adjacent cells
        are scanned (the other 18 were scanned before; cells are >= 2a wide).
        """
        M = ti.static(self._M)
        w = ti.static(self._w)
        t = self.st.t_now[r]
        xi = self._position_at(r, i, t)
        vi = self.st.vel[r, i]
        cc = cells.cell_coords(self.st.cell[r, i], M)
        t_cross = prediction.INF
        code = -1
        for d in ti.static(range(3)):
            lo = cc[d] * w
            dt, up = prediction.crossing_dt(xi[d], vi[d], lo, lo + w)
            if dt < t_cross:
                t_cross = dt
                code = 2 * d + up
        t_cross = t + t_cross if t_cross < prediction.INF else prediction.INF
        best = prediction.INF  # absolute time of the collision candidate
        partner = -1
        best_k = ti.Vector([0, 0, 0])
        if face >= 0:
            j0 = self.st.ev_j[r, i]
            if j0 >= 0 and self.st.count[r, j0] == self.st.ev_cnt[r, i]:
                best = self.st.col_t[r, i]
                partner = j0
                if ti.static(self.tiny):
                    best_k = self.st.ev_k[r, i]
            elif j0 >= 0:
                face = -1  # the kept candidate went stale: scan everything
        # the 27 cells around i (face < 0) or the layer of 9 beyond the crossed face:
        # nested runtime loops over x, y, z offsets, each wrap computed once per level
        lo = ti.Vector([-1, -1, -1])
        hi = ti.Vector([1, 1, 1])
        if face >= 0:
            side = 2 * (face % 2) - 1
            for d in ti.static(range(3)):
                if face // 2 == d:
                    lo[d] = side
                    hi[d] = side
        # Up to GATHER_MAX_N the occupied cells are gathered first, without a branch per
        # cell (85 % of cells are empty at phi = 0.07, and which ones is a coin flip for
        # the branch predictor), and their particles tested after; larger states branch
        # on each cell, which lets the core run ahead to the next loads (issue 8, lever 20)
        n_occ = 0
        for ox in range(lo[0], hi[0] + 1):  # runtime loops: unrolling bloats compile time
            nx, kx = _wrap(cc[0] + ox, M)
            for oy in range(lo[1], hi[1] + 1):
                ny, ky = _wrap(cc[1] + oy, M)
                base = (nx * M + ny) * M
                kxy = (kx + 1) * 9 + (ky + 1) * 3 + 1
                for oz in range(lo[2], hi[2] + 1):
                    nz, kz = _wrap(cc[2] + oz, M)
                    j = self.st.head[r, base + nz]
                    if ti.static(self._gather):
                        self.st.scan_first[r, n_occ] = j
                        self.st.scan_image[r, n_occ] = kxy + kz
                        n_occ += 1 if j >= 0 else 0
                    elif j >= 0:
                        best, partner, best_k = self._test_cell(
                            r, i, j, t, xi, vi, ti.Vector([kx, ky, kz]), best, partner, best_k)
        if ti.static(self._gather):
            for q in range(n_occ):
                kq = self.st.scan_image[r, q]
                best, partner, best_k = self._test_cell(
                    r, i, self.st.scan_first[r, q], t, xi, vi,
                    ti.Vector([kq // 9 - 1, (kq // 3) % 3 - 1, kq % 3 - 1]), best, partner, best_k)
        self.st.col_t[r, i] = best
        self.st.ev_j[r, i] = partner
        if partner >= 0:
            self.st.ev_cnt[r, i] = self.st.count[r, partner]
            if ti.static(self.tiny):
                self.st.ev_k[r, i] = best_k
        if t_cross < best:
            self.st.ev_t[r, i] = t_cross
            self.st.ev_x[r, i] = code
        else:
            self.st.ev_t[r, i] = best
            self.st.ev_x[r, i] = -1
        scheduling.heap_update(self.st, r, i, ti.static(self._N))

    @ti.func
    def _move_to(self, r, i, t):
        self.st.pos[r, i] = self._position_at(r, i, t)
        self.st.tp[r, i] = t

    # Field updates in the event loop are written a = a + b, never a += b: Taichi
    # compiles += on a field to an atomic (a locked instruction, a CAS loop for
    # floats), which the serial per-replica loop does not need (issue 8).
    @ti.func
    def _collide(self, r, i, j, t):
        L = ti.static(self._L)
        self._move_to(r, i, t)
        self._move_to(r, j, t)
        dr = self.st.pos[r, i] - self.st.pos[r, j]
        if ti.static(self.tiny):
            dr += ti.cast(self.st.img[r, i] - self.st.img[r, j] - self.st.ev_k[r, i], self.fp) * L
        else:
            for d in ti.static(range(3)):  # minimum image; exact since L >= 6a here
                dr[d] -= L * ti.round(dr[d] / L)
        n = dr.normalized()
        vn = (self.st.vel[r, i] - self.st.vel[r, j]).dot(n)
        if vn < 0.0:
            eps = restitution(ti.static(self.law.kind), self.st.law_p, -vn)
            if below_v_star(ti.static(self._v_star_rule), self.st.law_p, -vn):
                eps = 1.0
            if ti.static(self._tc_model):  # TC model: elastic within tc of a collision
                tc = self.st.law_p[5]
                if t - self.st.t_last[r, i] < tc or t - self.st.t_last[r, j] < tc:
                    eps = 1.0
                self.st.t_last[r, i] = t
                self.st.t_last[r, j] = t
            dv = (-0.5 * (1.0 + eps) * vn) * n
            self.st.vel[r, i] = self.st.vel[r, i] + dv
            self.st.vel[r, j] = self.st.vel[r, j] - dv
            self.st.count[r, i] = self.st.count[r, i] + 1
            self.st.count[r, j] = self.st.count[r, j] + 1
            self.st.n_coll[r] = self.st.n_coll[r] + 1
            if ti.static(self.track_virial):
                self.st.virial[r] = self.st.virial[r] + ti.static(self.box.mass) * dr.dot(dv)
            if ti.static(self.K > 0):
                k = self.log_n[r]
                if k < ti.static(self.K):
                    self.log_t[r, k] = t
                    self.log_ij[r, k] = ti.Vector([i, j])
                    vi = self.st.vel[r, i]
                    vj = self.st.vel[r, j]
                    self.log_v[r, k] = ti.Vector([vi[0], vi[1], vi[2], vj[0], vj[1], vj[2]])
                    self.log_n[r] = k + 1
        else:  # touching but receding (round-off): no collision, nothing changes
            self.st.n_stale[r] = self.st.n_stale[r] + 1

    @ti.func
    def _cross(self, r, i, code, t):
        M = ti.static(self._M)
        L = ti.static(self._L)
        self._move_to(r, i, t)
        d = code // 2
        cc = cells.cell_coords(self.st.cell[r, i], M)
        cells.cell_remove(self.st, r, i)
        cc[d] += 2 * (code % 2) - 1  # arithmetic, not a branch on the face's side (a coin flip)
        if cc[d] == M:
            cc[d] = 0
            self.st.pos[r, i][d] = self.st.pos[r, i][d] - L
            self.st.img[r, i][d] = self.st.img[r, i][d] + 1
        elif cc[d] < 0:
            cc[d] = M - 1
            self.st.pos[r, i][d] = self.st.pos[r, i][d] + L
            self.st.img[r, i][d] = self.st.img[r, i][d] - 1
        cells.cell_insert(self.st, r, i, cells.cell_linear(cc, M))
        self.st.n_cross[r] = self.st.n_cross[r] + 1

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
            self.done[r] = 0
            self.t_begin[r] = self.st.t_now[r]
            while n < max_events:
                i = self.st.heap[r, 0]
                t = self.st.heap_t[r, 0]
                if t > t_stop:
                    self.done[r] = 1
                    break
                self.st.t_now[r] = t
                face = self.st.ev_x[r, i]
                second = -1  # the other particle to re-predict, if any
                if face >= 0:
                    self._cross(r, i, face, t)
                else:
                    j = self.st.ev_j[r, i]
                    if self.st.count[r, j] != self.st.ev_cnt[r, i]:
                        self.st.n_stale[r] = self.st.n_stale[r] + 1
                    else:
                        self._collide(r, i, j, t)
                        second = j
                # one call site of _predict keeps the kernel small (compile time)
                for q in range(2):
                    p = i if q == 0 else second
                    if p >= 0:
                        self._predict(r, p, face if q == 0 else -1)
                n += 1
            self.popped[r] = n
            unfinished += 1 - self.done[r]
        return unfinished

    def _rebuild(self):
        """Counters cleared; cells, predictions and heaps from pos/vel, all particles at t_now.

        Three kernels (lists; predictions by particle ranges; heaps), so that no invocation
        runs more loop iterations than the backend allows (``BackendInfo.loop_limit``:
        lavapipe ends every loop of an invocation after 65535 in all); the CPU does each
        in one launch, the same operations in the same order as one kernel.
        """
        self._rebuild_lists()
        all_replicas = np.ones(self.R, np.int32)
        for lo in range(0, self._N, self._predict_chunk):
            self._predict_range(lo, min(lo + self._predict_chunk, self._N), all_replicas)
        for hi in range(self._N // 2, 0, -self._heap_chunk):
            self._heap_build_range(max(hi - self._heap_chunk, 0), hi)

    @ti.kernel
    def _rebuild_lists(self):
        """Counters cleared; cell lists from the positions, identity heaps, no predictions."""
        M = ti.static(self._M)
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            self.st.n_coll[r] = 0
            self.st.n_cross[r] = 0
            self.st.n_stale[r] = 0
            self.st.virial[r] = 0.0
            self.log_n[r] = 0
            cells.cells_clear(self.st, r)
            for i in range(self._N):
                self.st.tp[r, i] = self.st.t_now[r]
                self.st.count[r, i] = 0
                cc = cells.cell_of_position(self.st.pos[r, i], ti.static(self._w), M)
                cells.cell_insert(self.st, r, i, cells.cell_linear(cc, M))
                self.st.hpos[r, i] = i
                self.st.heap[r, i] = i
                self.st.heap_t[r, i] = prediction.INF
                self.st.ev_t[r, i] = prediction.INF
            for i in range(self._N):
                self.st.ev_j[r, i] = -1
                if ti.static(self._tc_model):
                    self.st.t_last[r, i] = -prediction.INF

    @ti.kernel
    def _predict_range(self, lo: ti.i32, hi: ti.i32, which: ti.types.ndarray()):
        """Full predictions of particles lo..hi-1 of the replicas with which[r] = 1."""
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            if which[r] != 0:
                for i in range(lo, hi):
                    self._predict(r, i, -1)

    @ti.kernel
    def _heap_build_range(self, lo: ti.i32, hi: ti.i32):
        """Floyd's heapify, the sift-downs of nodes hi-1 down to lo (hi = N // 2 first: the
        nodes are first placed in identity order, keyed by ev_t)."""
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            if hi == ti.static(self._N // 2):
                for s in range(ti.static(self._N)):
                    scheduling.place(self.st, r, s, s, self.st.ev_t[r, s])
            k = hi - 1
            while k >= lo:
                scheduling.sift_down(self.st, r, k, ti.static(self._N))
                k -= 1

    @ti.kernel
    def _load(self, pos: ti.types.ndarray(), vel: ti.types.ndarray(), t0: float):
        """Set wrapped positions, images and velocities at time t0."""
        L = ti.static(self._L)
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
               i0: ti.i32, i1: ti.i32):
        """Random sequential addition of particles i0..i1-1 (i0 = 0: empty boxes at t = 0),
        draws keyed by (seed, replica, attempt); the attempts go on counting across calls
        (``attempts``), so any split into ranges gives the same positions.  A replica that
        jams gets ``jammed[r] = 1``."""
        M = ti.static(self._M)
        L = ti.static(self._L)
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            if i0 == 0:
                self.jammed[r] = 0
                self.attempts[r] = 0
                self.st.t_now[r] = 0.0
                cells.cells_clear(self.st, r)
            attempt = self.attempts[r]
            if self.jammed[r] == 0:
                for i in range(i0, i1):
                    placed = 0
                    while placed == 0 and attempt < max_attempts:
                        a_lo = ti.cast(attempt & ti.i64(0xFFFFFFFF), ti.u32)
                        a_hi = ti.cast(attempt >> 32, ti.u32)
                        rr = ti.u32(r + offset)
                        x = ti.Vector([0.0, 0.0, 0.0], dt=self.fp)
                        for q in range(2):  # one call site of the generator: a smaller kernel
                            ua, ub = rng.uniform4(seed_lo, seed_hi, a_lo, a_hi | ti.u32(q * 0x40000000),
                                                  rr, ti.u32(STREAM_POSITION))
                            if q == 0:
                                x[0] = ua * L
                                x[1] = ub * L
                            else:
                                x[2] = ua * L
                        attempt += 1
                        cc = cells.cell_of_position(x, ti.static(self._w), M)
                        ok = 1
                        for o in range(27):
                            c, shift, _ks = self._neighbour(cc, _offset(o))
                            j = self.st.head[r, c]
                            while j >= 0:
                                dx = x - self.st.pos[r, j] - shift
                                if dx.dot(dx) < ti.static(self._sigma2) * (1.0 + 1e-12):
                                    ok = 0
                                j = self.st.nxt[r, j]
                        if ok == 1:
                            self.st.pos[r, i] = x
                            self.st.img[r, i] = ti.Vector([0, 0, 0])
                            cells.cell_insert(self.st, r, i, cells.cell_linear(cc, M))
                            placed = 1
                    if placed == 0:
                        # a flag, not a kernel-scope `failed += 1`: SPIR-V lowers that reduction
                        # so that inside this divergent loop it ends the loop for every thread
                        # after a few particles (lavapipe: 3 of 500 placed, no error)
                        self.jammed[r] = 1
                        break
            self.attempts[r] = attempt

    @ti.kernel
    def _start(self, seed_lo: ti.u32, seed_hi: ti.u32, offset: ti.i32, temperature: float,
               remove_drift: ti.i32) -> ti.i32:
        """Gaussian velocities keyed by (seed, replica, particle), zero momentum and exactly
        T0, after the positions (:meth:`_place`, or loaded).  Returns the number of replicas
        whose placement jammed."""
        for r, i in ti.ndrange(self.R, self._N):
            rr = ti.u32(r + offset)
            g = ti.Vector([0.0, 0.0, 0.0], dt=self.fp)
            for q in range(2):  # one call site of the generator: a smaller kernel
                ga, gb = rng.normal2(seed_lo, seed_hi, ti.u32(i), ti.u32(q), rr, ti.u32(STREAM_VELOCITY))
                if q == 0:
                    g[0] = ga
                    g[1] = gb
                else:
                    g[2] = ga
            self.st.vel[r, i] = g
        for r in range(self.R):  # serial sums per replica: reproducible bits
            zero = ti.Vector([0.0, 0.0, 0.0], dt=self.fp)
            mean = zero
            if remove_drift:
                sv, _sv2 = self._velocity_sums(r, zero)
                mean = sv / self._N
            _sv, v2 = self._velocity_sums(r, mean)
            scale = ti.sqrt(3.0 * self._N * temperature / ti.static(self.box.mass) / v2) if v2 > 0 else 0.0
            for i in range(self._N):
                self.st.vel[r, i] = (self.st.vel[r, i] - mean) * scale
        failed = 0
        for r in range(self.R):  # the reduction at the top level of its own loop (see above)
            failed += self.jammed[r]
        return failed

    @ti.func
    def _velocity_sums(self, r, mean):
        """(sum of v - mean, sum of |v - mean|^2) over replica r, serial: reproducible bits.

        In the working precision (an f32 run holds no f64).  f32 sums by blocks of 1024
        (round-off ~ (1024 + N / 1024) ulp instead of ~ N ulp); f64 in one pass."""
        B = ti.static(1024 if self.fp == ti.f32 else self._N)
        sv = ti.Vector([0.0, 0.0, 0.0], dt=self.fp)
        sv2 = ti.cast(0.0, self.fp)
        for b in range((self._N + B - 1) // B):
            pv = ti.Vector([0.0, 0.0, 0.0], dt=self.fp)
            pv2 = ti.cast(0.0, self.fp)
            if ti.static(B == self._N):  # one block: the sums themselves (no partial to add)
                pv = sv
                pv2 = sv2
            for i in range(b * B, ti.min(b * B + B, self._N)):
                v = self.st.vel[r, i] - mean
                pv += v
                pv2 += v.dot(v)
            if ti.static(B == self._N):
                sv = pv
                sv2 = pv2
            else:
                sv += pv
                sv2 += pv2
        return sv, sv2

    @ti.kernel
    def _remove_drift(self, t: float, which: ti.types.ndarray()):
        """Replicas with which[r] = 1: every particle moved to t, the mean velocity's
        drift from ``v_drift`` subtracted (serial sum) and all events re-predicted."""
        for slot in range(self.R * ti.static(self._pad)):  # see self._pad
            if slot % ti.static(self._pad) != 0:
                continue
            r = slot // ti.static(self._pad)
            if which[r] == 0:
                continue
            sv, _sv2 = self._velocity_sums(r, ti.Vector([0.0, 0.0, 0.0], dt=self.fp))
            drift = sv / self._N - self.st.v_drift[r]
            self.st.t_now[r] = t
            for i in range(self._N):
                self._move_to(r, i, t)
                self.st.vel[r, i] = self.st.vel[r, i] - drift

    @ti.kernel
    def _snapshot(self, t: float, pos: ti.types.ndarray(ndim=3), vel: ti.types.ndarray(ndim=3),
                  counts: ti.types.ndarray(dtype=ti.i64, ndim=2), virial: ti.types.ndarray(ndim=1),
                  moments: ti.types.ndarray(ndim=2)):
        """Everything a :class:`Sample` holds, written straight into NumPy arrays (of the
        working precision: an f32 run holds no f64) -- one launch per sample instead of one
        per field (each ``to_numpy`` is a launch).  moments[r] = (sum of v, sum of |v|^2),
        serial per replica (same bits every run)."""
        L = ti.static(self._L)
        ti.loop_config(serialize=ti.static(self._serial_out))
        for r, i in ti.ndrange(self.R, self._N):
            x = self._position_at(r, i, t) + ti.cast(self.st.img[r, i], self.fp) * L
            v = self.st.vel[r, i]
            for d in ti.static(range(3)):
                pos[r, i, d] = x[d]
                vel[r, i, d] = v[d]
        ti.loop_config(serialize=ti.static(self._serial_out))
        for r in range(self.R):
            counts[r, 0] = self.st.n_coll[r]
            counts[r, 1] = self.st.n_cross[r]
            counts[r, 2] = self.st.n_stale[r]
            virial[r] = self.st.virial[r]
            sv, sv2 = self._velocity_sums(r, ti.Vector([0.0, 0.0, 0.0], dt=self.fp))
            for d in ti.static(range(3)):
                moments[r, d] = sv[d]
            moments[r, 3] = sv2

    # ------------------------------------------------------------------ Python API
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
                            min(i0 + self._place_chunk, self._N))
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
        self._initialised = True
        self._huge_pages()

    def _set_v_drift(self, v_drift: np.ndarray) -> None:
        """(R, 3) mean velocity each replica should keep: on the device for the drift
        removal, on the host for the drift check (a device read is a kernel launch)."""
        self._v_drift = v_drift
        self.st.v_drift.from_numpy(v_drift.astype(self._np_fp))

    def _huge_pages(self) -> None:
        """Large states: map the field memory with huge pages (speed only; see backend)."""
        if not self._huge and self.info.arch == "cpu" and self.R * self._N * self.bytes_per_particle > (64 << 20):
            self._huge = True
            backend.advise_huge_pages()

    def set_state(self, position: np.ndarray, velocity: np.ndarray, t: float = 0.0) -> None:
        """Start all replicas from (R, N, 3) positions (any images) and velocities at time t."""
        position = np.ascontiguousarray(np.broadcast_to(position, (self.R, self._N, 3)), dtype=np.float64)
        velocity = np.ascontiguousarray(np.broadcast_to(velocity, (self.R, self._N, 3)), dtype=np.float64)
        self._load(position.astype(self._np_fp, copy=False), velocity.astype(self._np_fp, copy=False), float(t))
        self._set_v_drift(velocity.mean(axis=1))  # the momentum the caller set
        self._rebuild()
        self._initialised = True
        self._huge_pages()

    def advance(self, t_stop: float, chunk_events: int | None = None) -> None:
        """Carry out every event with time <= t_stop in every replica.

        Runs the event loop in chunks of events; raises :class:`CollapseError`
        if a whole chunk passes without simulated time moving (events piling
        up at one instant) or, with ``max_event_rate``, if a chunk's events per
        particle per unit time exceed it.
        """
        if not self._initialised:
            raise RuntimeError("call initialize() or set_state() before advance()")
        chunk = int(chunk_events or max(100_000, 200 * self._N))
        if self._event_chunk is not None:  # a backend that caps the loop iterations of a launch
            chunk = min(chunk, self._event_chunk)
        t_start = time.perf_counter()
        rate_bound = self.max_event_rate is not None  # event counts read only when bounded
        events = self._events() if rate_bound else None
        try:
            while True:
                unfinished = self._advance(float(t_stop), chunk)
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
                        what = (f"{rate[k]:.3g} events per particle per unit time at t = {after[k]:.6g} exceed"
                                if np.isfinite(rate[k]) else
                                f"{int(now[k] - events[k])} events ran without time advancing at t = "
                                f"{after[k]:.6g}, beyond")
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
        t_now = float(self.st.t_now.to_numpy().max())
        if times.size and times[0] < t_now:
            raise ValueError(f"sampling time {times[0]} is before the current time {t_now}")
        for t in times:
            self.advance(t)
            s, moments = self._snapshot_and_moments(t)
            if self.momentum_tolerance is not None and self._N > 1 and self._drifted(t, moments):
                s = self.snapshot(t)
            yield s

    def _drifted(self, t: float, moments: np.ndarray) -> bool:
        """Remove the round-off drift of the mean velocity where it exceeds the tolerance.

        Why: each collision conserves momentum only to round-off of the speeds of
        its time, so the early, fast collisions leave a mean velocity ~1e-17 that
        a gas cooled by 1e-34 no longer dwarfs; it then carries every particle
        across cells together.  Per-particle time stamps keep times well
        conditioned, so this drift is the one thing to undo.
        """
        # from the velocity moments of the snapshot at t (serial f64 sums on the device:
        # NumPy's reductions over the particle axis cost more than the event loop
        # between closely spaced samples)
        mean = moments[:, :3] / self._N
        drift = mean - self._v_drift
        v_th = np.sqrt(np.maximum(moments[:, 3] / self._N - (mean**2).sum(-1), 0.0))
        which = (np.linalg.norm(drift, axis=-1) > self.momentum_tolerance * v_th).astype(np.int32)
        if not which.any():
            return False
        self._remove_drift(float(t), which)
        for lo in range(0, self._N, self._predict_chunk):  # then all events re-predicted
            self._predict_range(lo, min(lo + self._predict_chunk, self._N), which)
        self.stats.drift_removals += int(which.sum())
        return True

    def event_log(self):
        """Recorded collisions per replica: list of dicts with t, i, j, v_i, v_j."""
        n = self.log_n.to_numpy()
        t, ij, v = self.log_t.to_numpy(), self.log_ij.to_numpy(), self.log_v.to_numpy()
        return [dict(t=t[r, :n[r]], i=ij[r, :n[r], 0], j=ij[r, :n[r], 1],
                     v_i=v[r, :n[r], :3], v_j=v[r, :n[r], 3:]) for r in range(self.R)]

    @property
    def bytes_per_particle(self) -> float:
        return self.st.bytes_per_particle


def fcc_positions(box: Box, seed: int, replica: int) -> np.ndarray:
    """N sites of the smallest fcc lattice filling the box (random subset if fewer).

    The subset is drawn with NumPy's Philox keyed by (seed, replica), so it is
    reproducible.  Raises :class:`PlacementError` when neighbours would overlap.
    """
    N, L = box.n_particles, box.box_length
    k = max(1, math.ceil((N / 4) ** (1 / 3) - 1e-9))
    a = L / k
    if a / math.sqrt(2) < 2 * box.radius * (1 + 1e-9) and N > 1:
        raise PlacementError(
            f"an fcc lattice of {4 * k**3} sites does not fit N = {N} spheres of radius "
            f"{box.radius} in L = {L}; lower system.n_particles or enlarge the box")
    base = np.array([[0, 0, 0], [0, .5, .5], [.5, 0, .5], [.5, .5, 0]])
    g = np.stack(np.meshgrid(np.arange(k), np.arange(k), np.arange(k), indexing="ij"), -1).reshape(-1, 3)
    sites = ((g[:, None, :] + base[None, :, :]).reshape(-1, 3) + 0.25) * a
    if len(sites) > N:
        gen = np.random.Generator(np.random.Philox(key=[seed & (2**64 - 1), replica]))
        sites = sites[np.sort(gen.choice(len(sites), N, replace=False))]
    return sites
