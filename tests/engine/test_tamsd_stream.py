"""The streaming TAMSD (engine/tamsd_stream.py) against the full-history trapezoid of analysis.tamsd (the oracle)."""

import numpy as np
import pytest

from gg_taichi import backend
from gg_taichi.analysis.tamsd import lag_levels, log_spaced_steps, tamsd, tamsd_from_traces


@pytest.fixture(scope="module", autouse=True)
def _cpu():
    backend.init("cpu", "f64")


def _stream(x, lags, lengths, window, block):
    from gg_taichi.engine.tamsd_stream import TamsdStream

    R, n, N, _ = x.shape
    s = TamsdStream(R, N, n, lags, lengths, lag_levels(lags, window), window)
    for j0 in range(0, n, block):
        s.add(np.ascontiguousarray(x[:, j0:j0 + block]))
    return s.values()


def _walk(R=2, n=401, N=50, seed=1):
    return np.cumsum(np.random.default_rng(seed).normal(size=(R, n, N, 3)), axis=1)


def test_lags_below_the_window_are_the_oracle_to_round_off():
    x = _walk()
    ref = tamsd(x, 0.5, keep_per_particle=True)
    got = _stream(x, ref.lag_steps, ref.length_steps, window=512, block=64)  # every lag below the window
    assert np.array_equal(np.isnan(got), np.isnan(ref.per_particle))
    np.testing.assert_allclose(got, ref.per_particle, rtol=1e-12, equal_nan=True)
    res = tamsd_from_traces(got, 0.5, ref.lag_steps, ref.length_steps)
    np.testing.assert_allclose(res.mean, ref.mean, rtol=1e-12)
    np.testing.assert_allclose(res.eb, ref.eb, rtol=1e-9)
    np.testing.assert_allclose(res.sem, ref.sem, rtol=1e-9)
    np.testing.assert_allclose(res.lags, ref.lags)


def test_blocks_of_any_size_give_the_same_bits():
    x = _walk(n=301)
    lags, lengths = log_spaced_steps(300, 20), log_spaced_steps(300, 8)
    a = _stream(x, lags, lengths, window=8, block=300)
    for block in (1, 7, 64):
        assert np.array_equal(_stream(x, lags, lengths, window=8, block=block), a, equal_nan=True)


def test_straight_lines_are_exact_at_every_level():
    """x = v t: every increment of lag m is |v m|^2, so every quadrature over origins is exact -- a wrong
    weight of the first, the last or the remainder beyond the last origin would show."""
    n = 1001
    v = np.array([0.3, -0.2, 0.1])
    x = np.broadcast_to(np.arange(n)[None, :, None, None] * v, (1, n, 3, 3)).copy()
    lags, lengths = log_spaced_steps(1000, 24), log_spaced_steps(1000, 10)
    got = _stream(x, lags, lengths, window=4, block=128)  # coarse: origins every 2^l samples
    assert lag_levels(lags, 4).max() >= 8
    expect = (np.outer(np.ones(lengths.size), lags.astype(float) ** 2) * (v @ v))
    expect[lags[None, :] > lengths[:, None]] = np.nan
    for r in range(1):
        for i in range(3):
            np.testing.assert_allclose(got[r, i], expect, rtol=1e-12, equal_nan=True)


def test_coarse_origins_stay_close_to_the_oracle_on_a_random_walk():
    """Beyond the window the origins thin out (every 2^l-th); for Brownian increments the mean stays
    within a small fraction of its SE -- the paper scene's measurement is in docs/performance.md."""
    x = _walk(R=4, n=1025, N=200, seed=3)
    ref = tamsd(x, 1.0)
    got = tamsd_from_traces(_stream(x, ref.lag_steps, ref.length_steps, window=64, block=256), 1.0,
                            ref.lag_steps, ref.length_steps)
    ok = np.isfinite(ref.mean)
    assert np.max(np.abs(got.mean - ref.mean)[ok] / ref.sem[ok]) < 0.3
    coarse = lag_levels(ref.lag_steps, 64) > 0
    assert coarse.any() and not np.allclose(got.mean[:, coarse], ref.mean[:, coarse], rtol=1e-12, equal_nan=True)


def test_bad_levels_and_lengths_are_refused():
    from gg_taichi.engine.tamsd_stream import TamsdStream

    lags, lengths = np.array([1, 10, 100]), np.array([100])
    with pytest.raises(ValueError, match="window - 1"):
        TamsdStream(1, 2, 101, lags, lengths, np.zeros(3), 16)  # lag 100 needs level >= 3 at window 16
    with pytest.raises(ValueError, match="power of 2"):
        TamsdStream(1, 2, 101, lags, lengths, lag_levels(lags, 12), 12)
    with pytest.raises(ValueError, match="lengths must lie"):
        TamsdStream(1, 2, 100, lags, lengths, lag_levels(lags, 16), 16)
    s = TamsdStream(1, 2, 101, lags, lengths, lag_levels(lags, 16), 16)
    with pytest.raises(ValueError, match="uniform samples fed"):
        s.add(np.zeros((1, 102, 2, 3)))


def test_the_window_grows_to_the_memory_budget():
    """analysis.stream_window: at least WINDOW; larger while the ensemble's history fits the budget; no larger
    than every lag exact needs."""
    from gg_taichi.analysis.tamsd import WINDOW, stream_window

    paper = log_spaced_steps(10_000, 32)  # the default experiment's lags
    assert stream_window(4 * 1000, paper) == WINDOW == 128  # 98 MB at 128; 172 MB at 256 > 128 MB
    assert stream_window(4 * 1000, paper, budget=200e6) == 256
    small = log_spaced_steps(3000, 32)
    w = stream_window(3 * 300, small)
    assert w > small.max() and lag_levels(small, w).max() == 0 and w // 2 <= small.max()  # every lag exact, no more
    assert stream_window(10**7, paper) == WINDOW  # a budget too small for anything: the floor
