"""Geometry of the scene: number density, volume fraction and the initial fcc lattice.

N hard spheres of radius ``a`` (diameter sigma = 2a) in a periodic cube of edge ``L``
(lengths in the simulation's length unit). The one home of these formulas: the spec's
validation, the engine's placement and the report all call them.

* number density      n = N / L^3
* volume fraction     phi = N (4/3) pi a^3 / L^3 = n pi sigma^3 / 6
* fcc lattice         k = ceil((N/4)^(1/3)) unit cells per side, 4 k^3 sites,
                      nearest-neighbour distance L / (k sqrt 2)
"""

from __future__ import annotations

import math
from typing import NamedTuple

#: random close packing is not a bound; fcc/hcp close packing, pi / (3 sqrt 2), is
PHI_CLOSE_PACKING = math.pi / (3.0 * math.sqrt(2.0))

#: relative margin by which the fcc nearest-neighbour distance must exceed the diameter
LATTICE_MARGIN = 1e-9


def number_density(n_particles, box_length):
    """n = N / L^3 (1/length^3); scalars or NumPy arrays."""
    return n_particles / box_length ** 3


def volume_fraction(n_particles, box_length, radius):
    """phi = N (4/3) pi (a/L)^3 (dimensionless); scalars or NumPy arrays.

    Written with a/L first (< 1/2 for a valid box) so that huge L or a cannot overflow.
    """
    ratio = radius / box_length
    return n_particles * (4.0 / 3.0) * math.pi * ratio ** 3


def icbrt_ceil(x: int) -> int:
    """Smallest integer n >= 1 with n^3 >= x, exactly (no float cube root at the boundary)."""
    n = max(1, int(round(x ** (1.0 / 3.0))))
    while n > 1 and (n - 1) ** 3 >= x:
        n -= 1
    while n ** 3 < x:
        n += 1
    return n


def fcc_cells(n_particles: int) -> int:
    """fcc unit cells per side of the smallest lattice with 4 k^3 >= N sites: k = ceil((N/4)^(1/3))."""
    return icbrt_ceil(-(-int(n_particles) // 4))


class LatticeGeometry(NamedTuple):
    """Initial lattices for N spheres in a box of side L (the engine uses fcc)."""

    fcc_cells: int  #: fcc unit cells per side, ceil((N/4)^(1/3))
    fcc_sites: int  #: 4 fcc_cells^3 >= N
    fcc_nn_distance: float  #: L / fcc_cells / sqrt(2)
    sc_per_side: int  #: simple cubic sites per side, ceil(N^(1/3))
    sc_spacing: float  #: L / sc_per_side
    diameter: float  #: 2 a
    fits: bool  #: fcc_nn_distance > 2 a (1 + LATTICE_MARGIN) (the engine also places a single sphere)
    min_box_length: float  #: smallest L for which the fcc lattice fits


def lattice_geometry(n_particles: int, box_length: float, radius: float) -> LatticeGeometry:
    """fcc (the engine's placement) and simple cubic lattice numbers for N spheres of radius a in L."""
    cells = fcc_cells(n_particles)
    nn = box_length / cells / math.sqrt(2.0)
    sc = icbrt_ceil(int(n_particles))
    dia = 2.0 * radius
    need = dia * (1.0 + LATTICE_MARGIN)
    return LatticeGeometry(
        fcc_cells=cells,
        fcc_sites=4 * cells ** 3,
        fcc_nn_distance=nn,
        sc_per_side=sc,
        sc_spacing=box_length / sc,
        diameter=dia,
        fits=nn > need,
        min_box_length=need * cells * math.sqrt(2.0),
    )
