"""Event prediction: when does a pair touch, when does a particle leave its cell.

Both are pure functions of relative coordinates; the engine calls them from the
event loop.  The pair time uses the numerically stable form of Bannerman et
al. (J. Comput. Chem. 35, 2014): an overlapping pair that approaches collides
now (dt = 0), an overlapping pair that recedes is left alone, and the root is
taken without cancellation.
"""


from ..backend import ti

INF = 1e300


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
