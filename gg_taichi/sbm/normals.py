"""Standard normals for the SBM kernel without transcendentals: a ziggurat on Philox words.

Box-Muller costs a log, a square root and a sine/cosine pair per two normals; on this CPU
that is ~80 % of an exact SBM step (docs/performance.md, SBM).  The ziggurat of Marsaglia &
Tsang (J. Stat. Softw. 5, 8, 2000; 128 layers, r = 3.442619855899) returns ~98.8 % of its
normals from one table look-up, a compare and a multiply; the rest go through the exact
wedge test or Marsaglia's exact tail method, with fresh Philox words.

One 32-bit word per normal, in disjoint bits (so the layer does not correlate with the
value, Doornik's objection to the original, which reused the low bits of one integer):
bits 0-6 the layer, bit 7 the sign, bits 8-31 the magnitude u + 1/2 on a 2^-24 grid.
Draws are keyed like every draw of the package: Philox4x32 counter (walker, step, replica,
stream), so results do not depend on thread order; a fallback j of normal n of a step uses
the counter's last word ``STREAM_ZIG_FALLBACK + 64 n + j`` (j < 64 000 000 for all practical
purposes: a fallback loop runs ~1.02 times on average).

:func:`philox4x32_7` is Philox4x32 with 7 rounds: the fewest rounds with which Philox4x32
passes all of TestU01's BigCrush (Salmon et al., SC'11, Table 2: "Crush-resistant" with 7;
10 is their default "with safety margin").  The SBM kernel's normals only have to be
independent Gaussians to the precision of moments of 10^5-10^7 walkers; the tests check
the normals' moments to the 8th, a chi-square over 200 bins, the tail fraction and the
lag correlations over 4 * 10^6 draws.
"""

import math

import numpy as np

from ..backend import ti
from ..engine import rng

#: the last counter word of fallback draws (normal n, attempt j): STREAM_ZIG_FALLBACK + 64 n + j
STREAM_ZIG_FALLBACK = 0x00010000
ZIG_R = 3.442619855899  # right edge of the base layer
ZIG_V = 9.91256303526217e-3  # area of each layer
ZIG_SCALE = 16777216.0  # 2^24: the magnitude grid


def ziggurat_tables(dtype=np.float64) -> np.ndarray:
    """(3, 128): k (acceptance bound on u + 1/2), w (x per unit of u), f (density at the edge).

    Marsaglia & Tsang's ``zigset`` with m1 = 2^24: layer i spans x in [0, x_i], x_127 = r;
    k[i] = x_{i-1}/x_i m1 (the part of layer i under the layer above), k[0] = r/q m1 for the
    base strip of width q = v/f(r) (tail included), k[1] = 0.
    """
    m1 = ZIG_SCALE
    dn = tn = ZIG_R
    q = ZIG_V / math.exp(-0.5 * dn * dn)
    k = np.zeros(128)
    w = np.zeros(128)
    f = np.zeros(128)
    k[0] = dn / q * m1
    k[1] = 0.0
    w[0] = q / m1
    w[127] = dn / m1
    f[0] = 1.0
    f[127] = math.exp(-0.5 * dn * dn)
    for i in range(126, 0, -1):
        dn = math.sqrt(-2.0 * math.log(ZIG_V / dn + math.exp(-0.5 * dn * dn)))
        k[i + 1] = dn / tn * m1
        tn = dn
        f[i] = math.exp(-0.5 * dn * dn)
        w[i] = dn / m1
    return np.stack([k, w, f]).astype(dtype)


@ti.func
def _mulhilo(a, m):
    p = ti.cast(a, ti.u64) * ti.cast(m, ti.u64)
    return ti.cast(p >> ti.u64(32), ti.u32), ti.cast(p & ti.u64(rng.MASK32), ti.u32)


@ti.func
def philox4x32_7(c0, c1, c2, c3, k0, k1):
    """Seven Philox rounds (:func:`gg_taichi.engine.rng.philox4x32` runs ten): counter, key -> 4 words."""
    for rnd in ti.static(range(7)):
        if ti.static(rnd > 0):
            k0 = k0 + ti.u32(rng.PHILOX_W0)
            k1 = k1 + ti.u32(rng.PHILOX_W1)
        hi0, lo0 = _mulhilo(c0, ti.u32(rng.PHILOX_M0))
        hi1, lo1 = _mulhilo(c2, ti.u32(rng.PHILOX_M1))
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
    return c0, c1, c2, c3


