"""Cell grid of the periodic box and the per-cell doubly linked lists.

Cells have edge w = L / M >= 2a (a sphere can only touch spheres in the 27
cells around its own before it or they cross a cell face).  At least 3 cells
per side make the 27 neighbours distinct; for smaller boxes (M = 1 or 2) the
same 27 offsets are scanned with an explicit image shift each, so every
periodic image within reach is still seen exactly once (the "tiny box" mode).

Also here: the 27 neighbours of a cell with their periodic images, and a particle's
crossing of a cell face (the event that moves it between lists).
"""


import math
from dataclasses import dataclass

from ..backend import ti
from .state import move_to


@dataclass(frozen=True)
class CellGrid:
    """Geometry of the grid: M cells of edge ``width`` per side of a box of edge L."""

    box_length: float
    cells_per_side: int

    @property
    def width(self) -> float:
        return self.box_length / self.cells_per_side

    @property
    def tiny(self) -> bool:
        """Fewer than 3 cells per side: offsets repeat cells, images are tracked."""
        return self.cells_per_side < 3

    @classmethod
    def for_box(cls, box_length: float, radius: float, cell_factor: float = 1.0) -> "CellGrid":
        """The finest grid with edge >= cell_factor * 2a (cell_factor >= 1)."""
        if cell_factor < 1.0:
            raise ValueError("engine.cell_factor must be >= 1 (cells at least one diameter wide)")
        m = int(math.floor(box_length / (2.0 * radius * cell_factor) * (1 - 1e-12)))
        return cls(box_length, max(1, m))


@ti.func
def cell_coords(c, M):
    """Linear cell index -> integer coordinates (cx, cy, cz)."""
    return ti.Vector([c // (M * M), (c // M) % M, c % M])


@ti.func
def cell_linear(cc, M):
    return (cc[0] * M + cc[1]) * M + cc[2]


@ti.func
def cell_of_position(x, width, M):
    """Cell coordinates of a wrapped position, clamped into the grid (round-off)."""
    cc = ti.Vector([0, 0, 0])
    for d in ti.static(range(3)):
        cc[d] = ti.min(ti.max(ti.cast(ti.floor(x[d] / width), ti.i32), 0), M - 1)
    return cc


@ti.func
def cells_clear(st: ti.template(), r, n_cells):
    """Empty every cell of replica r; n_cells = M^3, a kernel argument: with a compile-time trip
    count LLVM unrolls the loop, which costs compile time and buys nothing (issue 19)."""
    for c in range(n_cells):
        st.head[r, c] = -1


@ti.func
def cell_insert(st: ti.template(), r, i, c):
    """Push particle i at the front of cell c's list."""
    h = st.head[r, c]
    st.nxt[r, i] = h
    st.prv[r, i] = -1
    if h >= 0:
        st.prv[r, h] = i
    st.head[r, c] = i
    st.cell[r, i] = c


@ti.func
def cell_remove(st: ti.template(), r, i):
    """Unlink particle i from its cell's list in O(1)."""
    p = st.prv[r, i]
    n = st.nxt[r, i]
    if p >= 0:
        st.nxt[r, p] = n
    else:
        st.head[r, st.cell[r, i]] = n
    if n >= 0:
        st.prv[r, n] = p


@ti.func
def neighbour_offset(o):
    """The o-th of the 27 neighbour offsets in {-1, 0, 1}^3."""
    return ti.Vector([o // 9 - 1, (o // 3) % 3 - 1, o % 3 - 1])


@ti.func
def wrap(c, M):
    """Cell coordinate c in [-1, M] wrapped into the grid, and the image it crossed (-1, 0, 1)."""
    k = 0
    if c < 0:
        k = -1
    elif c >= M:
        k = 1
    return c - k * M, k


@ti.func
def neighbour(st: ti.template(), cc, o):
    """Cell o (offset in {-1,0,1}^3) next to cc: its linear index, image shift [length] and
    image offset (-1, 0, 1 per axis)."""
    M = ti.static(st.M)
    L = ti.static(st.box_length)
    nc = cc + o
    shift = ti.Vector([0.0, 0.0, 0.0], dt=st.fp)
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
    return cell_linear(nc, M), shift, ks


# Field updates in the event loop are written a = a + b, never a += b: Taichi compiles
# += on a field to an atomic (a locked instruction, a CAS loop for floats), which the
# serial per-replica loop does not need (issue 8).
@ti.func
def cross(st: ti.template(), r, i, code, t):
    """Cell crossing of particle i at time t through face ``code`` = 2 d + up: list
    update, and at the box's faces the wrap and the image count."""
    M = ti.static(st.M)
    L = ti.static(st.box_length)
    move_to(st, r, i, t)
    d = code // 2
    cc = cell_coords(st.cell[r, i], M)
    cell_remove(st, r, i)
    cc[d] += 2 * (code % 2) - 1  # arithmetic, not a branch on the face's side (a coin flip)
    if cc[d] == M:
        cc[d] = 0
        st.pos[r, i][d] = st.pos[r, i][d] - L
        st.img[r, i][d] = st.img[r, i][d] + 1
    elif cc[d] < 0:
        cc[d] = M - 1
        st.pos[r, i][d] = st.pos[r, i][d] + L
        st.img[r, i][d] = st.img[r, i][d] - 1
    cell_insert(st, r, i, cell_linear(cc, M))
    st.n_cross[r] = st.n_cross[r] + 1
