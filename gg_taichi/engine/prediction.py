"""Event prediction: when does a pair touch, when does a particle leave its cell.

``pair_collision_dt`` and ``crossing_dt`` are pure functions of relative coordinates.
The pair time uses the numerically stable form of Bannerman et al. (J. Comput. Chem.
35, 2014): an overlapping pair that approaches collides now (dt = 0), an overlapping
pair that recedes is left alone, and the root is taken without cancellation.

``predict`` finds a particle's earliest event over the state (the cell scan) and
schedules it.  A predicted collision goes stale when its partner collides first: the
prediction keeps the partner's collision count (``ev_cnt``), and :func:`stale` compares
it, so stale events are never searched for, only recognised when they come up.
"""


from ..backend import ti
from . import cells, scheduling
from .state import position_at

INF = 1e300

#: up to this many particles the cell scan gathers the occupied cells before testing pairs:
#: faster while the state (~160 B per particle) fits in a core's L2 cache, slower beyond
#: (10^3 and 10^4: +4 %; 10^5: -11 %; 10^6: -9 %; docs/performance.md, lever 20)
GATHER_MAX_N = 1 << 14


@ti.func
def pair_collision_dt(dr, dv, sigma2):
    """Time until |dr + dv t| = sigma, or INF if the pair does not meet.

    dr = r_i - r_j, dv = v_i - v_j at a common time; sigma2 = (2a)^2.
    Approaching (b = dr.dv < 0) is required; dt = (|dr|^2 - sigma^2) /
    (-b + sqrt(b^2 - |dv|^2 (|dr|^2 - sigma^2))), clamped at 0 for overlaps.
    """
    dt = INF
    b = dr.dot(dv)
    if b < 0.0:
        dv2 = dv.dot(dv)
        gap = dr.dot(dr) - sigma2
        disc = b * b - dv2 * gap
        if disc >= 0.0:
            dt = ti.max(gap / (-b + ti.sqrt(disc)), 0.0)
    return dt


@ti.func
def crossing_dt(x, v, lo, hi):
    """Time until coordinate x (moving at v) leaves [lo, hi]; INF if v = 0.

    Returns (dt, up) with up = 1 for the upper face.  Clamped at 0: a particle a
    round-off outside its cell crosses at once, which keeps cells consistent.
    Selects, not branches: the sign of v is a coin flip from one event to the
    next, so a branch on it is mispredicted half the time (issue 8).
    """
    moving = v != 0.0
    bound = hi if v > 0.0 else lo
    dt = ti.max((bound - x) / (v if moving else 1.0), 0.0)
    return (dt if moving else INF), (1 if v > 0.0 else 0)


@ti.func
def stale(st: ti.template(), r, i, j):
    """True when i's predicted partner j has collided since the prediction."""
    return st.count[r, j] != st.ev_cnt[r, i]


@ti.func
def scan_cell(st: ti.template(), r, i, j, t, xi, vi, ks, best, partner, best_k):
    """Pair tests of i (at xi, vi at time t) against the list of a cell from its first
    particle j, the cell's image offset ks; the earliest collision so far is kept."""
    shift = ti.cast(ks, st.fp) * ti.static(st.box_length)
    while j >= 0:
        if j != i:
            xj = position_at(st, r, j, t) + shift
            dt = pair_collision_dt(xi - xj, vi - st.vel[r, j], st.sigma2)
            if dt < INF and t + dt < best:
                best = t + dt
                partner = j
                if ti.static(st.tiny):
                    best_k = st.img[r, i] - st.img[r, j] + ks
        j = st.nxt[r, j]
    return best, partner, best_k


@ti.func
def predict(st: ti.template(), r, i, face):
    """Earliest event of particle i from the replica's current time; heap updated.

    face < 0: full scan of the 27 cells around i.  face = 2 d + up >= 0:
    i has just crossed that face, its trajectory is unchanged, so a still
    valid collision candidate is kept and only the 9 newly adjacent cells
    are scanned (the other 18 were scanned before; cells are >= 2a wide).
    """
    M = ti.static(st.M)
    w = ti.static(st.width)
    t = st.t_now[r]
    xi = position_at(st, r, i, t)
    vi = st.vel[r, i]
    cc = cells.cell_coords(st.cell[r, i], M)
    t_cross = INF
    code = -1
    for d in ti.static(range(3)):
        lo = cc[d] * w
        dt, up = crossing_dt(xi[d], vi[d], lo, lo + w)
        if dt < t_cross:
            t_cross = dt
            code = 2 * d + up
    t_cross = t + t_cross if t_cross < INF else INF
    best = INF  # absolute time of the collision candidate
    partner = -1
    best_k = ti.Vector([0, 0, 0])
    if face >= 0:
        j0 = st.ev_j[r, i]
        if j0 >= 0 and not stale(st, r, i, j0):
            best = st.col_t[r, i]
            partner = j0
            if ti.static(st.tiny):
                best_k = st.ev_k[r, i]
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
        nx, kx = cells.wrap(cc[0] + ox, M)
        for oy in range(lo[1], hi[1] + 1):
            ny, ky = cells.wrap(cc[1] + oy, M)
            base = (nx * M + ny) * M
            kxy = (kx + 1) * 9 + (ky + 1) * 3 + 1
            for oz in range(lo[2], hi[2] + 1):
                nz, kz = cells.wrap(cc[2] + oz, M)
                j = st.head[r, base + nz]
                if ti.static(st.gather):
                    st.scan_first[r, n_occ] = j
                    st.scan_image[r, n_occ] = kxy + kz
                    n_occ += 1 if j >= 0 else 0
                elif j >= 0:
                    best, partner, best_k = scan_cell(
                        st, r, i, j, t, xi, vi, ti.Vector([kx, ky, kz]), best, partner, best_k)
    if ti.static(st.gather):
        for q in range(n_occ):
            kq = st.scan_image[r, q]
            best, partner, best_k = scan_cell(
                st, r, i, st.scan_first[r, q], t, xi, vi,
                ti.Vector([kq // 9 - 1, (kq // 3) % 3 - 1, kq % 3 - 1]), best, partner, best_k)
    st.col_t[r, i] = best
    st.ev_j[r, i] = partner
    if partner >= 0:
        st.ev_cnt[r, i] = st.count[r, partner]
        if ti.static(st.tiny):
            st.ev_k[r, i] = best_k
    if t_cross < best:
        st.ev_t[r, i] = t_cross
        st.ev_x[r, i] = code
    else:
        st.ev_t[r, i] = best
        st.ev_x[r, i] = -1
    scheduling.heap_update(st, r, i, ti.static(st.N))
