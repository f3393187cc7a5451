"""Earliest-event reduction: a binary min-heap of particles per replica.

Keys are (event time, particle index), compared lexicographically, so
simultaneous events are ordered by particle index: ties are broken
deterministically.  The heap holds one entry per particle (its earliest
predicted event) and keeps each key in its node (``heap_t``), so sifting
compares contiguous keys instead of chasing particle indices into ``ev_t``.
"""

from ..backend import ti


@ti.func
def _before(ta, a, tb, b):
    return ta < tb or (ta == tb and a < b)


@ti.func
def place(st: ti.template(), r, k, i, t):
    st.heap[r, k] = i
    st.heap_t[r, k] = t
    st.hpos[r, i] = k


@ti.func
def sift_up(st: ti.template(), r, k):
    i = st.heap[r, k]
    t = st.heap_t[r, k]
    while k > 0:
        parent = (k - 1) >> 1
        tp = st.heap_t[r, parent]
        p = st.heap[r, parent]
        if _before(t, i, tp, p):
            place(st, r, k, p, tp)
            k = parent
        else:
            break
    place(st, r, k, i, t)


@ti.func
def sift_down(st: ti.template(), r, k, n):
    i = st.heap[r, k]
    t = st.heap_t[r, k]
    while True:
        c = 2 * k + 1
        if c >= n:
            break
        tc = st.heap_t[r, c]
        jc = st.heap[r, c]
        if c + 1 < n:
            t2 = st.heap_t[r, c + 1]
            j2 = st.heap[r, c + 1]
            if _before(t2, j2, tc, jc):
                c += 1
                tc = t2
                jc = j2
        if _before(tc, jc, t, i):
            place(st, r, k, jc, tc)
            k = c
        else:
            break
    place(st, r, k, i, t)


@ti.func
def heap_update(st: ti.template(), r, i, n):
    """Restore heap order after particle i's key ``ev_t`` changed."""
    k = st.hpos[r, i]
    t = st.ev_t[r, i]
    st.heap_t[r, k] = t
    if k > 0 and _before(t, i, st.heap_t[r, (k - 1) >> 1], st.heap[r, (k - 1) >> 1]):
        sift_up(st, r, k)
    else:
        sift_down(st, r, k, n)
