"""The earliest-event reduction (gg_taichi/engine/scheduling.py): a binary min-heap keyed by
(event time, particle index).

The other engine tests see the heap only through the event order; here it is checked directly.
After the rebuild's build (an identity heap keyed INF, then each particle's first key in index
order, one update each, as the event loops make a rebuild's predictions) and after every one of
many key changes (later, earlier, equal, and keys
drawn from a few values so that ties are common), every node must hold its particle's key,
``hpos`` must invert ``heap``, and every parent must come before its children in the
lexicographic order, so the root is the earliest event with ties going to the lower index.
"""

import numpy as np
import pytest

from gg_taichi.backend import ti
from gg_taichi.engine import Box, pool, restitution_law, scheduling
from gg_taichi.engine.prediction import INF


@ti.data_oriented
class _Heap:
    """The four fields the scheduler touches, for one replica of n particles."""

    def __init__(self, n):
        self.n = n
        self.heap = ti.field(ti.i32, shape=(1, n))
        self.heap_t = ti.field(ti.f64, shape=(1, n))
        self.hpos = ti.field(ti.i32, shape=(1, n))
        self.ev_t = ti.field(ti.f64, shape=(1, n))

    @ti.kernel
    def build(self, keys: ti.types.ndarray()):
        for _ in range(1):
            for i in range(self.n):  # the rebuild's identity heap
                scheduling.place(self, 0, i, i, INF)
                self.ev_t[0, i] = INF
            for i in range(self.n):  # then the first predictions, in index order
                self.ev_t[0, i] = keys[i]
                scheduling.heap_update(self, 0, i, ti.static(self.n))

    @ti.kernel
    def update(self, who: ti.types.ndarray(), keys: ti.types.ndarray(), roots: ti.types.ndarray()):
        """Change the keys one after another; roots[u] = the heap's top after change u."""
        for _ in range(1):  # serial: the changes are applied in order
            for u in range(who.shape[0]):
                self.ev_t[0, who[u]] = keys[u]
                scheduling.heap_update(self, 0, who[u], ti.static(self.n))
                roots[u] = self.heap[0, 0]

    def check(self):
        heap, heap_t = self.heap.to_numpy()[0], self.heap_t.to_numpy()[0]
        hpos, ev_t = self.hpos.to_numpy()[0], self.ev_t.to_numpy()[0]
        _check_heap(heap, heap_t, hpos, ev_t)
        return heap, ev_t


def _check_heap(heap, heap_t, hpos, ev_t):
    """One replica's heap: a permutation that ``hpos`` inverts, each node its particle's key, each parent
    before its children in the (time, index) order."""
    n = len(heap)
    assert np.array_equal(np.sort(heap), np.arange(n)), "heap is not a permutation"
    assert np.array_equal(hpos[heap], np.arange(n)), "hpos does not invert heap"
    assert np.array_equal(heap_t, ev_t[heap]), "a node does not hold its particle's key"
    k = np.arange(1, n)
    p = (k - 1) // 2
    before = (heap_t[p] < heap_t[k]) | ((heap_t[p] == heap_t[k]) & (heap[p] < heap[k]))
    assert before.all(), f"heap order broken at nodes {k[~before][:5]}"


def _engine_heaps(eng):
    """Every replica's heap of an engine checked (:func:`_check_heap`); its (R, N) predicted event times."""
    heap, heap_t, hpos, ev_t = (getattr(eng.st, f).to_numpy() for f in ("heap", "heap_t", "hpos", "ev_t"))
    for r in range(eng.R):
        _check_heap(heap[r], heap_t[r], hpos[r], ev_t[r])
    return heap, ev_t


