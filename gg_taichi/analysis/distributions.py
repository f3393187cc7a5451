"""Tail probabilities and quantiles of the normal and Student-t distributions, in the standard library.

They set every check's coverage (3 sigma, and the Student-t level of an error from R replicas:
:mod:`.resampling`). Why not ``scipy.special``: a report imports SciPy's special (~0.4 s) for nothing else,
in the forked child that runs its checks beside the figures (``gg_taichi.report.forked``).
``tests/analysis/test_distributions.py`` holds each function to SciPy's.

* :func:`normal_upper`, :func:`normal_quantile`: ``math.erfc`` and :class:`statistics.NormalDist`
  (Wichura's AS241, ~1e-16).
* :func:`t_upper`: ``P(T > t)`` for ``dof`` degrees of freedom, ``I_x(dof/2, 1/2) / 2`` with
  ``x = dof / (dof + t^2)`` (Abramowitz & Stegun 26.7.1, 26.5.27); the regularised incomplete beta by its
  continued fraction (26.5.8, modified Lentz), never as ``1 - (...)`` in the tail.
* :func:`t_quantile`: ``t_upper``'s inverse by Newton's method on ``ln P``, kept inside a bracket.
"""

from __future__ import annotations

import math
from statistics import NormalDist

__all__ = ["normal_upper", "normal_quantile", "t_upper", "t_quantile"]

_STANDARD_NORMAL = NormalDist()
_TINY = 1e-300
_EPS = 2.220446049250313e-16


def normal_upper(x: float) -> float:
    """``P(Z > x)`` of a standard normal ``Z`` (scipy.special.ndtr(-x))."""
    return 0.5 * math.erfc(x / math.sqrt(2.0))


def normal_quantile(p: float) -> float:
    """``z`` with ``P(Z < z) = p``, 0 < p < 1 (scipy.special.ndtri)."""
    return _STANDARD_NORMAL.inv_cdf(p)


#: Stirling's series of ln Gamma(z) - [(z - 1/2) ln z - z + ln(2 pi) / 2]: B_2k / (2k (2k - 1) z^(2k-1)), k = 1..5
_STIRLING = (1 / 12, -1 / 360, 1 / 1260, -1 / 1680, 1 / 1188)


def _log_gamma_ratio(a: float, b: float) -> float:
    """``ln Gamma(a + b) - ln Gamma(a)``, accurate also where both are large: for a >= 20, Stirling's
    series (its first omitted term 1e-17 at a = 20) with the leading terms as ``(a - 1/2) log1p(b/a)``
    (``math.lgamma``'s difference loses ~eps a ln a: 1e-11 at a = 5e4)."""
    if a < 20.0:
        return math.lgamma(a + b) - math.lgamma(a)

    def series(z):
        inv, inv2, out = 1.0 / z, 1.0 / (z * z), 0.0
        for c in reversed(_STIRLING):
            out = c + inv2 * out
        return out * inv

    return (a - 0.5) * math.log1p(b / a) + b * math.log(a + b) - b + (series(a + b) - series(a))


