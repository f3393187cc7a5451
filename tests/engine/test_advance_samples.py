"""Sampling inside the event loop (EDMD.advance_samples): the bits of a launch per sample (EDMD.sample)."""

import math

import numpy as np
import pytest

from gg_taichi import backend
from gg_taichi.engine import Box, pool, restitution_law
from gg_taichi.engine.edmd import SampleBlock


def _engine(n, L, eps, replicas, seed, **kw):
    e = pool.edmd(Box(n, L), restitution_law("constant", value=eps), replicas=replicas, **kw)
    e.initialize(1.0, "random", seed)
    return e


def _blocked(eng, grid, uniform, log, size):
    """(positions at the uniform times, (pos, vel, counts, virial) at the log times), blocks of ``size``."""
    dtype = np.float64 if eng.info.precision == "f64" else np.float32
    rows = pool.uniform_rows(eng.R, size, eng._N, dtype)  # one device field for every block (and test)
    ups, logs = [], []
    for k0 in range(0, grid.size, size):
        sl = slice(k0, k0 + size)
        u, lg = uniform[sl], log[sl]
        us = np.where(u, np.cumsum(u) - 1, -1)
        ls = np.where(lg, np.cumsum(lg) - 1, -1)
        blk = SampleBlock.allocate(eng.R, eng._N, us, ls, dtype, upos=rows)
        eng.advance_samples(grid[sl], blk)
        u_rows = blk.upos.to_numpy()
        ups += [u_rows[:, s] for s in us[us >= 0]]
        logs += [(blk.lpos[:, s], blk.lvel[:, s], blk.lcounts[:, s], blk.lvirial[:, s]) for s in ls[ls >= 0]]
    return ups, logs


def _compare(make, grid, uniform, log, size):
    """(the samples of EDMD.sample, the drift removals it made, the engine that ran in blocks: the pool's
    same engine, started again)."""
    sampler = make()
    ref = list(sampler.sample(grid))
    removed = sampler.stats.drift_removals
    eng = make()
    ups, logs = _blocked(eng, grid, uniform, log, size)
    f = ups[0].dtype if ups else logs[0][0].dtype
    ru = [s for s, u in zip(ref, uniform) if u]
    rl = [s for s, lg in zip(ref, log) if lg]
    assert len(ru) == len(ups) and len(rl) == len(logs)
    for s, u in zip(ru, ups):
        assert np.array_equal(u, s.position.astype(f))
    for s, (p, v, c, w) in zip(rl, logs):
        assert np.array_equal(p, s.position.astype(f)) and np.array_equal(v, s.velocity.astype(f))
        assert np.array_equal(c[:, 0], s.n_collisions) and np.array_equal(c[:, 1], s.n_crossings)
        assert np.array_equal(c[:, 2], s.n_stale)
        if s.virial is not None:
            assert np.array_equal(w, s.virial.astype(f))
    return ref, removed, eng


def test_blocks_give_the_bits_of_a_launch_per_sample():
    """f64 here; f32 and Vulkan in tests/test_backends.py (a process per backend)."""
    precision = "f64"
    backend.init("cpu", precision)
    t_log = np.concatenate([[0.0], np.geomspace(0.01, 300.0, 40)])
    t_uni = np.arange(0.0, 40.0, 0.25)
    grid = np.union1d(t_log, t_uni)
    ref, _, eng = _compare(lambda: _engine(300, 24.0, 0.8, 3, 7, track_virial=True), grid, np.isin(grid, t_uni),
                           np.isin(grid, t_log), size=37)
    assert ref[-1].n_collisions.min() > 3000  # a cooled gas, many events between samples
    assert eng.stats.calls >= math.ceil(grid.size / 37)


def test_deep_cooling_removes_the_same_drifts():
    """The drift check runs inside the kernel at every sample: same removals, same bits."""
    backend.init("cpu", "f64")
    times = np.concatenate([[0.0], np.geomspace(1.0, 1e18, 60)])
    ref, removed, eng = _compare(lambda: _engine(200, 20.0, 0.5, 2, 3), times, np.zeros(times.size, bool),
                                 np.ones(times.size, bool), size=16)
    assert (ref[-1].velocity ** 2).mean() < 1e-30
    assert eng.stats.drift_removals == removed > 0


def test_small_event_chunks_resume_mid_block():
    """A launch that runs out of its event chunk ends mid-block; the next goes on where it stopped."""
    backend.init("cpu", "f64")
    grid = np.linspace(0.0, 50.0, 26)
    a = _engine(100, 16.0, 0.9, 2, 1)
    blk = SampleBlock.allocate(2, 100, -np.ones(26), np.arange(26), np.float64)
    a.advance_samples(grid, blk, chunk_events=50)
    assert a.stats.calls > 20
    ref = list(_engine(100, 16.0, 0.9, 2, 1).sample(grid))
    assert all(np.array_equal(blk.lvel[:, k], s.velocity) for k, s in enumerate(ref))


