"""analysis.distributions: known answers (mpmath at 50 digits), SciPy's special functions over the ranges the
checks use and beyond, the closed forms at 1 and 2 degrees of freedom, and no SciPy import."""

import math

import numpy as np
import pytest
import scipy.special
from fresh_interpreter import SCIPY_LOADED, printed

from gg_taichi.analysis.distributions import normal_quantile, normal_upper, t_quantile, t_upper

#: (t, dof, P(T > t)): mpmath 1.3, 50 digits, betainc(dof/2, 1/2, 0, dof/(dof+t^2), regularized) / 2
T_UPPER = [
    (1e-08, 1, 0.49999999681690116),  # SciPy's stdtr is 3e-9 off here
    (1, 1, 0.25),
    (3, 3, 0.028834442811218653),
    (9.2, 3, 0.0013580230249663535),
    (236, 1, 0.0013487626320379047),
    (50, 7, 1.67562629777502e-10),
    (5, 63, 2.428398799939597e-06),
    (3, 999, 0.001383388230073897),
    (4, 10000, 3.1899334411569814e-05),
    (0.5, 100000, 0.308538088827209),
    (20, 4, 1.8441552901498662e-05),
    (1000.0, 5, 9.490065565989857e-15),
]

#: (q, dof, t with P(T < t) = q): the same, by mpmath's root finder; 0.99865 is the 3-sigma coverage, and
#: 1 - 0.0027/2/97 that level shared (Bonferroni) over the 97 intervals of haff-local-tau0
T_QUANTILE = [
    (1e-06, 1, -318309.8861827435),
    (0.99865, 1, 235.78368715849916),
    (0.99865, 3, 9.218701822037435),
    (0.9999860824742268, 3, 42.921698818060094),
    (0.99865, 63, 3.123491298016875),
    (0.84, 100000, 0.9944628280430869),
    (0.999999999999, 5, 393.9587026499902),
    (0.975, 10, 2.2281388519862744),
    (0.9999860824742268, 999, 4.2100354457071445),
    (0.6, 4095, 0.25336356336513083),
]


@pytest.mark.parametrize("t, dof, exact", T_UPPER)
def test_t_upper_known_values(t, dof, exact):
    assert t_upper(t, dof) == pytest.approx(exact, rel=2e-13 if dof >= 1000 else 3e-15, abs=0)
    assert t_upper(-t, dof) == pytest.approx(1 - exact, rel=1e-15, abs=0)


@pytest.mark.parametrize("q, dof, exact", T_QUANTILE)
def test_t_quantile_known_values(q, dof, exact):
    assert t_quantile(q, dof) == pytest.approx(exact, rel=2e-15, abs=0)


def test_t_against_scipy_over_the_checks_range_and_beyond():
    dofs = [1, 2, 3, 4, 5, 6, 7, 9, 15, 31, 63, 127, 255, 999, 2.5, 0.7]
    qs = [0.6, 0.84, 0.975, 0.99865, 1 - 0.0027 / 2 / 97, 1 - 1e-8, 0.3, 1e-6, 1e-12]
    for dof in dofs:
        for q in qs:
            assert t_quantile(q, dof) == pytest.approx(scipy.special.stdtrit(dof, q), rel=1e-13, abs=0), (q, dof)
        for t in (0.1, 0.5, 1.0, 2.0, 3.0, 9.2, 42.9, 236.0, 1e4):
            ref = scipy.special.stdtr(dof, -t)
            if ref > 1e-290:
                assert t_upper(t, dof) == pytest.approx(ref, rel=1e-13, abs=0), (t, dof)


def test_closed_forms_and_edges():
    for alpha in (0.3, 1e-3, 1e-9):  # the closed forms at 1 and 2 degrees of freedom, round trips
        q = 1 - alpha
        tail = 1 - q  # exact: the tail the float q stands for
        assert t_upper(t_quantile(q, 2), 2) == pytest.approx(tail, rel=1e-13, abs=0)
        assert t_upper(t_quantile(q, 1), 1) == pytest.approx(tail, rel=1e-13, abs=0)
    # far tails: t^2/dof under- and overflowing, the density underflowing
    assert t_upper(1e-200, 5) == 0.5 and t_upper(1e155, 5) == 0.0
    far = t_quantile(1e-300, 3)
    assert -1.1e100 < far < -1e100 and t_upper(-far, 3) == pytest.approx(1e-300, rel=1e-12, abs=0)
    assert t_quantile(0.5, 7) == 0.0 and t_upper(0.0, 7) == 0.5
    assert t_upper(math.inf, 3) == 0.0 and t_upper(-math.inf, 3) == 1.0 and math.isnan(t_upper(math.nan, 3))
    for q in (0.99865, 1 - 1e-10):  # large dof: the normal quantile and its Cornish-Fisher terms (A&S 26.7.5)
        z, dof = normal_quantile(q), 1e7
        expansion = z + (z**3 + z) / (4 * dof) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * dof**2)
        assert t_quantile(q, dof) == pytest.approx(expansion, rel=1e-10, abs=0)
    for bad in ((0.0, 3), (1.0, 3), (math.nan, 3)):
        with pytest.raises(ValueError, match="t_quantile needs 0 < q < 1"):
            t_quantile(*bad)
    for dof in (0, -1, math.inf, math.nan):
        with pytest.raises(ValueError, match="finite dof > 0"):
            t_quantile(0.9, dof)
        with pytest.raises(ValueError, match="finite dof > 0"):
            t_upper(1.0, dof)


def test_many_degrees_of_freedom_take_the_cornish_fisher_series():
    for dof in (99999, 1e5, 1e6, 1e9):  # either side of the switch at 10^5, and far beyond
        for q in (0.6, 0.99865, 1 - 0.0027 / 2 / 97, 1 - 1e-12, 1e-6):
            rel = 3e-13 if dof < 1e6 else 3e-15
            assert t_quantile(q, dof) == pytest.approx(scipy.special.stdtrit(dof, q), rel=rel, abs=0), (q, dof)


def test_normal_against_scipy():
    for x in (0.0, 1.0, 3.0, 4.19, 8.0, 30.0, -2.0):  # erfc(x / sqrt 2): x/sqrt(2)'s rounding, times ~x^2
        assert normal_upper(x) == pytest.approx(scipy.special.ndtr(-x), rel=1e-15 * max(4.0, x * x), abs=0)
    for p in (1e-300, 1e-12, 1.4e-5, 0.00135, 0.3, 0.5, 0.9, 1 - 1e-12):
        assert normal_quantile(p) == pytest.approx(scipy.special.ndtri(p), rel=1e-13, abs=1e-15)
    x = np.linspace(-6, 6, 49)
    np.testing.assert_allclose([normal_quantile(1 - normal_upper(v)) for v in x[np.abs(x) < 5]],
                               x[np.abs(x) < 5], rtol=1e-8, atol=1e-12)


def test_the_levels_of_the_checks_import_no_scipy():
    """What sets the checks' coverage (resampling.sigma_level, student_t_levels) loads no SciPy, so the
    report's checks child pays no scipy.special import (~0.4 s) for it."""
    out = printed("from gg_taichi.analysis import resampling as r; print(round(r.sigma_level(4), 6), "
                  f"round(r.student_t_levels(4, 3.0, 97)[1], 6), {SCIPY_LOADED})")
    assert out == ["9.218702", "42.921699", "[]"], out
