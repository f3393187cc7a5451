"""The SBM kernel's normals (gg_taichi.sbm.normals): Philox4x32-7, the ziggurat tables, the distribution."""

import numpy as np
import pytest
from scipy import stats

from gg_taichi import backend
from gg_taichi.engine import rng


@pytest.fixture(scope="module")
def zn():
    backend.ensure()
    from gg_taichi.sbm import normals as sbm_normals

    return sbm_normals


def test_philox_rounds_twin_and_kernel(zn):
    """The NumPy twin with 10 rounds is the KAT-checked engine twin; the 7-round kernel is the twin's."""
    from gg_taichi.backend import ti

    counters = np.array([[0, 0, 0, 0], [1, 2, 3, 4], [0xFFFFFFFF, 7, 0x80000000, 12345]], dtype=np.uint32)
    key = np.array([0xA4093822, 0x299F31D0], dtype=np.uint32)
    np.testing.assert_array_equal(zn.philox4x32_numpy(counters, np.broadcast_to(key, (3, 2)), 10),
                                  rng.philox4x32_numpy(counters, np.broadcast_to(key, (3, 2))))

    @ti.kernel
    def run(c: ti.types.ndarray(dtype=ti.u32, ndim=2), out: ti.types.ndarray(dtype=ti.u32, ndim=2),
            k0: ti.u32, k1: ti.u32):
        for i in range(c.shape[0]):
            w0, w1, w2, w3 = zn.philox4x32_7(c[i, 0], c[i, 1], c[i, 2], c[i, 3], k0, k1)
            out[i, 0], out[i, 1], out[i, 2], out[i, 3] = w0, w1, w2, w3

    out = np.zeros_like(counters)
    run(counters, out, int(key[0]), int(key[1]))
    want = zn.philox4x32_numpy(counters, np.broadcast_to(key, (3, 2)), 7)
    np.testing.assert_array_equal(out, want)
    assert not np.array_equal(want, zn.philox4x32_numpy(counters, np.broadcast_to(key, (3, 2)), 10))


def test_ziggurat_layers_have_equal_area(zn):
    k, w, f = zn.ziggurat_tables()
    x = w * zn.ZIG_SCALE  # right edges x_i; x_127 = r
    assert x[127] == pytest.approx(zn.ZIG_R) and k[1] == 0
    # layer i (1..127): x_i (f(x_{i-1}) - f(x_i)) = v, with f(x_0) = 1 (r and v are given to
    # 13 digits: the top layer absorbs their rounding, 1e-9 relative)
    np.testing.assert_allclose(x[1:] * (f[:-1] - f[1:]), zn.ZIG_V, rtol=1e-8)
    # base strip: r f(r) + tail = v (the normal's unnormalised density exp(-x^2/2))
    tail = np.sqrt(np.pi / 2) * stats.norm.sf(zn.ZIG_R) * 2
    assert zn.ZIG_R * np.exp(-0.5 * zn.ZIG_R**2) + tail == pytest.approx(zn.ZIG_V, rel=1e-9)
    np.testing.assert_allclose(f[1:], np.exp(-0.5 * x[1:] ** 2), rtol=1e-12)


def test_ziggurat_normals_are_standard_normal_and_independent(zn):
    """4.2e6 draws: moments to the 8th within 4 sigma, chi-square over 200 equiprobable bins,
    the tail fraction beyond r, and no correlation between the six normals of a step or
    between neighbouring walkers."""
    out = np.zeros((700_000, 6))
    zn.sample_normals(out, zn.ziggurat_tables(), 12345, 678)
    z = out.ravel()
    n = z.size
    for p, exact in ((1, 0.0), (2, 1.0), (3, 0.0), (4, 3.0), (6, 15.0), (8, 105.0)):
        sd = np.sqrt(stats.norm.moment(2 * p) - exact**2)
        assert abs((z**p).mean() - exact) < 4 * sd / np.sqrt(n), p
    edges = stats.norm.ppf(np.linspace(0, 1, 201))
    counts = np.histogram(z, edges)[0]
    assert stats.chisquare(counts).pvalue > 1e-4
    tail = (np.abs(z) > zn.ZIG_R).mean()
    p_tail = 2 * stats.norm.sf(zn.ZIG_R)
    assert abs(tail - p_tail) < 4 * np.sqrt(p_tail / n)
    assert np.abs(z).max() < 7
    c = np.corrcoef(out.T)  # the six normals of one counter
    assert np.all(np.abs(c[np.triu_indices(6, 1)]) < 4 / np.sqrt(out.shape[0]))
    lag = (out[1:] * out[:-1]).mean(0)  # neighbouring walkers
    assert np.all(np.abs(lag) < 4 / np.sqrt(out.shape[0]))
