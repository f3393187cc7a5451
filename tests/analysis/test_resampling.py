"""Tests of gg_taichi.analysis.resampling (mean and SE, jackknife, Student-t levels): known answers."""

import numpy as np
import pytest

from gg_taichi.analysis import jackknife, mean_sem, sigma_level, slope_jackknife, student_t_levels, t_quantile

def test_jackknife_of_mean_is_sem():
    rng = np.random.default_rng(23)
    rows = rng.normal(size=(9, 3))
    theta, cov = jackknife(rows, lambda c: c)
    np.testing.assert_allclose(theta, rows.mean(axis=0))
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), rows.std(axis=0, ddof=1) / 3, rtol=1e-12)


def test_mean_sem_is_the_replica_standard_error_and_skips_nan():
    rows = np.array([[1.0, 2.0], [3.0, np.nan], [5.0, 4.0]])
    mean, sem = mean_sem(rows)
    assert mean == pytest.approx([3.0, 3.0])
    # column 0: s = 2 over 3 replicas; column 1: s = sqrt(2) over the 2 finite replicas
    assert sem == pytest.approx([2.0 / np.sqrt(3.0), np.sqrt(2.0) / np.sqrt(2.0)])
    one_mean, one_sem = mean_sem(rows[:1])
    assert one_mean == pytest.approx([1.0, 2.0]) and np.all(np.isnan(one_sem))


def test_slope_jackknife_equals_the_leave_one_out_sum():
    rng = np.random.default_rng(3)
    x = np.geomspace(1.0, 100.0, 12)
    rows = x ** 0.7 * np.exp(0.05 * rng.standard_normal((6, x.size)))
    mask = x > 2.0
    slope, err = slope_jackknife(x, rows, mask)
    loo = [np.polyfit(np.log(x[mask]), np.log(np.delete(rows, k, 0).mean(0)[mask]), 1)[0] for k in range(6)]
    assert slope == pytest.approx(np.polyfit(np.log(x[mask]), np.log(rows.mean(0)[mask]), 1)[0], rel=1e-12)
    assert err == pytest.approx(np.sqrt(5.0 / 6.0 * np.sum((np.array(loo) - np.mean(loo)) ** 2)), rel=1e-9)
    assert slope_jackknife(x, rows[:1], mask)[1] != slope_jackknife(x, rows[:1], mask)[1]  # NaN for one replica


def test_student_t_levels_known_values():
    # 99.73 % two-sided (3 sigma of a normal): the t quantile with R - 1 degrees of freedom
    assert t_quantile(1 - 0.0027 / 2, 3) == pytest.approx(9.2189, abs=1e-3)  # R = 4
    assert t_quantile(1 - 0.0027 / 2, 1) == pytest.approx(235.78, rel=1e-3)  # R = 2
    assert sigma_level(None) == 3.0 and sigma_level(1) == 3.0
    assert sigma_level(4) == pytest.approx(9.2189, abs=1e-3)
    face, level = student_t_levels(64, 3.0, 1)
    assert face == 3.0 and level == pytest.approx(t_quantile(1 - 0.0027 / 2, 63))
    face2, level2 = student_t_levels(None, 3.0, 10)  # Bonferroni over 10 tests: face value rises
    assert face2 == level2 and face2 > 3.0
