"""Counter-based random numbers (Philox4x32-10, Salmon et al., SC'11).

A draw is a pure function of (key, counter): the engine keys it by
(seed) and counts by (replica, particle, step, stream), so results never depend
on thread order or backend.  Known-answer vectors of Random123 are checked in
``tests/engine/test_rng.py`` against this kernel code and a NumPy twin.
"""


import numpy as np

from ..backend import ti

PHILOX_M0 = 0xD2511F53
PHILOX_M1 = 0xCD9E8D57
PHILOX_W0 = 0x9E3779B9
PHILOX_W1 = 0xBB67AE85
MASK32 = 0xFFFFFFFF


@ti.func
def _mulhilo(a, m):
    p = ti.cast(a, ti.u64) * ti.cast(m, ti.u64)
    return ti.cast(p >> ti.u64(32), ti.u32), ti.cast(p & ti.u64(MASK32), ti.u32)


@ti.func
def philox4x32(c0, c1, c2, c3, k0, k1):
    """Ten Philox rounds: counter (c0..c3), key (k0, k1) -> four u32 words.

    The rounds are a loop of the kernel, not unrolled by ``ti.static``: Taichi transforms a ``ti.func``'s body
    at every inlining, and ten unrolled rounds (twenty ``_mulhilo``) were a quarter of the AST transform
    that every start pays. A serial loop: this is only ever called inside a kernel's loop."""
    for _ in range(10):
        hi0, lo0 = _mulhilo(c0, ti.u32(PHILOX_M0))
        hi1, lo1 = _mulhilo(c2, ti.u32(PHILOX_M1))
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
        k0 = k0 + ti.u32(PHILOX_W0)  # the key bumped after the round (after the last: unused)
        k1 = k1 + ti.u32(PHILOX_W1)
    return c0, c1, c2, c3


def _working_f64() -> bool:
    """Compile-time: does this process compute in f64 (the backend's default float)?"""
    return ti.lang.impl.get_runtime().default_fp == ti.f64


@ti.func
def u01_pair(a, b):
    """Uniform in the open interval (0, 1) from two words, in the working precision:
    53 bits in f64 (integer arithmetic and one scaling, no transcendental), the top 24
    bits of ``a`` in f32 (an f32 run holds no 64-bit float)."""
    if ti.static(_working_f64()):
        hi = ti.cast(a >> ti.u32(5), ti.f64)
        lo = ti.cast(b >> ti.u32(6), ti.f64)
        return (hi * 67108864.0 + lo + 0.5) * (1.0 / 9007199254740992.0)
    else:
        return _u01_f32(a)


@ti.func
def uniform4(seed_lo, seed_hi, c0, c1, c2, c3):
    """Two uniforms in (0, 1), working precision, for the counter (c0..c3) under the seed key."""
    w0, w1, w2, w3 = philox4x32(c0, c1, c2, c3, seed_lo, seed_hi)
    return u01_pair(w0, w1), u01_pair(w2, w3)


def _f64_transcendentals() -> bool:
    """Compile-time: the run is f64 and its backend has 64-bit log/cos/sin (the CPU, CUDA); SPIR-V
    backends (Vulkan, Metal) have none (GLSL.std.450), Metal no f64 at all."""
    spirv = tuple(getattr(ti, name) for name in ("vulkan", "metal", "opengl", "gles") if hasattr(ti, name))
    return _working_f64() and ti.lang.impl.current_cfg().arch not in spirv


@ti.func
def normal2(seed_lo, seed_hi, c0, c1, c2, c3):
    """Two independent standard normals (Box-Muller) for one counter.

    On an f64 run of the CPU or CUDA: on 53-bit uniforms with f64 transcendentals (the draws,
    and so the bits, of every dataset before the Vulkan port).  On SPIR-V backends, and on
    every f32 run: in single precision on 24-bit uniforms (good to ~1e-7 relative; the grain
    truncates the tails at 5.9 sigma).  The engine's initial velocities are rescaled to
    exactly T0 after either.
    """
    w0, w1, w2, w3 = philox4x32(c0, c1, c2, c3, seed_lo, seed_hi)
    if ti.static(_f64_transcendentals()):
        u1, u2 = u01_pair(w0, w1), u01_pair(w2, w3)
        rad = ti.sqrt(-2.0 * ti.log(u1))
        ang = 6.283185307179586 * u2
        return rad * ti.cos(ang), rad * ti.sin(ang)
    else:
        rad = ti.sqrt(ti.f32(-2.0) * ti.log(_u01_f32(w0)))
        ang = ti.f32(6.2831853) * _u01_f32(w1)
        return rad * ti.cos(ang), rad * ti.sin(ang)


def split_seed(seed: int) -> tuple[int, int]:
    """The 64-bit seed as the two 32-bit key words."""
    seed = int(seed)
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed must be in [0, 2**64), got {seed}")
    return seed & MASK32, (seed >> 32) & MASK32


def philox4x32_numpy(counter, key) -> np.ndarray:
    """NumPy reference of :func:`philox4x32` (vectorised over leading axes).

    counter: (..., 4) uint32; key: (..., 2) uint32 -> (..., 4) uint32.
    """
    c = np.array(counter, dtype=np.uint64) & MASK32
    k = np.array(key, dtype=np.uint64) & MASK32
    c0, c1, c2, c3 = (c[..., n] for n in range(4))
    k0, k1 = k[..., 0], k[..., 1]
    for rnd in range(10):
        if rnd:
            k0 = (k0 + PHILOX_W0) & MASK32
            k1 = (k1 + PHILOX_W1) & MASK32
        p0 = c0 * PHILOX_M0
        p1 = c2 * PHILOX_M1
        c0, c1, c2, c3 = ((p1 >> 32) ^ c1 ^ k0), (p1 & MASK32), ((p0 >> 32) ^ c3 ^ k1), (p0 & MASK32)
    return np.stack([c0, c1, c2, c3], axis=-1).astype(np.uint32)


@ti.func
def normal4(seed_lo, seed_hi, c0, c1, c2, c3):
    """Four standard normals (Box-Muller in f32 on 24-bit uniforms) for one counter.

    The cheap draw for Monte Carlo of the SBM model: single-precision transcendentals
    run about twice as fast, the normals are good to ~1e-7 relative, and the uniforms'
    grain truncates the tails at ~6 sigma -- far beyond what moments feel.  Returned
    in the working precision (the radius is taken in it: f64 on an f64 run, where
    sqrt is exact-rounded on every backend; no 64-bit transcendental).
    """
    w0, w1, w2, w3 = philox4x32(c0, c1, c2, c3, seed_lo, seed_hi)
    r0 = ti.sqrt(-2.0 * ti.log(_u01_f32(w0)))
    r1 = ti.sqrt(-2.0 * ti.log(_u01_f32(w2)))
    a0 = ti.f32(6.2831853) * _u01_f32(w1)
    a1 = ti.f32(6.2831853) * _u01_f32(w3)
    return r0 * ti.cos(a0), r0 * ti.sin(a0), r1 * ti.cos(a1), r1 * ti.sin(a1)


@ti.func
def _u01_f32(a):
    """Uniform in (0, 1) in single precision from the top 24 bits of a word."""
    return (ti.cast(a >> ti.u32(8), ti.f32) + ti.f32(0.5)) * ti.f32(1.0 / 16777216.0)
