"""The engine's fields: every array, its shape and its meaning.

R replicas (independent boxes), N particles each, M cells per side of the
cell grid (C = M^3 cells).  Positions are wrapped into the box and refer to
the particle's own time stamp ``tp`` (lazy free flight): the position at a time
t >= tp is ``pos + vel * (t - tp)``; the unwrapped position adds ``img * L``.

=========  ================  =======  ===================================================
field      shape             dtype    meaning
=========  ================  =======  ===================================================
pos        (R, N) vec3       fp       wrapped position at time ``tp`` [length]
vel        (R, N) vec3       fp       velocity [length / time]
tp         (R, N)            fp       time stamp of ``pos`` [time]
img        (R, N) vec3       i32      periodic images crossed (unwrapped = pos + img L)
cell       (R, N)            i32      linear cell index, (cx * M + cy) * M + cz
nxt, prv   (R, N)            i32      doubly linked list of the particles of a cell
head       (R, C)            i32      first particle of each cell (-1: empty)
count      (R, N)            i32      collisions of the particle (also its event stamp)
ev_t       (R, N)            fp       time of the particle's earliest predicted event
ev_x       (R, N)            i32      that event is a crossing of face 2 dim + up; -1: collision
col_t      (R, N)            fp       time of the earliest predicted collision (candidate)
ev_j       (R, N)            i32      candidate partner (-1: none)
ev_cnt     (R, N)            i32      partner's ``count`` when predicted (stale if changed)
ev_k       (R, N) vec3       i32      partner image offset; tiny boxes (M < 3) only
t_last     (R, N)            fp       time of the particle's last collision; TC model only
scan_first (R, 27)           i32      first particles of the occupied cells of the scan in progress
scan_image (R, 27)           i32      their image offsets, (kx + 1) 9 + (ky + 1) 3 + kz + 1;
                                      both only where the scan gathers (N <= GATHER_MAX_N)
heap       (R, N)            i32      binary min-heap of particles keyed by (ev_t, index)
heap_t     (R, N)            fp       the key of each heap node (its particle's ev_t)
hpos       (R, N)            i32      position of each particle in ``heap``
t_now      (R,)              fp       time of the last processed event of the replica
n_coll     (R,)              i64      collisions processed
n_cross    (R,)              i64      cell crossings processed
n_stale    (R,)              i64      stale predictions popped and renewed
v_drift    (R,) vec3         fp       mean velocity the replica started with (momentum / N m)
virial     (R,)              fp       sum over collisions of r_ij . dp_ij (pressure)
law_p      (6,)              fp       restitution parameters, slots named in ``restitution`` (P_*)
=========  ================  =======  ===================================================

Besides the fields a :class:`State` carries the compile-time numbers the kernels read
through ``ti.static`` (N, M, L, cell width, (2a)^2, m, fp, the tiny-box and TC-model and
gather flags), so that the engine's ``ti.func``s take the state and nothing else.

Memory: 128 bytes per particle in f64 (records of 64 + 32 + 16 bytes, heap 16)
plus 4 bytes per cell (plus 12 bytes per particle for tiny boxes, 8 with the TC
model); ``bytes_per_particle`` reports the exact figure.  On the CPU the particle
fields are array-of-structures records; on SPIR-V backends (Vulkan, Metal) separate
arrays in two SNode trees, one of 8-byte and one of 4-byte elements (:class:`FieldTrees`).
"""


from ..backend import ti


class FieldTrees:
    """Where the engine's fields are allocated.

    CPU (``separate`` False): Taichi's root tree, in creation order.  SPIR-V backends
    (Vulkan, Metal): one SNode tree for the fields of 8-byte elements (f64, i64) and one
    for the 4-byte ones.  Each tree is a buffer of its own, so every 64-bit value is
    8-byte aligned: inside one tree Taichi 1.7.4's SPIR-V backend does not align a field
    behind 4-byte ones and addresses a 64-bit value at (byte offset >> 3), so it reads
    and writes 4 bytes off, over its neighbour (lavapipe: the cell-list heads overwrote
    the first velocities; a record's ev_t its ``count``; issue 14).
    """

    def __init__(self, separate: bool):
        self.separate = bool(separate)
        self._wide = ti.FieldsBuilder() if self.separate else None
        self._narrow = ti.FieldsBuilder() if self.separate else None

    def field(self, dtype, shape, n: int | None = None):
        """A dense field of ``dtype`` (an n-vector when n is given) and ``shape``."""
        f = ti.field(dtype) if n is None else ti.Vector.field(n, dtype)
        shape = tuple(shape) if isinstance(shape, (tuple, list)) else (shape,)
        if not self.separate:
            tree = ti.root
        else:
            tree = self._wide if dtype in (ti.f64, ti.i64, ti.u64) else self._narrow
        tree.dense(ti.i if len(shape) == 1 else ti.ij, shape).place(f)
        return f

    def finalize(self) -> None:
        if self.separate:
            self._wide.finalize()
            self._narrow.finalize()


