"""The two compiled forms of the cell scan (gg_taichi/engine/prediction.py, ``predict``).

Up to ``GATHER_MAX_N`` particles the scan first gathers the occupied cells, then tests their
particles; above it, it branches on each cell.  Both visit the same cells and particles in the
same order, so they must give the same collisions, bit for bit.  The engine's other tests run
small boxes, i.e. only the gathered form; here the branchy form is forced at small N and
compared with it, including a tiny box (fewer than 3 cells per side, offsets repeat cells).
"""

import numpy as np
import pytest

from gg_taichi.engine import Box, ConstantRestitution, pool, prediction

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out


def _run(n, box_length, eps, seed, t_end):
    eng = pool.edmd(Box(n, box_length), ConstantRestitution(eps), replicas=2, record_events=3000)
    eng.initialize(1.0, "random", seed=seed)
    samples = list(eng.sample(np.linspace(0.0, t_end, 5)[1:]))
    return eng, samples, eng.event_log()


@pytest.mark.parametrize("n, box_length, eps, t_end", [
    (400, 30.0, 0.8, 40.0),   # 14 cells per side
    (40, 9.0, 0.9, 20.0),     # 4 cells per side: every scan wraps
    (6, 5.5, 1.0, 50.0),      # 2 cells per side: the tiny-box mode
])
def test_gathered_and_branchy_scans_give_the_same_bits(monkeypatch, n, box_length, eps, t_end):
    gathered, s_g, log_g = _run(n, box_length, eps, 11, t_end)
    monkeypatch.setattr(prediction, "GATHER_MAX_N", 0)
    branchy, s_b, log_b = _run(n, box_length, eps, 11, t_end)
    assert gathered._gather and not branchy._gather
    assert gathered.grid.cells_per_side == branchy.grid.cells_per_side
    assert s_g[-1].n_collisions.min() > 50, "too few collisions to compare"
    for a, b in zip(s_g, s_b):
        assert np.array_equal(a.position, b.position)
        assert np.array_equal(a.velocity, b.velocity)
        assert np.array_equal(a.n_collisions, b.n_collisions)
        assert np.array_equal(a.n_crossings, b.n_crossings)
    for a, b in zip(log_g, log_b):
        for key in ("t", "i", "j"):
            assert np.array_equal(a[key], b[key])
