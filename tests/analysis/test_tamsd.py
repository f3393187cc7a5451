"""Tests of gg_taichi.analysis.tamsd (paper Eq. 3, EB, aging, chunking, memory)."""

import time as _time
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gg_taichi.analysis import aging, amplitude_scatter, eb_parameter, ergodicity_breaking, log_spaced_steps, tamsd


def direct_tamsd(x, m, k):
    """Direct double sum: trapezoidal rule of Eq. 3 over j = 0..K-m of |x[j+m] - x[j]|^2."""
    d = [float((x[j + m] - x[j]) @ (x[j + m] - x[j])) for j in range(k - m + 1)]
    if len(d) == 1:
        return d[0]
    return (sum(d) - 0.5 * (d[0] + d[-1])) / (k - m)


def _random_walk(rng, shape, scale=1.0):
    steps = rng.normal(size=shape) * scale
    steps[:, 0] = rng.uniform(-50, 50, size=(shape[0],) + shape[2:])
    return np.cumsum(steps, axis=1)


def test_matches_direct_double_sum():
    rng = np.random.default_rng(10)
    x = _random_walk(rng, (2, 41, 5, 3))
    dt = 0.25
    res = tamsd(x, dt, lags=np.arange(1, 41) * dt, lengths=np.arange(1, 41) * dt,
                keep_per_particle=True)
    assert res.mean.shape == (40, 40)
    for r in range(2):
        for i in range(5):
            for a, k in enumerate(res.length_steps):
                for b, m in enumerate(res.lag_steps):
                    got = res.per_particle[r, i, a, b]
                    if m > k:
                        assert np.isnan(got)
                    else:
                        assert got == pytest.approx(direct_tamsd(x[r, :, i], m, k), rel=1e-10)
    ok = np.isfinite(res.mean)
    np.testing.assert_allclose(res.mean[ok], res.per_particle.mean(axis=(0, 1))[ok], rtol=1e-12)


@settings(max_examples=25, deadline=None)
@given(n_time=st.integers(2, 30), n_part=st.integers(1, 4), seed=st.integers(0, 2**32 - 1),
       chunk=st.integers(1, 4))
def test_property_direct_sum(n_time, n_part, seed, chunk):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n_time, n_part, 3)) * 3.0
    lags = rng.integers(1, n_time, size=3)
    lengths = rng.integers(1, n_time, size=3)
    res = tamsd(x, 1.0, lags=lags, lengths=lengths, keep_per_particle=True, chunk_size=chunk)
    for i in range(n_part):
        for a, k in enumerate(res.length_steps):
            for b, m in enumerate(res.lag_steps):
                if m <= k:
                    assert res.per_particle[0, i, a, b] == pytest.approx(
                        direct_tamsd(x[:, i], m, k), rel=1e-9, abs=1e-9)


def test_ballistic_gives_lag_squared():
    rng = np.random.default_rng(11)
    dt = 0.1
    t = np.arange(200) * dt
    v = rng.normal(size=(3, 7, 3))
    x = rng.uniform(0, 40, size=(3, 1, 7, 3)) + v[:, None] * t[None, :, None, None]
    res = tamsd(x, dt, keep_per_particle=True)
    v2 = np.sum(v**2, axis=-1)                       # (R, N)
    expected = v2[:, :, None, None] * res.lags[None, None, None, :] ** 2
    ok = res.lag_steps[None, :] <= res.length_steps[:, None]
    np.testing.assert_allclose(res.per_particle[..., ok], np.broadcast_to(expected, res.per_particle.shape)[..., ok],
                               rtol=1e-9)
    # same speed for every particle -> EB = 0
    xs = np.sqrt(2.0) * v / np.linalg.norm(v, axis=-1, keepdims=True)
    xx = xs[:, None] * t[None, :, None, None]
    r2 = tamsd(xx, dt)
    np.testing.assert_allclose(r2.mean[ok], 2.0 * np.broadcast_to(r2.lags**2, ok.shape)[ok], rtol=1e-9)
    np.testing.assert_allclose(r2.eb[ok], 0.0, atol=1e-9)


def test_constant_gives_zero():
    x = np.full((2, 50, 4, 3), 17.5)
    res = tamsd(x, 1.0)
    ok = np.isfinite(res.mean)
    assert ok.sum() > 0
    np.testing.assert_array_equal(res.mean[ok], 0.0)
    np.testing.assert_array_equal(res.sem[ok], 0.0)


