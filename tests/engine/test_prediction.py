"""Fuzz of the event predictor (gg_taichi/engine/prediction.py) against exact arithmetic.

``pair_collision_dt`` and ``crossing_dt`` are Taichi functions; two small kernels run them on a
batch of inputs (compiled once for this module, on the session's CPU/f64 backend). Hypothesis
draws pairs near contact: gaps from -1e-9 to 1e-3 sigma (overlaps by round-off included), head-on,
generic, tangential and grazing impact parameters (discriminant ~ 0), relative speeds from 1e-20
to 1e3, approaching and receding. The reference is exact: the float inputs as fractions, the
quadratic's smaller root with a 60-digit square root.
"""

import math
from decimal import Decimal, localcontext
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gg_taichi.backend import ti
from gg_taichi.engine import prediction

EPS = float(np.finfo(np.float64).eps)
INF = prediction.INF
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@ti.kernel
def _pair_kernel(dr: ti.types.ndarray(), dv: ti.types.ndarray(), sigma2: ti.types.ndarray(),
                 out: ti.types.ndarray()):
    for i in range(out.shape[0]):
        a = ti.Vector([dr[i, 0], dr[i, 1], dr[i, 2]])
        b = ti.Vector([dv[i, 0], dv[i, 1], dv[i, 2]])
        out[i] = prediction.pair_collision_dt(a, b, sigma2[i])


@ti.kernel
def _crossing_kernel(x: ti.types.ndarray(), v: ti.types.ndarray(), lo: ti.types.ndarray(),
                     hi: ti.types.ndarray(), dt: ti.types.ndarray(), up: ti.types.ndarray()):
    for i in range(x.shape[0]):
        t, u = prediction.crossing_dt(x[i], v[i], lo[i], hi[i])
        dt[i] = t
        up[i] = u


def pair_dt(dr, dv, sigma2):
    dr, dv = np.atleast_2d(np.asarray(dr, np.float64)), np.atleast_2d(np.asarray(dv, np.float64))
    s2 = np.broadcast_to(np.asarray(sigma2, np.float64), (len(dr),)).copy()
    out = np.empty(len(dr), np.float64)
    _pair_kernel(np.ascontiguousarray(dr), np.ascontiguousarray(dv), s2, out)
    return out


def crossing(x, v, lo, hi):
    arrs = [np.atleast_1d(np.asarray(a, np.float64)).copy() for a in (x, v, lo, hi)]
    dt = np.empty(len(arrs[0]), np.float64)
    up = np.empty(len(arrs[0]), np.int32)
    _crossing_kernel(*arrs, dt, up)
    return dt, up


# --- exact reference --------------------------------------------------------------------------


def _dot(a, b):
    return sum(Fraction(float(x)) * Fraction(float(y)) for x, y in zip(a, b))


def _sqrt(q: Fraction) -> Decimal:
    with localcontext() as ctx:
        ctx.prec = 60
        return (Decimal(q.numerator) / Decimal(q.denominator)).sqrt()


def _dec(q: Fraction) -> Decimal:
    with localcontext() as ctx:
        ctx.prec = 60
        return Decimal(q.numerator) / Decimal(q.denominator)


class Exact:
    """The pair's exact kinematics for the float inputs (dr, dv, sigma2 taken as exact numbers)."""

    def __init__(self, dr, dv, sigma2):
        self.dr, self.dv, self.s2 = dr, dv, Fraction(float(sigma2))
        self.b = _dot(dr, dv)
        self.dv2 = _dot(dv, dv)
        self.dr2 = _dot(dr, dr)
        self.gap = self.dr2 - self.s2
        self.disc = self.b * self.b - self.dv2 * self.gap
        # round-off of the float b, gap and disc (a few ulps of each term, with margin)
        mag_b = math.sqrt(float(self.dr2) * float(self.dv2))
        self.tol_b = 8 * EPS * mag_b
        self.tol_gap = 8 * EPS * (float(self.dr2) + float(self.s2))
        b2, dv2 = float(self.b) ** 2, float(self.dv2)
        self.tol_disc = 2 * (EPS * b2 + 2 * abs(float(self.b)) * self.tol_b + dv2 * self.tol_gap
                             + EPS * dv2 * abs(float(self.gap)))

    def root(self) -> Decimal:
        """The smaller root gap / (-b + sqrt(disc)) (b < 0, disc >= 0)."""
        with localcontext() as ctx:
            ctx.prec = 60
            return _dec(self.gap) / (_dec(-self.b) + _sqrt(self.disc))

    def distance_at(self, t: float) -> Decimal:
        t = Fraction(t)
        d2 = sum((Fraction(float(x)) + Fraction(float(v)) * t) ** 2 for x, v in zip(self.dr, self.dv))
        return _sqrt(d2)


# --- pairs near contact -----------------------------------------------------------------------


