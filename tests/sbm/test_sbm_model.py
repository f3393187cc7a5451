"""The SBM model (paper Eq. 8) against its exact theory; integrators; determinism."""

import numpy as np
import pytest

from gg_taichi import specs
from gg_taichi.harness import tasks
from scenes import sbm_ultraslow
from gg_taichi.sbm import SBM, SbmLaw, step_constants, step_schedule
from gg_taichi.theory import sbm_msd, sbm_tamsd, sbm_velocity_correlation, sbm_velocity_variance

ULTRA = SbmLaw(D0=2.0, tau0=25.0, tau_v0=2.0, alpha=0.0)


def simulate(law, times, M, integrator="exact", dt=0.05, growth=1.0, seed=1, replicas=1):
    """x, v at each of ``times`` (sorted, > 0): arrays (time, R, M, 3)."""
    m = SBM(replicas, M, integrator)
    m.start(law, seed)
    xs, vs, t_prev = [], [], 0.0
    for t in times:
        e = step_schedule(t_prev, t, dt, growth)
        m.run(step_constants(law, e[:-1], e[1:], integrator))
        xs.append(m.positions())
        vs.append(m.velocities())
        t_prev = t
    return np.array(xs), np.array(vs)


def z(measured, expected, samples):
    """Pull of a mean of squares: SE from the per-walker scatter."""
    se = samples.std() / np.sqrt(samples.size)
    return (measured - expected) / se


@pytest.mark.slow
def test_msd_and_velocity_correlation_against_theory():
    """M = 1e5 walkers, ultraslow law: <R^2>, <v^2> and <v(t1) v(t2)> within 4 sigma, over ~440
    exact steps growing from 0.05 by 1 % a step (8000 uniform ones cost 30 s for the same pulls: the
    walkers' count sets the power; tau0 26 for 25 fails at 28 sigma, tau_v0 2.1 for 2 at 18)."""
    times = np.array([0.5, 5.0, 20.0, 100.0, 400.0])
    x, v = simulate(ULTRA, times, 100_000, growth=1.01)
    for k, t in enumerate(times):
        r2 = (x[k] ** 2).sum(-1)
        assert abs(z(r2.mean(), sbm_msd(t, 25.0, 2.0, 2.0), r2)) < 4, t
        v2 = (v[k] ** 2).mean(-1)
        assert abs(z(v2.mean(), sbm_velocity_variance(t, 25.0, 2.0, 2.0), v2)) < 4, t
    c = (v[1] * v[2]).mean(-1)  # per component, t1 = 5, t2 = 20
    assert abs(z(c.mean(), sbm_velocity_correlation(5.0, 20.0, 25.0, 2.0, 2.0), c)) < 4


def test_exact_steps_on_the_40_point_log_grid_only():
    """Default steps: one exact transition per output interval of the 40-point log grid
    (t = 0.04 ... 2000, the issue-17 scene); <R^2>, <v^2> at every time and <v(t1) v(t2)>
    within 4 sigma of the theory at M = 1e5 (the midpoint scheme fails this)."""
    spec = specs.parse_spec("""
name: sbm-log-grid
model: sbm
sbm: {n_particles: 100000, law: ultraslow, D0: 2.0, tau0: 25.0, tau_v0: 2.0}
sampling: {t_end: 2000.0, log_samples: 40}
output: {trajectories: false}
replicas: 1
seed: 17
backend: {arch: cpu}
""")
    times = specs.log_times(spec)[1:]
    assert times.size == 40 and spec.sbm.dt is None
    x, v = simulate(ULTRA, times, 100_000, dt=None, seed=17)
    assert step_schedule(times[0], times[1]).size == 2  # a single step per output interval
    for k, t in enumerate(times):
        r2 = (x[k] ** 2).sum(-1)
        assert abs(z(r2.mean(), sbm_msd(t, 25.0, 2.0, 2.0), r2)) < 4, t
        v2 = (v[k] ** 2).mean(-1)
        assert abs(z(v2.mean(), sbm_velocity_variance(t, 25.0, 2.0, 2.0), v2)) < 4, t
    for k1, k2 in ((10, 20), (25, 30), (30, 39)):
        c = (v[k1] * v[k2]).mean(-1)
        th = sbm_velocity_correlation(times[k1], times[k2], 25.0, 2.0, 2.0)
        assert abs(z(c.mean(), th, c)) < 4, (times[k1], times[k2])


