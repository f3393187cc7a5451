"""An independent EDMD reference in plain NumPy (no cells, no event queue, no engine code).

Two forms of one search over all 27 periodic images of every pair, every particle advanced to
each collision:

* :func:`next_collisions_brute` recomputes every pair's next contact at every collision,
  O(N^2 * 27) a collision: the oracle in its plainest form (2.7 ms a collision at N = 64).
* :func:`next_collisions` keeps every pair's predicted contact time in a flat array and, after a
  collision of i and j, recomputes only the 2N - 3 pairs holding i or j (the others' straight
  flights are unchanged): the same search, O(N * 27) a collision plus an argmin over the pairs,
  ~20x faster at N = 64.  ``test_reference_windows.py`` checks that the two give the same
  collisions.

For small N only (2-64): a test oracle for the engine's collision sequence.
"""

import numpy as np

_SHIFTS = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1).T


def _contact_times(dr0, dv, L, sigma2):
    """(pairs, 27) times to contact from minimum-image separations dr0 and relative velocities dv
    (inf: none); the 27 images around the minimum image."""
    dr = dr0[:, None, :] + _SHIFTS * L  # (pairs, 27, 3)
    dv = dv[:, None, :]
    b = np.einsum("pkd,pkd->pk", dr, dv)
    dv2 = np.einsum("pkd,pkd->pk", dv, dv)
    gap = np.einsum("pkd,pkd->pk", dr, dr) - sigma2
    disc = b * b - dv2 * gap
    ok = (b < 0) & (disc >= 0)
    dt = np.full(b.shape, np.inf)
    np.divide(gap, np.sqrt(disc, where=ok, out=np.zeros_like(disc)) - b, out=dt, where=ok)
    return np.maximum(dt, 0.0, out=dt)


def _collide(v, i, j, rij, law):
    """The collision of i and j at contact vector rij = r_i - r_j: v updated in place."""
    nrm = rij / np.linalg.norm(rij)
    vn = (v[i] - v[j]) @ nrm
    eps = float(law(np.array([-vn]))[0])
    dvel = -0.5 * (1.0 + eps) * vn * nrm
    v[i] += dvel
    v[j] -= dvel


def next_collisions_brute(position, velocity, box_length, radius, law, t0, n_collisions):
    """The next ``n_collisions`` collisions from the state at time t0, every pair searched at
    every collision.

    position, velocity: (N, 3) arrays (positions in any image); law: a callable
    eps(v_n) -> eps on arrays.  Returns a list of (t, i, j, v_i', v_j') with i < j.
    """
    x = np.array(position, dtype=float)
    v = np.array(velocity, dtype=float)
    L = float(box_length)
    sigma2 = (2.0 * radius) ** 2
    iu, ju = np.triu_indices(len(x), 1)
    t = float(t0)
    out = []
    while len(out) < n_collisions:
        dr0 = x[iu] - x[ju]
        dr0 -= L * np.round(dr0 / L)
        dv = v[iu] - v[ju]
        dt = _contact_times(dr0, dv, L, sigma2)
        p, k = np.unravel_index(np.argmin(dt), dt.shape)
        step = dt[p, k]
        # the 27 images around the minimum image are complete only while every
        # relative displacement stays below L/2: fly freely that far, then retry
        horizon = 0.5 * L / max(np.abs(dv).max(), 1e-300)
        if step > horizon:
            if not np.isfinite(horizon) or np.abs(v).max() == 0:
                break
            x += v * horizon
            t += horizon
            continue
        x += v * step
        t += step
        i, j = iu[p], ju[p]
        _collide(v, i, j, dr0[p] + _SHIFTS[k] * L + (v[i] - v[j]) * step, law)
        out.append((t, i, j, v[i].copy(), v[j].copy()))
    return out


def next_collisions(position, velocity, box_length, radius, law, t0, n_collisions):
    """The next ``n_collisions`` collisions from the state at time t0 (as
    :func:`next_collisions_brute`, with the pairs' predictions kept between collisions).

    Every pair p holds the time ``due[p]`` of its next event: its contact, or, when that lies
    beyond the time until which its 27 images are complete (its relative displacement below
    1.5 L - sigma per axis), a fresh search from the state then.  The earliest is taken; its pair is searched
    again from the current state (the step is the one :func:`next_collisions_brute` takes).
    """
    x = np.array(position, dtype=float)
    v = np.array(velocity, dtype=float)
    L = float(box_length)
    sigma2 = (2.0 * radius) ** 2
    n = len(x)
    iu, ju = np.triu_indices(n, 1)
    # the pairs holding each particle
    index = np.full((n, n), -1)
    index[iu, ju] = index[ju, iu] = np.arange(iu.size)
    pairs_of = [np.delete(index[a], a) for a in range(n)]
    # the minimum image has |dr0| <= L/2 per axis, so an image two boxes away along an axis comes
    # within sigma only after that axis' relative displacement reaches 1.5 L - sigma: until then
    # the 27 images are complete
    reach = 1.5 * L - np.sqrt(sigma2)
    assert reach > 0.5 * L, "the 27 images need sigma < L"
    due = np.empty(iu.size)
    is_contact = np.empty(iu.size, dtype=bool)
    image = np.empty((iu.size, 3))  # the image each pair meets first: x_i - x_j + image L
    t = float(t0)

    def search(p):
        """Pairs p from the state at t: their due times and images."""
        d = x[iu[p]] - x[ju[p]]
        r = np.round(d / L)
        dr0 = d - L * r
        dv = v[iu[p]] - v[ju[p]]
        dt = _contact_times(dr0, dv, L, sigma2)
        k = np.argmin(dt, axis=1)
        step = dt[np.arange(len(p)), k]
        horizon = np.divide(reach, np.abs(dv).max(axis=1), out=np.full(len(p), np.inf), where=dv.any(axis=1))
        is_contact[p] = step <= horizon
        due[p] = t + np.where(is_contact[p], step, horizon)
        image[p] = _SHIFTS[k] - r

    search(np.arange(iu.size))
    out = []
    while len(out) < n_collisions:
        p = int(np.argmin(due))
        if not np.isfinite(due[p]):
            break  # nothing moves relative to anything
        if not is_contact[p]:  # its images are stale: fly there and search it again
            x += v * (due[p] - t)
            t = due[p]
            search(np.array([p]))
            continue
        # neither moved otherwise since p's search, so it meets that image first: the step from
        # the state now, by the formula of _contact_times
        i, j = iu[p], ju[p]
        dr, dv = x[i] - x[j] + image[p] * L, v[i] - v[j]
        b, gap = float(dr @ dv), float(dr @ dr) - sigma2
        disc = b * b - float(dv @ dv) * gap
        if not (b < 0 and disc >= 0):  # round-off at a grazing contact: search it again
            search(np.array([p]))
            continue
        step = max(gap / (np.sqrt(disc) - b), 0.0)
        x += v * step
        t += step
        _collide(v, i, j, dr + dv * step, law)
        out.append((t, i, j, v[i].copy(), v[j].copy()))
        search(np.concatenate((pairs_of[i], pairs_of[j])))  # (i, j) twice: the same result
    return out