def test_lag_equal_length_is_msd():
    """delta^2(Delta -> t) = R^2(t) (the paper's limit)."""
    rng = np.random.default_rng(12)
    x = _random_walk(rng, (1, 64, 30, 3))
    res = tamsd(x, 1.0, lags=[8, 63], lengths=[8, 63], keep_per_particle=True)
    for a, k in enumerate(res.length_steps):
        b = list(res.lag_steps).index(k)
        r2 = np.sum((x[0, k] - x[0, 0]) ** 2, axis=-1)
        np.testing.assert_allclose(res.per_particle[0, :, a, b], r2, rtol=1e-10)


def test_chunked_equals_unchunked_and_input_types(tmp_path):
    rng = np.random.default_rng(13)
    x = _random_walk(rng, (2, 120, 23, 3))
    ref = tamsd(x, 0.5, keep_per_particle=True, chunk_size=23)
    for kw in ({"chunk_size": 1}, {"chunk_size": 5}, {"chunk_size": 9, "block_size": 2},
               {"max_memory": 24 * 120 * 6, "block_size": 1}, {"block_bytes": 1}):
        got = tamsd(x, 0.5, keep_per_particle=True, **kw)
        for name in ("mean", "sem", "eb", "eb_sem", "per_replica", "per_particle"):
            np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=1e-10, atol=1e-12,
                                       err_msg=name)
    mm = np.lib.format.open_memmap(tmp_path / "x.npy", mode="w+", dtype=np.float64, shape=x.shape)
    mm[...] = x
    mm.flush()
    got = tamsd(np.load(tmp_path / "x.npy", mmap_mode="r"), 0.5, chunk_size=4)
    np.testing.assert_allclose(got.mean, ref.mean, rtol=1e-10)
    xr = pytest.importorskip("xarray")
    da = xr.DataArray(x, dims=("replica", "time", "particle", "xyz"))
    np.testing.assert_allclose(tamsd(da, 0.5, chunk_size=7).mean, ref.mean, rtol=1e-10)
    single = tamsd(x[0], 0.5)
    np.testing.assert_allclose(single.mean, ref.per_replica[0], rtol=1e-10)
    assert single.n_replicas == 1 and single.error_method == "particles"
    # R = 1: SE and EB error come from the chunk-combined central moments (M2..M4)
    for c in (1, 4, 10):
        chunked = tamsd(x[0], 0.5, chunk_size=c)
        for name in ("mean", "sem", "eb", "eb_sem"):
            np.testing.assert_allclose(getattr(chunked, name), getattr(single, name), rtol=1e-9,
                                       atol=1e-12, err_msg=name)


def test_sem_and_eb_conventions():
    rng = np.random.default_rng(14)
    x = _random_walk(rng, (3, 40, 11, 3))
    res = tamsd(x, 1.0, keep_per_particle=True)
    ok = np.isfinite(res.mean)
    pp = res.per_particle
    np.testing.assert_allclose(res.sem[ok], (pp.mean(axis=1).std(axis=0, ddof=1) / np.sqrt(3))[ok], rtol=1e-9)
    pooled = pp.reshape(-1, *pp.shape[2:])
    np.testing.assert_allclose(res.eb[ok], eb_parameter(pooled)[ok], rtol=1e-9)
    np.testing.assert_allclose(res.eb_per_replica[:, ok], eb_parameter(pp, axis=1)[:, ok], rtol=1e-9)
    eb = ergodicity_breaking(res)
    np.testing.assert_allclose(eb.sem[ok], (res.eb_per_replica.std(axis=0, ddof=1) / np.sqrt(3))[ok],
                               rtol=1e-9)
    one = tamsd(x[:1], 1.0, keep_per_particle=True)
    p1 = one.per_particle[0]
    np.testing.assert_allclose(one.sem[ok], (p1.std(axis=0, ddof=1) / np.sqrt(11))[ok], rtol=1e-9)
    xi = amplitude_scatter(res, res.lengths[-1], res.lags[3])
    assert xi.shape == (33,)
    assert xi.mean() == pytest.approx(1.0)
    assert np.var(xi) == pytest.approx(res.eb[-1, 3], rel=1e-9)
    with pytest.raises(ValueError):
        amplitude_scatter(tamsd(x, 1.0), 10, 2)