@ti.data_oriented
class State:
    """Allocates the fields listed in the module docstring."""

    def __init__(self, replicas: int, n: int, cells_per_side: int, fp, tiny: bool, tc_model: bool = False,
                 gather: bool = False, records: bool = True, box_length: float = 1.0, width: float = 1.0,
                 sigma2: float = 0.0, mass: float = 1.0):
        R, N, M = replicas, n, cells_per_side
        self.R, self.N, self.M = R, N, M
        # compile-time numbers (ti.static in the kernels)
        self.fp = fp
        self.tiny = bool(tiny)  # M < 3: image offsets tracked (cells.py)
        self.tc_model = bool(tc_model)
        self.gather = bool(gather)  # the cell scan gathers occupied cells first (prediction.py)
        self.box_length = float(box_length)  # L [length]
        self.width = float(width)  # cell edge L / M [length]
        self.sigma2 = float(sigma2)  # (2a)^2 [length^2]
        self.mass = mass  # m, as given (a Python constant in the kernels)
        self.records = bool(records)  # array-of-structures records (CPU) or separate arrays
        ivec = ti.i32
        T = FieldTrees(separate=not records)
        self.n_coll = T.field(ti.i64, R)
        self.n_cross = T.field(ti.i64, R)
        self.n_stale = T.field(ti.i64, R)
        self.t_now = T.field(fp, R)
        self.v_drift = T.field(fp, R, n=3)  # an f32 run holds no f64
        self.virial = T.field(fp, R)
        self.law_p = T.field(fp, 6)
        self.heap_t = T.field(fp, (R, N))
        self.t_last = T.field(fp, (R, N) if tc_model else (1, 1))
        # Array-of-structures records, one per access pattern (issue 8): a pair test
        # reads pos, vel, tp and nxt of the partner -- one 64-byte record, one cache
        # line, instead of four lines of four arrays; the event record (32 bytes)
        # is read once per event; img and prv only at crossings.  CPU only: on SPIR-V
        # backends a record's 64-bit members are misaddressed (a write of ev_t lands on
        # the ``count`` beside it; Taichi 1.7.4, issue 14), and GPU threads want
        # separate arrays anyway (FieldTrees).
        if records:
            self.pos = ti.Vector.field(3, fp)
            self.vel = ti.Vector.field(3, fp)
            self.tp = ti.field(fp)
            self.nxt = ti.field(ti.i32)
            self.cell = ti.field(ti.i32)
            ti.root.dense(ti.ij, (R, N)).place(self.pos, self.vel, self.tp, self.nxt, self.cell)
            self.ev_t = ti.field(fp)
            self.col_t = ti.field(fp)
            self.ev_x = ti.field(ti.i32)
            self.ev_j = ti.field(ti.i32)
            self.ev_cnt = ti.field(ti.i32)
            self.count = ti.field(ti.i32)
            ti.root.dense(ti.ij, (R, N)).place(self.ev_t, self.col_t, self.ev_x, self.ev_j, self.ev_cnt,
                                                self.count)
            self.img = ti.Vector.field(3, ti.i32)
            self.prv = ti.field(ti.i32)
            ti.root.dense(ti.ij, (R, N)).place(self.img, self.prv)
        else:
            self.pos = T.field(fp, (R, N), n=3)
            self.vel = T.field(fp, (R, N), n=3)
            self.tp = T.field(fp, (R, N))
            self.ev_t = T.field(fp, (R, N))
            self.col_t = T.field(fp, (R, N))
            self.nxt = T.field(ti.i32, (R, N))
            self.cell = T.field(ti.i32, (R, N))
            self.ev_x = T.field(ti.i32, (R, N))
            self.ev_j = T.field(ti.i32, (R, N))
            self.ev_cnt = T.field(ti.i32, (R, N))
            self.count = T.field(ti.i32, (R, N))
            self.img = T.field(ti.i32, (R, N), n=3)
            self.prv = T.field(ti.i32, (R, N))
        self.head = T.field(ti.i32, (R, M * M * M))
        self.ev_k = T.field(ivec, (R, N) if tiny else (1, 1), n=3)
        self.scan_first = T.field(ti.i32, (R, 27) if gather else (1, 1))
        self.scan_image = T.field(ti.i32, (R, 27) if gather else (1, 1))
        self.heap = T.field(ti.i32, (R, N))
        self.hpos = T.field(ti.i32, (R, N))
        T.finalize()
        fpb = 8 if fp == ti.f64 else 4
        # records: hot 7 fp + 2 i32, event 2 fp + 4 i32, cold 4 i32; heap, heap_t,
        # hpos; then the per-cell list heads
        self.bytes_per_particle = ((7 * fpb + 8) + (2 * fpb + 16) + 16 + (fpb + 8)
                                   + (12 if tiny else 0) + (fpb if tc_model else 0) + 4 * M**3 / N
                                   + (2 * 27 * 4 / N if gather else 0))


# ---------------------------------------------------------------- lazy free flight
@ti.func
def position_at(st: ti.template(), r, i, t):
    """Wrapped position of particle i of replica r at time t >= tp: pos + vel (t - tp)."""
    return st.pos[r, i] + st.vel[r, i] * (t - st.tp[r, i])


@ti.func
def move_to(st: ti.template(), r, i, t):
    """Advance particle i's stamp to t (its position follows; velocity unchanged)."""
    st.pos[r, i] = position_at(st, r, i, t)
    st.tp[r, i] = t