def _unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


@st.composite
def directions(draw):
    v = draw(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3)
             .filter(lambda u: sum(x * x for x in u) > 0.01))
    return _unit(v)


GAPS = st.one_of(
    st.floats(-1e-9, 1e-3),                                  # relative surface gap |dr|/sigma - 1
    st.floats(-1e-9, 1e-9),
    st.just(0.0),
    st.integers(-16, 16).map(lambda k: k * EPS),             # overlapping / apart by round-off
    st.floats(-30.0, -3.0).map(lambda e: 10.0**e),
)


@st.composite
def pairs(draw):
    sigma = draw(st.one_of(st.sampled_from([1.0, 2.0, 0.2]), st.floats(1e-3, 1e3)))
    g = draw(GAPS)
    n = draw(directions())
    t = draw(directions().filter(lambda u: abs(float(np.dot(u, n))) < 0.99))
    t = _unit(t - np.dot(t, n) * n)
    speed = 0.0 if draw(st.integers(0, 40)) == 0 else 10.0 ** draw(st.floats(-20.0, 3.0))
    mode = draw(st.sampled_from(["generic", "approach", "recede", "head-on", "tangent", "graze", "graze"]))
    d = sigma * (1.0 + g)
    if mode == "generic":
        cos = draw(st.floats(-1.0, 1.0))
    elif mode == "approach":
        cos = -draw(st.floats(1e-12, 1.0))
    elif mode == "recede":
        cos = draw(st.floats(1e-12, 1.0))
    elif mode == "head-on":
        cos = draw(st.sampled_from([-1.0, 1.0]))
    elif mode == "tangent":
        cos = draw(st.sampled_from([0.0, 1e-17, -1e-17, 1e-12, -1e-12]))
    else:  # impact parameter d sin = sigma (1 + delta): the discriminant is ~ 0
        delta = draw(st.one_of(st.just(0.0), st.floats(-1e-9, 1e-9), st.integers(-8, 8).map(lambda k: k * EPS)))
        sin = min(1.0, sigma / d * (1.0 + delta))
        cos = -math.sqrt(max(0.0, 1.0 - sin * sin))
    sin = math.sqrt(max(0.0, 1.0 - cos * cos))
    dr = d * n
    dv = speed * (cos * n + sin * t)
    return dr, dv, sigma * sigma, mode


def check_pair(dr, dv, sigma2, dt):
    """The predictor's answer dt for one pair against the exact kinematics (assertions)."""
    ex = Exact(dr, dv, sigma2)
    sigma = math.sqrt(sigma2)
    b, gap, disc = float(ex.b), float(ex.gap), float(ex.disc)
    assert dt >= 0.0, dt
    assert dt == INF or dt < INF
    if ex.dv2 == 0 or b > ex.tol_b:
        assert dt == INF, ("at rest or receding, yet predicted", dt)
        return
    if b < -ex.tol_b and gap < -ex.tol_gap:
        assert dt == 0.0, ("approaching overlapping pair must collide now", dt)
        return
    clearly_misses = gap > ex.tol_gap and disc < -ex.tol_disc  # b is at most a round-off above 0 here
    clearly_hits = b < -ex.tol_b and gap > ex.tol_gap and disc > ex.tol_disc
    if clearly_misses:
        assert dt == INF, ("the exact motion misses, yet predicted", dt, disc, ex.tol_disc)
        return
    if clearly_hits:
        assert dt < INF, ("the exact motion collides, yet not predicted", float(ex.root()), disc, ex.tol_disc)
    if dt == INF:
        return  # within round-off of grazing (or of b = 0): missing it leaves no overlap
    # a predicted contact: the pair is at distance sigma then, and still approaching (first root)
    if dt == 0.0:
        assert float(ex.distance_at(0.0)) <= sigma * (1.0 + 1e-9), ("dt = 0 for a pair apart", gap)
        return
    dist = float(ex.distance_at(dt))
    assert abs(dist - sigma) <= 1e-9 * sigma, ("distance at dt", dist, sigma)
    if disc > 0:  # the first root (not the exit), within the time of a 1e-9 sigma move at the normal speed
        t_ref = float(ex.root())
        assert abs(dt - t_ref) <= 1e-9 * t_ref + 1e-9 * sigma2 / math.sqrt(disc), (dt, t_ref)


