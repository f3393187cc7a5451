"""The engine against kinetic theory: collision rate, Haff's law, viscoelastic cooling."""

import numpy as np
import pytest

from gg_taichi.analysis import fit_haff
from gg_taichi.engine import Box, ConstantRestitution, ViscoelasticRestitution, pool
from gg_taichi.theory import collision_time, kinetic_parameters, viscoelastic_tau0

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

PAPER = Box(1000, 40.0)  # N = 1000, L = 40, a = 1, m = 1: phi = 0.0654


def collect(eng, times):
    """T(t) per replica, (R, time), and the samples' collision counts (R, time)."""
    T, nc = [], []
    for s in eng.sample(times):
        T.append((s.velocity**2).sum(-1).mean(-1) / 3.0)  # T = m<v^2>/3
        nc.append(s.n_collisions)
    return np.array(T).T, np.array(nc).T


@pytest.mark.parametrize("cell_factor", [1.0, 1.3, 2.0])
def test_elastic_collision_rate_is_enskog(cell_factor):
    """N/2 collisions per tau_c (Enskog, Carnahan-Starling chi); several cell sizes.

    A missed collision lowers the rate: a layer-scan bug once gave 59 % of it.
    Statistics: ~1e5 collisions, so 0.3 %; Enskog at phi = 0.065 is good to ~1 %.
    """
    tau_c = collision_time(1000, 40.0, 1.0, 1.0, 1.0)
    eng = pool.edmd(PAPER, ConstantRestitution(1.0), replicas=2, cell_factor=cell_factor)
    eng.initialize(1.0, "random", seed=4)
    _, nc = collect(eng, [10.0, 210.0])
    rate = (nc[:, 1] - nc[:, 0]).sum() / (2 * 200.0)
    expected = PAPER.n_particles / 2 / tau_c
    assert rate == pytest.approx(expected, rel=0.02), (rate, expected)


def test_haff_law_tau0_matches_kinetic_theory():
    """Paper scene, eps = 0.8, 64 replicas: tau0 within 3 % of 31.81 (Enskog chi, Sonine a2).

    Fit: OLS of T^{-1/2} = (1 + t/tau0)/sqrt(T0) over t in [2 tau_c, 3 tau0] (after the
    first collisions, the cleanest part of the homogeneous cooling state), jackknife errors
    over replicas: ~0.35 %.  Measured with 32 replicas and two seeds, the local tau0 is
    32.3-32.4 at every time up to 30 tau0, i.e. the gas cools 1.7 % slower than Enskog-
    Sonine theory at phi = 0.065; the 3 % acceptance then has a > 3.5 sigma margin.  (Windows
    out to 10 tau0 weigh the noisy late times and gave 2.4-2.6 %, one seed 3.4 % with 8
    replicas: too fragile for a test.)
    """
    kp = kinetic_parameters(1000, 40.0, 1.0, 1.0, 1.0, 0.8)
    assert kp.tau0 == pytest.approx(31.81, abs=0.01)
    eng = pool.edmd(PAPER, ConstantRestitution(0.8), replicas=64)
    eng.initialize(1.0, "random", seed=2015)
    times = np.linspace(0.0, 3 * kp.tau0, 61)
    T, _ = collect(eng, times)
    fit = fit_haff(times, T, t_min=2 * kp.tau_c0, t_max=3 * kp.tau0)
    tau0, err = fit["tau0"], fit.error("tau0")
    print(f"tau0 = {tau0:.3f} +- {err:.3f} (theory {kp.tau0:.3f})")
    assert abs(tau0 / kp.tau0 - 1) < 0.03, (tau0, err, kp.tau0)
    assert err < 0.006 * kp.tau0  # resolves the 1.3 % margin by > 2 sigma
    # and the curve is Haff's: residuals at the percent level
    assert fit.extra["rms_relative_residual"] < 0.02


def test_haff_check_fails_for_a_wrong_law():
    """The same analysis rejects eps = 0.85 as the paper's eps = 0.8."""
    kp = kinetic_parameters(1000, 40.0, 1.0, 1.0, 1.0, 0.8)
    eng = pool.edmd(PAPER, ConstantRestitution(0.85), replicas=2)
    eng.initialize(1.0, "random", seed=1)
    times = np.linspace(0.0, 5 * kp.tau0, 31)
    T, _ = collect(eng, times)
    fit = fit_haff(times, T, t_min=2 * kp.tau_c0)
    assert abs(fit["tau0"] / kp.tau0 - 1) > 0.1


def test_viscoelastic_cooling_tends_to_t_minus_five_thirds():
    """d ln T / d ln t -> -5/3 for t >> tau0 (paper, after Eq. 7).

    c1 = 0.2, c2 = 0.6 c1^2 (Brilliantov-Poeschel ratio): tau0 ~ 20 at leading
    order in c1.  Local exponent from a log-log fit over [30, 150] tau0; it must
    be within 0.06 of -5/3 and closer to it than the early exponent -- a constant
    eps (exponent -2) fails this.
    """
    c1 = 0.2
    tau0 = viscoelastic_tau0(1000, 40.0, 1.0, 1.0, 1.0, c1)
    eng = pool.edmd(PAPER, ViscoelasticRestitution(c1, 0.6 * c1**2), replicas=4)
    eng.initialize(1.0, "random", seed=5)
    times = np.concatenate([[0.0], np.geomspace(0.3 * tau0, 150 * tau0, 40)])
    T, _ = collect(eng, times)
    lnT = np.log(T.mean(0)[1:])
    lnt = np.log(times[1:])

    def slope(lo, hi):
        m = (times[1:] >= lo * tau0) & (times[1:] <= hi * tau0)
        return np.polyfit(lnt[m], lnT[m], 1)[0]

    early, late = slope(1, 5), slope(30, 150)
    assert abs(late + 5 / 3) < 0.06, (early, late)
    assert abs(late + 5 / 3) < abs(early + 5 / 3)