def test_exact_constants_reduce_to_the_ou_step_for_constant_coefficients():
    """alpha = 1 (constant D, tau_v): the exact step's kernel constants are the OU step's."""
    ou = SbmLaw(D0=1.0, tau0=1.0, tau_v0=2.0, alpha=1.0)
    t0 = np.array([0.0, 3.0, 10.0])
    t1 = t0 + np.array([1e-3, 0.7, 30.0])
    np.testing.assert_allclose(step_constants(ou, t0, t1, "exact"), step_constants(ou, t0, t1, "midpoint"),
                               rtol=1e-12, atol=1e-300)


def test_ballistic_and_long_time_limits():
    x, v = simulate(ULTRA, np.array([0.02, 3000.0]), 50_000, dt=0.01, growth=1.002)
    r2 = (x[0] ** 2).sum(-1).mean()
    np.testing.assert_allclose(r2, 3 * 2.0 / 2.0 * 0.02**2, rtol=0.02)  # 3 D0 t^2 / tau_v0
    # long times: the logarithm, 6 D0 tau0 (beta/(beta-1))^2 log t to leading order
    R2 = (x[1] ** 2).sum(-1)
    assert abs(z(R2.mean(), sbm_msd(3000.0, 25.0, 2.0, 2.0), R2)) < 4


@pytest.mark.parametrize("integrator, dt", [("exact", None), ("exact", 0.5), ("midpoint", 0.01),
                                            ("midpoint", 4.0)])
def test_exact_integrator_is_exact_for_constant_coefficients(integrator, dt):
    """alpha = 1: an Ornstein-Uhlenbeck process; both OU updates have no step-size error."""
    ou = SbmLaw(D0=1.0, tau0=1.0, tau_v0=2.0, alpha=1.0)
    x, v = simulate(ou, np.array([8.0]), 100_000, integrator, dt=dt)
    r2 = (x[0] ** 2).sum(-1)
    expected = 6 * 1.0 * (8.0 - 2.0 * (1 - np.exp(-8.0 / 2.0)))  # 6 D (t - tau (1 - e^-t/tau))
    assert abs(z(r2.mean(), expected, r2)) < 4
    v2 = (v[0] ** 2).mean(-1)
    assert abs(z(v2.mean(), 0.5, v2)) < 4  # D / tau_v


def test_euler_maruyama_converges_at_first_order():
    """Stationary <v_x^2> of Euler-Maruyama is (D/tau_v)/(1 - h/(2 tau_v)): error ~ h."""
    ou = SbmLaw(D0=1.0, tau0=1.0, tau_v0=2.0, alpha=1.0)
    errs = []
    for h in (0.8, 0.4, 0.2):
        _, v = simulate(ou, np.array([40.0]), 200_000, "euler", dt=h, seed=7)
        errs.append((v[0] ** 2).mean() / 0.5 - 1)
    np.testing.assert_allclose(errs, [0.8 / 4 / (1 - 0.8 / 4), 0.4 / 4 / (1 - 0.4 / 4), 0.2 / 4 / (1 - 0.2 / 4)],
                               atol=0.01)
    assert 1.7 < errs[0] / errs[1] < 2.5 and 1.7 < errs[1] / errs[2] < 2.5


def test_tamsd_matches_its_exact_value():
    """Default steps: one exact step per interval of the merged uniform and log grids."""
    spec = specs.parse_spec("""
name: sbm-tamsd
model: sbm
sbm: {n_particles: 20000, law: ultraslow, D0: 2.0, tau0: 25.0, tau_v0: 2.0, integrator: exact}
sampling: {t_end: 400.0, log_samples: 10, uniform_dt: 1.0, uniform_t_max: 400.0}
replicas: 2
seed: 4
backend: {arch: cpu}
""")
    from gg_taichi.analysis import tamsd

    res = tasks.run_task(spec.to_yaml(), 0, 2, keep_uniform=True)
    tm = tamsd(res.uniform_position, 1.0, lags=[1, 10, 50, 200], lengths=[400])
    th = sbm_tamsd(tm.lags, 400.0, 25.0, 2.0, 2.0)
    pulls = (tm.mean[0] - th) / np.sqrt(tm.sem[0] ** 2 + (0.002 * th) ** 2)
    assert np.all(np.abs(pulls) < 4), (tm.mean[0], th, tm.sem[0])