def philox4x32_numpy(counter, key, rounds: int) -> np.ndarray:
    """NumPy twin of Philox4x32 with ``rounds`` rounds (10: :func:`rng.philox4x32_numpy`)."""
    c = np.array(counter, dtype=np.uint64) & rng.MASK32
    k = np.array(key, dtype=np.uint64) & rng.MASK32
    c0, c1, c2, c3 = (c[..., n] for n in range(4))
    k0, k1 = k[..., 0], k[..., 1]
    for rnd in range(rounds):
        if rnd:
            k0 = (k0 + rng.PHILOX_W0) & rng.MASK32
            k1 = (k1 + rng.PHILOX_W1) & rng.MASK32
        p0 = c0 * rng.PHILOX_M0
        p1 = c2 * rng.PHILOX_M1
        c0, c1, c2, c3 = ((p1 >> 32) ^ c1 ^ k0), (p1 & rng.MASK32), ((p0 >> 32) ^ c3 ^ k1), (p0 & rng.MASK32)
    return np.stack([c0, c1, c2, c3], axis=-1).astype(np.uint32)


@ti.func
def _u01(word):
    """Uniform in (0, 1) from the top 24 bits of a word (default float type)."""
    return (ti.cast(word >> ti.u32(8), float) + 0.5) * (1.0 / ZIG_SCALE)


@ti.func
def _log32(u):
    """log in f32, cast back to the working precision: SPIR-V (Vulkan, Metal) has no 64-bit log, and the
    tail of a rare (~1 %) slow-path draw needs no more than f32's 1e-7."""
    return ti.cast(ti.log(ti.cast(u, ti.f32)), float)


@ti.func
def _exp32(x):
    """exp in f32 (see :func:`_log32`): the wedge test's curve height, compared with a 24-bit uniform."""
    return ti.cast(ti.exp(ti.cast(x, ti.f32)), float)


@ti.func
def ziggurat_fast(word, zig: ti.template()):
    """The fast path: (normal, accepted) from one word; branch-free (~98.8 % accepted)."""
    iz = ti.cast(word & ti.u32(127), ti.i32)
    uu = ti.cast(word >> ti.u32(8), float) + 0.5
    x = uu * zig[1, iz]
    return ti.select((word >> ti.u32(7)) & ti.u32(1) != ti.u32(0), -x, x), uu < zig[0, iz]


@ti.func
def ziggurat_slow(word, zig: ti.template(), k0, k1, c0, c1, c2, n):
    """The whole ziggurat for a word the fast path rejected: wedge test or tail, fresh
    candidates from Philox-7 at counter (c0, c1, c2, STREAM_ZIG_FALLBACK + 64 n + attempt)."""
    iz = ti.cast(word & ti.u32(127), ti.i32)
    neg = (word >> ti.u32(7)) & ti.u32(1)
    uu = ti.cast(word >> ti.u32(8), float) + 0.5
    x = uu * zig[1, iz]
    done = uu < zig[0, iz]
    attempt = ti.u32(0)
    while not done:
        attempt += ti.u32(1)
        f0, f1, f2, _f3 = philox4x32_7(c0, c1, c2, ti.u32(STREAM_ZIG_FALLBACK) + ti.u32(64) * n + attempt, k0, k1)
        if iz == 0:
            # the tail beyond r (Marsaglia 1964): t = -log(U1)/r, accept if -2 log(U2) > t^2;
            # a rejection retries the tail (it must: the tail's probability is already spent)
            t = -_log32(_u01(f1)) / ZIG_R
            y = -_log32(_u01(f2))
            if y + y >= t * t:
                x = ZIG_R + t
                done = True
        else:
            if zig[2, iz] + _u01(f1) * (zig[2, iz - 1] - zig[2, iz]) < _exp32(-0.5 * x * x):
                done = True  # under the curve in the wedge
            else:  # a fresh candidate
                iz = ti.cast(f0 & ti.u32(127), ti.i32)
                neg = (f0 >> ti.u32(7)) & ti.u32(1)
                uu = ti.cast(f0 >> ti.u32(8), float) + 0.5
                x = uu * zig[1, iz]
                done = uu < zig[0, iz]
    return ti.select(neg != ti.u32(0), -x, x)