def test_eb_single_replica_sem_coverage():
    """Lag = length: delta^2 = |x_K - x_0|^2 ~ chi^2_3 -> EB = 2/3; the delta-method SE is right."""
    rng = np.random.default_rng(15)
    ebs, sems = [], []
    for _ in range(300):
        x = _random_walk(rng, (1, 5, 150, 3))
        res = tamsd(x, 1.0, lags=[4], lengths=[4])
        ebs.append(res.eb[0, 0])
        sems.append(res.eb_sem[0, 0])
    assert np.mean(ebs) == pytest.approx(2 / 3, abs=0.03)
    assert np.mean(sems) == pytest.approx(np.std(ebs), rel=0.2)


def test_brownian_eb_and_ergodicity():
    """Brownian motion: <delta^2> = 6 D Delta = <R^2>, EB ~ 4 Delta / (9 t) in 3D (Delta << t)."""
    rng = np.random.default_rng(16)
    x = _random_walk(rng, (1, 2001, 300, 3), scale=np.sqrt(2 * 0.5))  # D = 0.5, dt = 1
    res = tamsd(x, 1.0, lags=[1, 10, 20], lengths=[2000])
    z = (res.mean[0] - 3.0 * res.lags) / res.sem[0]
    assert np.all(np.abs(z) < 5)
    expected_eb = 4 * res.lags / (9 * 2000)
    assert np.all(np.abs(res.eb[0] - expected_eb) < 5 * res.eb_sem[0])
    assert res.eb[0, 2] > 3 * res.eb[0, 0]


def test_aging_curve():
    """Ballistic motion with velocity v (1 + t/tau)^-1: TAMSD decays with length at fixed lag."""
    rng = np.random.default_rng(17)
    t = np.arange(401, dtype=float)
    # x(t) = v tau ln(1 + t/tau): speed decays
    v = rng.normal(size=(50, 3))
    x = (v[None] * (10 * np.log1p(t / 10))[:, None, None])
    res = tamsd(x, 1.0, lags=[1, 4], lengths=[4, 16, 64, 256, 400])
    lengths, mean, sem = aging(res, 4)
    np.testing.assert_array_equal(lengths, [4, 16, 64, 256, 400])
    assert np.all(np.diff(mean) < 0)
    lengths1, mean1, _ = aging(res, 1)
    assert lengths1.size == 5 and np.all(mean1 < mean)


def test_log_spaced_steps_and_validation():
    s = log_spaced_steps(1000, 20)
    assert s[0] == 1 and s[-1] == 1000 and np.all(np.diff(s) > 0) and s.size <= 20
    x = np.zeros((1, 10, 2, 3))
    with pytest.raises(ValueError):
        tamsd(x, 1.0, lengths=[20])
    with pytest.raises(ValueError):
        tamsd(x, 1.0, lags=[0.2])
    with pytest.raises(ValueError):
        tamsd(np.zeros((10, 3)), 1.0)
    res = tamsd(x, 0.5, lags=[0.5, 0.6, 1.4], lengths=[4.49])
    np.testing.assert_array_equal(res.lag_steps, [1, 3])
    np.testing.assert_array_equal(res.lengths, [4.5])
    ds = res.to_xarray()
    assert ds["tamsd"].dims == ("length", "lag")


def test_peak_memory_bounded_by_chunking():
    """A 58 MB input goes through within an 8 MB working-memory budget (tracemalloc)."""
    rng = np.random.default_rng(18)
    n_time, n_part = 4000, 1200
    x = np.cumsum(rng.normal(size=(1, n_time, n_part, 3)).astype(np.float32), axis=1)
    lags = log_spaced_steps(n_time - 1, 12)
    lengths = log_spaced_steps(n_time - 1, 8)
    budget = 8e6
    t0 = _time.perf_counter()
    tracemalloc.start()
    try:
        res = tamsd(x, 1.0, lags=lags, lengths=lengths, max_memory=budget)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    elapsed = _time.perf_counter() - t0
    print(f"tracemalloc peak {peak / 1e6:.1f} MB for a {x.nbytes / 1e6:.0f} MB input")
    assert peak < 1.3 * budget, peak
    assert peak < x.nbytes / 5
    assert np.all(np.isfinite(res.mean[res.lag_steps[None, :] <= res.length_steps[:, None]]))
    assert elapsed < 30