def _beta_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of ``I_x(a, b)`` (A&S 26.5.8) by the modified Lentz method; converges fast for
    ``x < (a + 1) / (a + b + 2)``."""
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    h = d
    for m in range(1, 10000):
        m2 = 2 * m
        for num in (m * (b - m) * x / ((a + m2 - 1.0) * (a + m2)),  # the even step
                    -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0))):  # the odd step
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > _TINY else _TINY)
            c = 1.0 + num / c
            c = c if abs(c) > _TINY else _TINY
            h *= d * c
        if abs(d * c - 1.0) < _EPS:
            return h
    raise ArithmeticError(f"the incomplete beta's continued fraction did not converge (a={a}, b={b}, x={x})")


def _beta_inc(a: float, b: float, x: float, y: float, log_x: float, log_y: float) -> float:
    """The regularised incomplete beta ``I_x(a, b)``, 0 < x < 1, given ``y = 1 - x`` and both logarithms
    computed without rounding (near x = 1 ``y`` carries the digits ``x`` cannot, and ``a ln x`` at large
    ``a`` needs ``ln x`` to full precision). Each side of the fraction's convergence point is summed by its
    own fraction, so a small result is never the difference of nearly equal ones."""
    big, small = (a, b) if a >= b else (b, a)
    front = math.exp(_log_gamma_ratio(big, small) - math.lgamma(small) + a * log_x + b * log_y)
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _beta_cf(a, b, x) / a
    return 1.0 - front * _beta_cf(b, a, y) / b


def _check_dof(dof: float) -> None:
    if not (dof > 0 and math.isfinite(dof)):
        raise ValueError(f"Student's t needs a finite dof > 0 (got dof = {dof})")


def t_upper(t: float, dof: float) -> float:
    """``P(T > t)`` of Student's t with ``dof`` > 0 degrees of freedom (scipy.special.stdtr(dof, -t)).
    Relative accuracy ~1e-15 up to 10^3 degrees of freedom; it falls as the continued fraction's x nears 1
    (~1e-12 at 10^4, ~1e-11 at 10^6): :func:`t_quantile` takes the Cornish-Fisher series from 10^5 on."""
    _check_dof(dof)
    if math.isnan(t):
        return math.nan
    if t < 0:
        return 1.0 - t_upper(-t, dof)
    if t == 0:
        return 0.5
    if math.isinf(t):
        return 0.0
    # x = 1 / (1 + r), y = r / (1 + r) with r = t^2 / dof: from r itself (one rounding) where it is a normal
    # float, else from ln r (where r would under- or overflow)
    r = t * t / dof if 1e-150 < t < 1e150 and 1e-150 < dof < 1e150 else 0.0
    if 1e-300 < r < 1e300:
        log_x = -math.log1p(r)
        return 0.5 * _beta_inc(0.5 * dof, 0.5, 1.0 / (1.0 + r), r / (1.0 + r), log_x, math.log(r) + log_x)
    log_r = 2.0 * math.log(t) - math.log(dof)
    if log_r > 0:
        log_x, log_y = -log_r - math.log1p(math.exp(-log_r)), -math.log1p(math.exp(-log_r))
    else:
        log_x = -math.log1p(math.exp(log_r))
        log_y = log_r + log_x
    return 0.5 * _beta_inc(0.5 * dof, 0.5, math.exp(log_x), math.exp(log_y), log_x, log_y)


def _t_log_density(t: float, dof: float) -> float:
    return (_log_gamma_ratio(0.5 * dof, 0.5) - 0.5 * math.log(dof * math.pi)
            - 0.5 * (dof + 1.0) * math.log1p(t * t / dof))


#: from here on :func:`t_quantile` is the Cornish-Fisher series: 2e-13 of SciPy's at 10^5 degrees of
#: freedom, 3e-15 from 10^6 on (the incomplete beta's continued fraction: 1e-11 at 10^5)
_CORNISH_FISHER_DOF = 1e5


def t_quantile(q: float, dof: float) -> float:
    """``t`` with ``P(T < t) = q`` for Student's t with ``dof`` > 0 degrees of freedom, 0 < q < 1
    (scipy.special.stdtrit(dof, q)). Relative accuracy ~1e-15 in the tails the checks use (1 - q or q below
    ~0.1; ~1e-13 at 10^4 and 10^5 degrees of freedom); closer to q = 1/2 it is absolute, ~1e-16 in P. From
    10^5 degrees of freedom on, the Cornish-Fisher series about the normal quantile (A&S 26.7.5, four terms)."""
    if not 0.0 < q < 1.0:
        raise ValueError(f"t_quantile needs 0 < q < 1 (got q = {q})")
    _check_dof(dof)
    if q == 0.5:
        return 0.0
    # the smaller tail, exactly: 1 - q is exact for q >= 1/2, and a lower tail q is taken as it is
    return _upper_quantile(1.0 - q, dof) if q > 0.5 else -_upper_quantile(q, dof)


def _cornish_fisher(alpha: float, dof: float) -> float:
    x = -normal_quantile(alpha)
    x2 = x * x
    g1 = x * (x2 + 1.0) / 4.0
    g2 = x * ((5.0 * x2 + 16.0) * x2 + 3.0) / 96.0
    g3 = x * (((3.0 * x2 + 19.0) * x2 + 17.0) * x2 - 15.0) / 384.0
    g4 = x * ((((79.0 * x2 + 776.0) * x2 + 1482.0) * x2 - 1920.0) * x2 - 945.0) / 92160.0
    return x + (g1 + (g2 + (g3 + g4 / dof) / dof) / dof) / dof


def _upper_quantile(alpha: float, dof: float) -> float:
    """``t`` > 0 with ``P(T > t) = alpha``, 0 < alpha < 1/2."""
    if dof == 1.0:
        return 1.0 / math.tan(math.pi * alpha)  # Cauchy
    if dof == 2.0:
        return (1.0 - 2.0 * alpha) / math.sqrt(2.0 * alpha * (1.0 - alpha))
    if dof >= _CORNISH_FISHER_DOF:
        return _cornish_fisher(alpha, dof)
    # bracket [lo, hi] with t_upper(lo) > alpha >= t_upper(hi), starting from the normal quantile
    lo, hi = 0.0, max(1.0, -normal_quantile(alpha))
    while t_upper(hi, dof) > alpha:
        lo, hi = hi, 2.0 * hi
    t, target = hi, math.log(alpha)
    for _ in range(200):
        p = t_upper(t, dof)
        if p > alpha:
            lo = max(lo, t)
        else:
            hi = min(hi, t)
        # Newton on ln P(T > t): d ln P / dt = -density / P (the ratio from logs: the density may underflow)
        step = (math.log(p) - target) * math.exp(math.log(p) - _t_log_density(t, dof)) if p > 0 else -0.5 * (hi - lo)
        new = t + step
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        if abs(new - t) <= 4 * _EPS * new:
            return new
        t = new
    return t