def _earliest(ev_t):
    """Index of the earliest key, the lowest index among equal ones."""
    return int(np.lexsort((np.arange(len(ev_t)), ev_t))[0])


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, 7, 21, 64, 1000])
@pytest.mark.parametrize("ties", [False, True])
def test_heap_order_after_build_and_every_update(n, ties):
    rng = np.random.default_rng(1000 * n + ties)

    def keys(size):
        return rng.integers(0, 4, size).astype(np.float64) if ties else rng.exponential(1.0, size)

    h = _Heap(n)
    h.build(keys(n))
    _, ev_t = h.check()
    assert h.heap.to_numpy()[0, 0] == _earliest(ev_t)
    for _ in range(5):  # batches of changes, the structure checked after each batch
        who = rng.integers(0, n, 4 * n + 3).astype(np.int32)
        new = keys(len(who))
        roots = np.empty(len(who), np.int32)
        ev = h.ev_t.to_numpy()[0]
        h.update(who, new, roots)
        for u in range(len(who)):  # the top after each single change
            ev[who[u]] = new[u]
            assert roots[u] == _earliest(ev), f"wrong top after change {u}"
        _, ev_t = h.check()
        assert np.array_equal(ev_t, ev)


def test_pops_come_out_sorted():
    """Repeatedly moving the top's key into the far future pops in (time, index) order,
    the way the event loop consumes events."""
    n = 200
    rng = np.random.default_rng(7)
    keys = rng.integers(0, 50, n).astype(np.float64)
    h = _Heap(n)
    h.build(keys)
    popped = []
    for _ in range(n):
        top = int(h.heap.to_numpy()[0, 0])
        popped.append(top)
        h.update(np.array([top], np.int32), np.array([1e300]), np.empty(1, np.int32))
    assert popped == list(np.lexsort((np.arange(n), keys)))


def test_an_engines_heap_is_whole_once_the_rebuilds_predictions_are_made():
    """A rebuild leaves every prediction pending (an identity heap keyed INF); the event loop makes them, in
    index order, before its first event. They are not events: none is counted and no time passes; then every
    replica's heap holds each particle's predicted time, its root the earliest. (Where the backend caps an
    invocation's loop iterations the host has made them already.)"""
    n, replicas = 200, 2
    eng = pool.edmd(Box(n, 20.0), restitution_law("constant", value=0.8), replicas=replicas)
    eng.initialize(1.0, "random", 3)
    pending = eng.info.loop_limit is None
    assert (eng.predicted.to_numpy() == (0 if pending else n)).all()
    assert (eng.st.ev_t.to_numpy() >= INF).all() == pending  # f32 holds INF as inf
    eng.advance(0.0)
    assert (eng.predicted.to_numpy() == n).all()
    assert (eng.popped.to_numpy() == 0).all()
    assert (eng.st.n_coll.to_numpy() == 0).all() and (eng.st.n_cross.to_numpy() == 0).all()
    assert (eng.st.t_now.to_numpy() == 0.0).all()
    heap, ev_t = _engine_heaps(eng)
    assert (ev_t > 0).all() and (ev_t < INF).all()  # every particle has an event ahead
    assert [heap[r, 0] for r in range(replicas)] == [_earliest(ev_t[r]) for r in range(replicas)]


def test_a_drift_removal_leaves_its_replicas_predictions_pending_and_the_next_loop_makes_them():
    """A replica whose round-off drift is removed at a sample (deep cooling: the drift grows against the thermal
    speed) has every prediction pending again; the next event loop makes them before any event, and its heap is
    whole again. (Where the backend caps an invocation's loop iterations the host has made them already.)"""
    n, replicas = 200, 2
    eng = pool.edmd(Box(n, 20.0), restitution_law("constant", value=0.5), replicas=replicas)
    eng.initialize(1.0, "random", 3)
    for s in eng.sample(np.concatenate([[0.0], np.geomspace(1.0, 1e18, 60)])):
        if eng.stats.drift_removals:
            break
    assert eng.stats.drift_removals > 0
    predicted = eng.predicted.to_numpy()
    if eng.info.loop_limit is None:
        assert sorted(predicted) == [0] * eng.stats.drift_removals + [n] * (replicas - eng.stats.drift_removals)
    else:
        assert (predicted == n).all()
    events = eng.st.n_coll.to_numpy() + eng.st.n_cross.to_numpy()
    eng.advance(s.time)
    assert (eng.predicted.to_numpy() == n).all()
    assert np.array_equal(eng.st.n_coll.to_numpy() + eng.st.n_cross.to_numpy(), events)  # no event at s.time
    _, ev_t = _engine_heaps(eng)
    assert (ev_t > s.time).all()
