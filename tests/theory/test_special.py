"""theory.special.digamma: known values, SciPy's digamma over the whole real line, its conventions and shapes."""

import math

import numpy as np
import pytest
import scipy.special
from fresh_interpreter import SCIPY_LOADED, printed

from gg_taichi.theory.special import digamma

EULER = 0.57721566490153286061


@pytest.mark.parametrize("x, exact", [
    (1.0, -EULER),  # A&S 6.3.2
    (0.5, -EULER - 2 * math.log(2)),  # 6.3.3
    (11.0, sum(1 / k for k in range(1, 11)) - EULER),  # psi(n + 1) = H_n - gamma, 6.3.2
    (1.0 / 3.0, -EULER - math.pi / (2 * math.sqrt(3)) - 1.5 * math.log(3)),  # Gauss' digamma theorem
    (-0.5, -EULER - 2 * math.log(2) + 2),  # psi(x + 1) = psi(x) + 1/x, 6.3.5
])
def test_known_values(x, exact):
    assert digamma(x) == pytest.approx(exact, rel=2e-15, abs=1e-15)


def test_against_scipy_over_the_real_line():
    a = np.linspace(0.005, 40.5, 4001)
    x = np.concatenate([np.geomspace(1e-300, 1e300, 2001), np.linspace(0.01, 30.0, 3000), -a[np.abs(a % 1) > 1e-9]])
    ref = scipy.special.digamma(x)
    got = digamma(x)
    assert got.shape == x.shape
    # relative to |psi|, absolute near psi's root (1.4616); SciPy itself is good to ~1e-13 near the poles at
    # x < 0 (mpmath puts this reflection within 1 ulp at x = -37.9994, where SciPy is 1.1e-13 off)
    err = np.abs(got - ref) / np.maximum(1.0, np.abs(ref))
    assert np.max(err[x > 0]) < 3e-15
    assert np.max(err[x < 0]) < 1e-12


def test_conventions_are_scipys():
    x = np.array([0.0, -0.0, -1.0, -2.0, -40.0, np.inf, -np.inf, np.nan])
    np.testing.assert_array_equal(digamma(x), scipy.special.digamma(x))


def test_shapes_and_scalars():
    assert isinstance(digamma(2.0), float)
    assert isinstance(digamma(np.float64(2.0)), float)
    x = np.linspace(0.5, 5.0, 12).reshape(3, 4)
    assert digamma(x).shape == (3, 4)
    assert digamma([[2.0]]).shape == (1, 1)
    np.testing.assert_array_equal(digamma(x), [[digamma(v) for v in row] for row in x])


def test_the_closed_forms_of_the_fig2_figure_import_no_scipy():
    """What the report's Fig. 2 figure draws (Eq. 6, its log law, Eqs. S1-S3 and the Delta/t asymptote S9 with
    C(beta)) loads no SciPy, so the forked worker that draws it does not pay SciPy's import (~0.4 s)."""
    out = printed("import numpy as np; from gg_taichi import theory; t = np.geomspace(1.0, 1e4, 50); "
                  "theory.msd(t, 31.8, 2.9, 2.9); theory.msd_long_time(t, 31.8, 2.9); "
                  "theory.tamsd(t[:20], 1e4, 31.8, 2.9, 2.9); theory.tamsd_asymptote(t[:20], 1e4, 31.8, 2.9, 2.9); "
                  f"print({SCIPY_LOADED})")
    assert out == ["[]"], out