def test_bit_identical_reruns_and_replicas_differ():
    a = simulate(ULTRA, np.array([10.0]), 1000, replicas=2)
    b = simulate(ULTRA, np.array([10.0]), 1000, replicas=2)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.allclose(a[0][0, 0], a[0][0, 1])


def test_step_schedule_hits_every_output_and_grows():
    e = step_schedule(0.0, 100.0, 0.1, 1.05)
    assert e[0] == 0.0 and e[-1] == 100.0 and np.all(np.diff(e) > 0)
    assert np.diff(e)[-2] > 10 * np.diff(e)[0]
    u = step_schedule(2.0, 3.0, 0.3)
    np.testing.assert_allclose(u, [2.0, 2.3, 2.6, 2.9, 3.0])
    np.testing.assert_array_equal(step_schedule(2.0, 3.0), [2.0, 3.0])  # no cap: one step


@pytest.mark.slow
def test_sbm_dataset_through_the_harness_and_report(tmp_path):
    import xarray as xr

    from gg_taichi import harness, report

    spec = specs.parse_spec(sbm_ultraslow("sbm-report", 2000, 200.0, 12, 1.0, replicas=8, seed=9))
    out = tmp_path / "s.nc"
    harness.run_spec(spec, out, progress=False, log=lambda m: None)
    ds = xr.open_dataset(out)
    assert ds.attrs["source"].endswith("paper Eq. 8 (Taichi)") and ds.sizes["particle"] == 2000
    checks = {c.name: c.verdict for c in report.run_checks(report.load(out))}
    assert checks == {"sbm-msd": "pass", "sbm-velocity-variance": "pass", "sbm-tamsd": "pass"}
    bad = ds.load()
    bad["msd"] = bad.msd * 1.05
    bad.to_netcdf(tmp_path / "bad.nc")
    assert {c.name: c.verdict for c in report.run_checks(report.load(tmp_path / "bad.nc"))}["sbm-msd"] == "fail"


@pytest.mark.parametrize("integrator,alpha", [("exact", 0.0), ("exact", 1 / 6), ("midpoint", 1 / 6), ("euler", 0.0)])
def test_a_block_of_samples_in_one_launch_gives_the_bits_of_a_launch_per_interval(integrator, alpha):
    """SBM.run_samples (the harness's path: steps of many output intervals in one launch, each sample written
    where it falls) against SBM.run per interval and a copy of the state."""
    from gg_taichi.engine.edmd import SampleBlock

    law = SbmLaw(D0=2.0, tau0=25.0, tau_v0=2.0, alpha=alpha)
    grid = np.concatenate([[0.0], np.geomspace(0.1, 300.0, 30)])
    dt = None if integrator == "exact" else 0.2
    coefs, ends, t_prev = [], [], 0.0
    for t in grid:
        e = step_schedule(t_prev, t, dt, 1.02)
        coefs.append(step_constants(law, e[:-1], e[1:], integrator))
        ends.append(len(e) - 1)
        t_prev = t
    a, b = SBM(2, 300, integrator), SBM(2, 300, integrator)
    a.start(law, 4)
    b.start(law, 4)
    uniform = np.arange(grid.size) % 3 == 0
    us = np.where(uniform, np.cumsum(uniform) - 1, -1)
    block = SampleBlock.allocate(2, 300, us, np.arange(grid.size), np.float64)
    b.run_samples(np.concatenate(coefs), np.cumsum(ends), block)
    rows = block.upos.to_numpy()
    for k, c in enumerate(coefs):
        a.run(c)
        assert np.array_equal(block.lpos[:, k], a.x) and np.array_equal(block.lvel[:, k], a.v), k
        if us[k] >= 0:
            assert np.array_equal(rows[:, us[k]], a.x), k
    assert a.step == b.step == sum(ends)