def test_times_before_now_are_refused():
    backend.init("cpu", "f64")
    e = _engine(50, 12.0, 0.9, 1, 2)
    e.advance(5.0)
    blk = SampleBlock.allocate(1, 50, [-1], [0], np.float64)
    with pytest.raises(ValueError, match="before the current time"):
        e.advance_samples(np.array([1.0]), blk)
    with pytest.raises(ValueError, match="before the current time"):
        next(e.sample([1.0]))
    blk3 = SampleBlock.allocate(1, 50, [-1, -1, -1], [0, 1, 2], np.float64)
    with pytest.raises(ValueError, match="sorted"):  # the kernel walks the times in order
        e.advance_samples(np.array([6.0, 9.0, 7.0]), blk3)


def test_a_time_after_the_last_event_but_before_the_last_stop_is_sampled_as_a_fresh_engine_samples_it(monkeypatch):
    """The check reads the replicas' t_now only for a time before the latest stop asked for (t_now <= that stop):
    a time between the last event and that stop is still accepted, and gives the fresh engine's sample; a time at
    or after every stop asked for is checked without a device read."""
    backend.init("cpu", "f64")
    e = _engine(50, 12.0, 0.9, 1, 2)
    e.advance(5.0)
    t_now = float(e.st.t_now.to_numpy().max())
    assert t_now < 5.0
    t = 0.5 * (t_now + 5.0)
    (s,) = list(e.sample([t]))
    (ref,) = list(_engine(50, 12.0, 0.9, 1, 2).sample([t]))
    assert np.array_equal(s.position, ref.position) and np.array_equal(s.velocity, ref.velocity)

    def no_read():
        raise AssertionError("t_now read for a time after every stop")

    monkeypatch.setattr(e.st.t_now, "to_numpy", no_read)
    blk = SampleBlock.allocate(1, 50, [-1], [0], np.float64)
    e.advance_samples(np.array([6.0]), blk)
    (late,) = list(e.sample([7.0]))
    assert late.time == 7.0


@pytest.mark.slow
def test_a_capped_backends_launches_give_the_bits_of_one_launch(monkeypatch):
    """Where a backend caps an invocation's loop iterations (lavapipe), placement, the rebuild's predictions
    (the host's ranges, ``_predict_range``) and the events go in small launches, and a block is sampled a launch
    per sample: the CPU with that cap, and the CPU without it, give the same bits (drift removals included)."""
    import dataclasses

    from gg_taichi.engine import EDMD

    info = backend.init("cpu", "f64")
    times = np.concatenate([[0.0], np.geomspace(0.5, 1e12, 30)])
    ref, removed, _ = _compare(lambda: _engine(200, 20.0, 0.5, 2, 3), times, np.zeros(times.size, bool),
                               np.ones(times.size, bool), size=16)
    monkeypatch.setattr(backend, "ensure", lambda *a, **k: dataclasses.replace(info, loop_limit=65535))
    capped = EDMD(Box(200, 20.0), restitution_law("constant", value=0.5), replicas=2)
    capped.initialize(1.0, "random", 3)
    assert (capped.predicted.to_numpy() == 200).all()  # the host predicted, in ranges
    assert capped._predict_chunk < 200 and capped._event_chunk < 100
    blk = SampleBlock.allocate(2, 200, -np.ones(times.size), np.arange(times.size), np.float64)
    assert capped.advance_samples(times, blk) == removed > 0
    assert capped.stats.calls > 10 * times.size
    for k, s in enumerate(ref):
        assert np.array_equal(blk.lpos[:, k], s.position) and np.array_equal(blk.lvel[:, k], s.velocity), k
        assert np.array_equal(blk.lcounts[:, k, 0], s.n_collisions), k


def test_a_replica_stopped_for_its_drift_while_another_has_finished_the_block():
    """Replica 0, at rest (no events), reaches the block's end in the launch in which replica 1 stops at a sample
    to have its drift removed (a tolerance of 1e-300: its round-off is drift). The finished replica's next sample
    is past the block's end: the host once read the times there (an IndexError in deep-cooling, R = 8, on one
    card). Same bits and removals as a launch per sample."""
    backend.init("cpu", "f64")

    def make():
        e = pool.edmd(Box(100, 16.0), restitution_law("constant", value=0.8), replicas=2, momentum_tolerance=1e-300)
        s = _engine(100, 16.0, 0.8, 1, 4).snapshot(0.0)
        e.set_state(np.repeat(s.position, 2, axis=0), np.stack([np.zeros_like(s.velocity[0]), s.velocity[0]]))
        return e

    grid = np.linspace(0.0, 20.0, 21)
    ref, removed, eng = _compare(make, grid, np.zeros(grid.size, bool), np.ones(grid.size, bool), size=grid.size)
    assert ref[-1].n_collisions[0] == 0 < ref[-1].n_collisions[1]
    assert eng.stats.drift_removals == removed > 0