@ti.func
def ziggurat6(w0, w1, w2, w3, w4, w5, zig: ti.template(), k0, k1, c0, c1, c2):
    """Six normals (normal n from word w_n): the six fast paths straight-line, and one
    rarely taken branch (~7 % of calls) into the slow path of those rejected, so that the
    hot code stays free of loops."""
    z0, a0 = ziggurat_fast(w0, zig)
    z1, a1 = ziggurat_fast(w1, zig)
    z2, a2 = ziggurat_fast(w2, zig)
    z3, a3 = ziggurat_fast(w3, zig)
    z4, a4 = ziggurat_fast(w4, zig)
    z5, a5 = ziggurat_fast(w5, zig)
    # rejected normals as a bit mask; one inlined copy of the slow path serves them all
    # (six copies made the hot loop ~1.7x slower: docs/performance.md)
    mask = (ti.select(a0, 0, 1) | ti.select(a1, 0, 2) | ti.select(a2, 0, 4) | ti.select(a3, 0, 8)
            | ti.select(a4, 0, 16) | ti.select(a5, 0, 32))
    while mask != 0:
        j = 0
        while (mask >> j) & 1 == 0:
            j += 1
        mask = mask & ~(1 << j)
        w = ti.select(j == 0, w0, ti.select(j == 1, w1, ti.select(j == 2, w2, ti.select(j == 3, w3,
                      ti.select(j == 4, w4, w5)))))
        z = ziggurat_slow(w, zig, k0, k1, c0, c1, c2, ti.cast(j, ti.u32))
        if j == 0:
            z0 = z
        elif j == 1:
            z1 = z
        elif j == 2:
            z2 = z
        elif j == 3:
            z3 = z
        elif j == 4:
            z4 = z
        else:
            z5 = z
    return z0, z1, z2, z3, z4, z5


@ti.func
def ziggurat3(w0, w1, w2, zig: ti.template(), k0, k1, c0, c1, c2):
    """Three normals, as :func:`ziggurat6` (normals 0-2)."""
    z0, a0 = ziggurat_fast(w0, zig)
    z1, a1 = ziggurat_fast(w1, zig)
    z2, a2 = ziggurat_fast(w2, zig)
    mask = ti.select(a0, 0, 1) | ti.select(a1, 0, 2) | ti.select(a2, 0, 4)
    while mask != 0:
        j = 0
        while (mask >> j) & 1 == 0:
            j += 1
        mask = mask & ~(1 << j)
        z = ziggurat_slow(ti.select(j == 0, w0, ti.select(j == 1, w1, w2)), zig, k0, k1, c0, c1, c2,
                          ti.cast(j, ti.u32))
        if j == 0:
            z0 = z
        elif j == 1:
            z1 = z
        else:
            z2 = z
    return z0, z1, z2


@ti.kernel
def sample_normals(out: ti.types.ndarray(ndim=2), zig: ti.types.ndarray(ndim=2), seed_lo: ti.u32,
                   seed_hi: ti.u32):
    """out[i, 0..5] = the six normals of the SBM kernel's counter (i, step 0, replica 0) (tests)."""
    for i in range(out.shape[0]):
        w0, w1, w2, w3 = philox4x32_7(ti.u32(i), ti.u32(0), ti.u32(0), ti.u32(7), seed_lo, seed_hi)
        w4, w5, _w6, _w7 = philox4x32_7(ti.u32(i), ti.u32(0x80000000), ti.u32(0), ti.u32(7), seed_lo, seed_hi)
        z0, z1, z2, z3, z4, z5 = ziggurat6(w0, w1, w2, w3, w4, w5, zig, seed_lo, seed_hi, ti.u32(i), ti.u32(0),
                                           ti.u32(0))
        zs = ti.Vector([z0, z1, z2, z3, z4, z5])
        for j in ti.static(range(6)):
            out[i, j] = zs[j]
