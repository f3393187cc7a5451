"""The initial state: non-overlapping positions and Maxwellian velocities at exactly T0.

Positions come from random sequential addition in the kernel (:func:`place_random`: a
uniform draw is kept when it overlaps no sphere placed before) or from the sites of an
fcc lattice on the host (:func:`fcc_positions`; the lattice's size and fit are
``theory.geometry``'s).  Velocities are Gaussian (:func:`draw_velocity`), then shifted
to zero momentum and scaled to T0 = m <v^2> / 3 exactly (:func:`thermalize`).  Every draw
is keyed by (seed, replica, particle or attempt, stream) of the counter-based generator
(:mod:`.rng`), so each replica differs, a rerun gives the same bits and an ensemble split
over engines (``replica_offset``) gives the bits of one run.
"""

import numpy as np

from ..backend import ti
from ..theory.geometry import lattice_geometry
from . import cells, rng
from .sampling import velocity_sums

#: the generator streams of the start (the counter's last word)
STREAM_POSITION = 1
STREAM_VELOCITY = 2


class PlacementError(ValueError):
    """Random placement could not fit the spheres (use a lattice), or the lattice does not fit."""


def fcc_positions(box, seed: int, replica: int) -> np.ndarray:
    """(N, 3) sites of the smallest fcc lattice filling the box (random subset if fewer) [length].

    ``box``: an :class:`~gg_taichi.engine.edmd.Box`.  The lattice has k = ceil((N/4)^(1/3))
    unit cells per side (``theory.geometry.fcc_cells``), sites offset by a quarter cell.
    The subset is drawn with NumPy's Philox keyed by (seed, replica), so it is
    reproducible.  Raises :class:`PlacementError` when neighbours would overlap
    (``lattice_geometry(...).fits``); a single sphere always fits.
    """
    N, L = box.n_particles, box.box_length
    geo = lattice_geometry(N, L, box.radius)
    k = geo.fcc_cells
    a = L / k
    if not geo.fits and N > 1:
        raise PlacementError(
            f"an fcc lattice of {geo.fcc_sites} sites does not fit N = {N} spheres of radius "
            f"{box.radius} in L = {L}; lower system.n_particles or enlarge the box")
    base = np.array([[0, 0, 0], [0, .5, .5], [.5, 0, .5], [.5, .5, 0]])
    g = np.stack(np.meshgrid(np.arange(k), np.arange(k), np.arange(k), indexing="ij"), -1).reshape(-1, 3)
    sites = ((g[:, None, :] + base[None, :, :]).reshape(-1, 3) + 0.25) * a
    if len(sites) > N:
        gen = np.random.Generator(np.random.Philox(key=[seed & (2**64 - 1), replica]))
        sites = sites[np.sort(gen.choice(len(sites), N, replace=False))]
    return sites


@ti.func
def place_random(st: ti.template(), attempts: ti.template(), jammed: ti.template(), r, seed_lo, seed_hi,
                 offset, max_attempts, i0, i1, n_cells):
    """Random sequential addition of particles i0..i1-1 of replica r (i0 = 0: an empty box at
    t = 0; n_cells = M^3).  Draws keyed by (seed, replica, attempt); ``attempts[r]`` goes on counting across
    calls, so any split into ranges gives the same positions.  A replica that reaches
    ``max_attempts`` gets ``jammed[r] = 1`` and places no more."""
    M = ti.static(st.M)
    L = ti.static(st.box_length)
    if i0 == 0:
        jammed[r] = 0
        attempts[r] = 0
        st.t_now[r] = 0.0
        cells.cells_clear(st, r, n_cells)
    attempt = attempts[r]
    if jammed[r] == 0:
        for i in range(i0, i1):
            placed = 0
            while placed == 0 and attempt < max_attempts:
                a_lo = ti.cast(attempt & ti.i64(0xFFFFFFFF), ti.u32)
                a_hi = ti.cast(attempt >> 32, ti.u32)
                rr = ti.u32(r + offset)
                x = ti.Vector([0.0, 0.0, 0.0], dt=st.fp)
                for q in range(2):  # one call site of the generator: a smaller kernel
                    ua, ub = rng.uniform4(seed_lo, seed_hi, a_lo, a_hi | ti.u32(q * 0x40000000),
                                          rr, ti.u32(STREAM_POSITION))
                    if q == 0:
                        x[0] = ua * L
                        x[1] = ub * L
                    else:
                        x[2] = ua * L
                attempt += 1
                cc = cells.cell_of_position(x, ti.static(st.width), M)
                ok = 1
                for o in range(27):
                    c, shift, _ks = cells.neighbour(st, cc, cells.neighbour_offset(o))
                    j = st.head[r, c]
                    while j >= 0:
                        dx = x - st.pos[r, j] - shift
                        if dx.dot(dx) < ti.static(st.sigma2) * (1.0 + 1e-12):
                            ok = 0
                        j = st.nxt[r, j]
                if ok == 1:
                    st.pos[r, i] = x
                    st.img[r, i] = ti.Vector([0, 0, 0])
                    cells.cell_insert(st, r, i, cells.cell_linear(cc, M))
                    placed = 1
            if placed == 0:
                # a flag, not a kernel-scope `failed += 1`: SPIR-V lowers that reduction
                # so that inside this divergent loop it ends the loop for every thread
                # after a few particles (lavapipe: 3 of 500 placed, no error)
                jammed[r] = 1
                break
    attempts[r] = attempt


@ti.func
def draw_velocity(st: ti.template(), r, i, seed_lo, seed_hi, offset):
    """Particle i of replica r gets a standard-normal velocity keyed by (seed, replica, i)."""
    rr = ti.u32(r + offset)
    g = ti.Vector([0.0, 0.0, 0.0], dt=st.fp)
    for q in range(2):  # one call site of the generator: a smaller kernel
        ga, gb = rng.normal2(seed_lo, seed_hi, ti.u32(i), ti.u32(q), rr, ti.u32(STREAM_VELOCITY))
        if q == 0:
            g[0] = ga
            g[1] = gb
        else:
            g[2] = ga
    st.vel[r, i] = g


@ti.func
def thermalize(st: ti.template(), r, temperature, remove_drift):
    """Replica r's velocities shifted to zero mean (if ``remove_drift``: N > 1) and scaled to
    m <v^2> / 3 = temperature exactly (serial sums: reproducible bits)."""
    zero = ti.Vector([0.0, 0.0, 0.0], dt=st.fp)
    mean = zero
    if remove_drift:
        sv, _sv2 = velocity_sums(st, r, zero)
        mean = sv / st.N
    _sv, v2 = velocity_sums(st, r, mean)
    scale = ti.sqrt(3.0 * st.N * temperature / ti.static(st.mass) / v2) if v2 > 0 else 0.0
    for i in range(st.N):
        st.vel[r, i] = (st.vel[r, i] - mean) * scale