@FUZZ
@given(st.lists(pairs(), min_size=1, max_size=32))
@example([(np.array([2.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), 4.0, "touching head-on")])
@example([(np.array([2.0 * (1 - 4 * EPS), 0.0, 0.0]), np.array([1e-20, 0.0, 0.0]), 4.0, "overlap receding")])
@example([(np.array([2.0, 1e-3, 0.0]), np.array([0.0, -1.0, 0.0]), 4.0, "tangent motion at contact")])
@example([(np.array([3.0, 0.0, 0.0]), np.array([-math.sqrt(5.0) / 3.0, 2.0 / 3.0, 0.0]), 4.0, "graze")])
def test_pair_collision_dt_against_exact_kinematics(batch):
    dr = np.array([p[0] for p in batch])
    dv = np.array([p[1] for p in batch])
    s2 = np.array([p[2] for p in batch])
    for k, dt in enumerate(pair_dt(dr, dv, s2)):
        check_pair(dr[k], dv[k], s2[k], float(dt))


def test_pair_collision_dt_fixed_cases():
    s2 = 4.0
    # head-on from 1 apart at unit speed: contact after 1
    assert pair_dt([3.0, 0, 0], [-1.0, 0, 0], s2)[0] == 1.0
    # overlapping by round-off: approaching collides now, receding is left alone
    over = [2.0 * (1 - 2 * EPS), 0, 0]
    assert pair_dt(over, [-1e-20, 0, 0], s2)[0] == 0.0
    assert pair_dt(over, [1e-20, 0, 0], s2)[0] == INF
    # relative rest, perpendicular motion (b = 0) and a clear miss
    assert pair_dt([3.0, 0, 0], [0.0, 0, 0], s2)[0] == INF
    assert pair_dt([3.0, 0, 0], [0.0, 1.0, 0], s2)[0] == INF
    assert pair_dt([3.0, 0, 0], [-1.0, 10.0, 0], s2)[0] == INF
    # speeds down to 1e-20: the time scales as 1/speed, no underflow or overflow on the way
    for s in (1e-20, 1e-10, 1.0, 1e3):
        np.testing.assert_allclose(pair_dt([2.0 + 1e-3, 0, 0], [-s, 0, 0], s2)[0], 1e-3 / s, rtol=1e-12)


def test_pair_collision_dt_grazing_sweep():
    """Impact parameters across exact grazing (d sin = sigma): never a miss well inside, never a
    hit well outside, and every predicted contact at distance sigma."""
    s2 = 4.0
    for g in (1e-3, 1e-6, 1e-9):
        d = 2.0 * (1 + g)
        for delta in np.concatenate([-np.logspace(-4, -15, 12), [0.0], np.logspace(-15, -4, 12)]):
            sin = min(1.0, 2.0 / d * (1 + delta))
            cos = -math.sqrt(1 - sin * sin)
            dr, dv = np.array([d, 0.0, 0.0]), np.array([cos, sin, 0.0])
            check_pair(dr, dv, s2, float(pair_dt(dr, dv, s2)[0]))


# --- cell crossings ---------------------------------------------------------------------------


@st.composite
def crossings(draw):
    w = draw(st.one_of(st.sampled_from([2.0, 2.5, 1.0]), st.floats(1e-3, 1e3)))
    k = draw(st.integers(0, 200))
    lo = k * w
    hi = lo + w
    where = draw(st.sampled_from(["inside", "at-lo", "at-hi", "below", "above"]))
    if where == "inside":
        x = lo + w * draw(st.floats(0.0, 1.0))
    elif where == "at-lo":
        x = lo
    elif where == "at-hi":
        x = hi
    else:  # a round-off outside the cell
        ulps = draw(st.integers(1, 8))
        x = lo - ulps * math.ulp(lo if lo else w) if where == "below" else hi + ulps * math.ulp(hi)
    v = 0.0 if draw(st.integers(0, 30)) == 0 else draw(st.sampled_from([-1.0, 1.0])) * 10.0 ** draw(
        st.floats(-20.0, 3.0))
    return x, v, lo, hi


@FUZZ
@given(st.lists(crossings(), min_size=1, max_size=64))
def test_crossing_dt_lands_on_the_face(batch):
    x, v, lo, hi = (np.array(c) for c in zip(*batch))
    dt, up = crossing(x, v, lo, hi)
    for k in range(len(batch)):
        assert dt[k] >= 0.0, batch[k]
        if v[k] == 0.0:
            assert dt[k] == INF and up[k] == 0
            continue
        assert up[k] == (1 if v[k] > 0 else 0)
        face = hi[k] if v[k] > 0 else lo[k]
        ahead = (face - x[k]) * np.sign(v[k])  # > 0: the face is ahead of the particle
        if ahead <= 0:
            assert dt[k] == 0.0, ("a particle on or past the face crosses at once", batch[k], dt[k])
            continue
        landing = Fraction(float(x[k])) + Fraction(float(v[k])) * Fraction(float(dt[k]))
        assert abs(float(landing - Fraction(float(face)))) <= 4 * EPS * abs(face - x[k]), (batch[k], dt[k])
        # and in floating point, as the engine moves it: within an ulp or two of the face
        assert abs(x[k] + v[k] * dt[k] - face) <= 2 * math.ulp(max(abs(face), abs(x[k]))) + 4 * EPS * ahead
