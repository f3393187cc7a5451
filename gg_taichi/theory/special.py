"""Special functions the closed forms need, in NumPy: the digamma function psi of C(beta), Eq. (S8).

Why not ``scipy.special``: its import (~0.4 s) was the largest single cost of the report's Fig. 2 figure,
paid again in the forked worker that draws it (:mod:`gg_taichi.report.plotting`). A constant-eps report
imports no SciPy at all now (its checks: :mod:`gg_taichi.analysis.distributions`, ``.least_squares``).
``tests/theory/test_special.py`` holds this function to ``scipy.special.digamma``.
"""

import numpy as np

#: Bernoulli numbers B_2k / 2k, k = 1..7, of psi's asymptotic series (Abramowitz & Stegun 6.3.18)
_B2K_OVER_2K = (1 / 12, -1 / 120, 1 / 252, -1 / 240, 1 / 132, -691 / 32760, 1 / 12)

#: the series is used from here up: its first omitted term, B_16 / (16 x^16), is 4e-17 at x = 10
_X_ASYMPTOTIC = 10.0


def digamma(x):
    """psi(x) = d ln Gamma(x) / dx for real ``x`` (scalar or array; dimensionless), to ~1e-15 relative
    (absolute near psi's root at 1.4616). scipy.special.digamma's conventions: -inf at +0, +inf at -0, nan at
    the negative integers and at -inf.

    Method: psi(x) = psi(x + n) - sum_{k<n} 1/(x + k) (A&S 6.3.5) up to x + n >= 10, then the asymptotic
    series ln x - 1/(2x) - sum B_2k / (2k x^2k) (6.3.18); x < 0 by reflection,
    psi(x) = psi(1 - x) - pi / tan(pi x) (6.3.7).
    """
    x = np.asarray(x, dtype=float)
    scalar = x.ndim == 0
    x = np.atleast_1d(x)
    neg = x < 0
    y = np.where(neg, 1.0 - x, x)  # >= 1 where x < 0
    out = np.zeros_like(y)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        small = np.isfinite(y) & (y < _X_ASYMPTOTIC)
        while small.any():
            out[small] -= 1.0 / y[small]
            y[small] += 1.0
            small = y < _X_ASYMPTOTIC
        inv2 = 1.0 / (y * y)
        series = np.zeros_like(y)
        for b in reversed(_B2K_OVER_2K):
            series = inv2 * (b + series)
        out += np.log(y) - 0.5 / y - series
        # tan(pi x) = tan(pi (x - n)): the exact x - n keeps pi x's rounding out of the pole's neighbourhood
        out = np.where(neg, out - np.pi / np.tan(np.pi * (x - np.round(x))), out)
        out = np.where(x == 0, -np.copysign(np.inf, x), out)
        out = np.where(neg & (x == np.floor(x)), np.nan, out)  # poles at -1, -2, ... and -inf
    out = np.where(x == np.inf, np.inf, out)
    return float(out[0]) if scalar else out
