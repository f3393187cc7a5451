"""Cell grid of the periodic box and the per-cell doubly linked lists.

Cells have edge w = L / M >= 2a (a sphere can only touch spheres in the 27
cells around its own before it or they cross a cell face).  At least 3 cells
per side make the 27 neighbours distinct; for smaller boxes (M = 1 or 2) the
same 27 offsets are scanned with an explicit image shift each, so every
periodic image within reach is still seen exactly once (the "tiny box" mode).
"""


import math
from dataclasses import dataclass

from ..backend import ti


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
def cells_clear(st: ti.template(), r):
    """Empty every cell of replica r."""
    for c in range(st.M * st.M * st.M):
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
