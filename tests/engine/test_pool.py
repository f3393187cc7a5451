"""engine.pool: a reused engine gives the bits of a new one, and is reused only where its compiled
configuration matches (issue 19)."""

import numpy as np
import pytest

from gg_taichi import backend
from gg_taichi.engine import EDMD, Box, Regularization, pool, restitution_law
from gg_taichi.engine.tamsd_stream import TamsdStream

TIMES = [0.5, 2.0, 6.0]


def _run(eng, seed, temperature=1.0):
    """Positions, velocities and collision counts at TIMES from a fresh start."""
    eng.initialize(temperature, "random", seed)
    out = [(s.position, s.velocity, s.n_collisions) for s in eng.sample(TIMES)]
    return [np.stack(a) for a in zip(*out)]


def _same(a, b):
    return all(np.array_equal(x, y) for x, y in zip(a, b))


def test_reused_engine_gives_the_bits_of_a_new_one():
    box = Box(200, 16.0)
    law_a = restitution_law("constant", value=0.8)
    law_b = restitution_law("constant", value=0.6)
    fresh = _run(EDMD(box, law_a, replicas=2), seed=3)  # a new instance: the reference
    eng = pool.edmd(box, law_b, 2)
    other = _run(eng, seed=5, temperature=2.0)  # another scene's values first
    again = pool.edmd(box, law_a, 2)
    assert again is eng  # one compiled engine for both scenes
    assert _same(_run(again, seed=3), fresh)  # ... and the first scene's bits, as a new engine gives them
    assert not _same(other, fresh)
    assert eng.stats.calls > 0


def test_another_configuration_gets_another_engine():
    law = restitution_law("constant", value=0.8)
    a = pool.edmd(Box(200, 16.0), law, 2)
    assert pool.edmd(Box(200, 16.0), law, 1) is not a  # replicas are compiled in
    assert pool.edmd(Box(201, 16.0), law, 2) is not a  # so are N, L ...
    assert pool.edmd(Box(200, 16.0), law, 2, track_virial=True) is not a  # ... and the outputs' flags
    visco = pool.edmd(Box(200, 16.0), restitution_law("viscoelastic", c1=0.1, c2=0.0), 2)
    assert visco is not a and visco.law.kind != a.law.kind
    tc = pool.edmd(Box(200, 16.0), law, 2, regularization=Regularization(tc=1e-3))
    assert tc is not a and tc.reg.tc == 1e-3
    assert pool.edmd(Box(200, 16.0), law, 2, regularization=Regularization(tc=2e-3)) is tc  # tc's value is not
    assert tc.reg.tc == 2e-3 and pool.edmd(Box(200, 16.0), law, 2) is a


def test_configure_refuses_what_is_compiled_in():
    eng = pool.edmd(Box(200, 16.0), restitution_law("constant", value=0.8), 2)
    with pytest.raises(ValueError, match="compiled in"):
        eng.configure(restitution_law("viscoelastic", c1=0.1, c2=0.0))
    with pytest.raises(ValueError, match="compiled in"):
        eng.configure(restitution_law("constant", value=0.8), Regularization(v_star=0.1))
    eng.configure(restitution_law("constant", value=0.5))
    with pytest.raises(RuntimeError, match="initialize"):  # a reconfigured engine starts again
        eng.advance(1.0)


def test_reset_stream_gives_the_values_of_a_new_one():
    rng = np.random.default_rng(0)
    lags, lengths, levels = [1, 2, 5], [6, 9], [0, 0, 1]
    xs = [np.cumsum(rng.normal(size=(2, 10, 7, 3)), axis=1) for _ in range(2)]
    stream = pool.tamsd_stream(2, 7, 10, lags, lengths, levels, 4)
    stream.add(xs[0])
    first = stream.values()
    again = pool.tamsd_stream(2, 7, 10, lags, lengths, levels, 4)
    assert again is stream and again.n_done == 0
    again.add(xs[1])
    fresh = TamsdStream(2, 7, 10, lags, lengths, levels, 4)
    fresh.add(xs[1])
    assert np.array_equal(again.values(), fresh.values(), equal_nan=True)
    assert not np.array_equal(first, fresh.values(), equal_nan=True)


def test_a_new_backend_empties_the_pool(monkeypatch):
    rows = pool.uniform_rows(1, 2, 3, np.float64)
    assert pool.uniform_rows(1, 2, 3, np.float64) is rows
    assert pool.uniform_rows(1, 2, 3, np.float32) is not rows
    now = backend.generation()
    monkeypatch.setattr(backend, "generation", lambda: now + 1)  # as after a Taichi re-init: its fields are gone
    assert pool.uniform_rows(1, 2, 3, np.float64) is not rows
    assert pool.size() == 1
