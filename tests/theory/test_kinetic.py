"""Kinetic-theory numbers of the paper's scene against notes/kinetic-theory.md."""

import numpy as np
import pytest

from gg_taichi.theory import (
    TAU_V_FACTORS, c_beta, carnahan_starling_chi, collision_time, kinetic_parameters,
    sonine_a2, tau_v_candidates, volume_fraction,
)

SCENE = dict(n_particles=1000, box_length=40.0, radius=1.0, mass=1.0, temperature=1.0)


@pytest.fixture(scope="module")
def kp():
    return kinetic_parameters(**SCENE, restitution=0.8)


def test_table_of_the_notes(kp):
    assert round(kp.phi, 5) == 0.06545
    assert round(kp.chi, 5) == 1.18506
    assert round(1.0 / kp.tau_c0, 5) == 0.52512
    assert round(kp.tau_c0, 4) == 1.9043
    assert round(kp.tau0_maxwell, 2) == 31.74
    assert round(kp.tau0, 2) == 31.81
    # tau_v0 = D0 = 2.85650 sits on a rounding edge; the notes print 2.857
    assert kp.tau_v0 == pytest.approx(2.8565, abs=5e-5)
    assert kp.D0 == pytest.approx(2.8565, abs=5e-5)
    # The notes' beta = 11.11 is tau0_maxwell/tau_v0 = 4/(1-eps^2); with the a2-corrected
    # tau0 (31.81) beta is 11.14. C(beta) = 3.03 either way.
    assert round(kp.tau0_maxwell / kp.tau_v0, 2) == 11.11
    assert kp.tau0_maxwell / kp.tau_v0 == pytest.approx(4.0 / (1.0 - 0.8 ** 2), rel=1e-12)
    assert round(kp.beta, 2) == 11.14
    assert round(c_beta(kp.beta), 2) == 3.03
    assert round(c_beta(kp.tau0_maxwell / kp.tau_v0), 2) == 3.03


def test_sonine_a2():
    assert sonine_a2(0.8) == pytest.approx(-0.0125772, rel=1e-5)
    assert sonine_a2(1.0) == 0.0                       # elastic: Maxwellian
    assert sonine_a2(2 ** -0.5) == pytest.approx(0.0, abs=1e-15)  # sign change at 1/sqrt(2)
    assert sonine_a2(0.5) > 0 and sonine_a2(0.9) < 0


def test_a2_correction_is_the_cooling_factor(kp):
    # 0.24 % correction for eps = 0.8 (notes)
    assert kp.tau0_maxwell / kp.tau0 - 1 == pytest.approx(3 * kp.a2 / 16, rel=1e-12)
    assert kp.tau0 / kp.tau0_maxwell - 1 == pytest.approx(0.0024, abs=5e-5)


def test_carnahan_starling():
    assert carnahan_starling_chi(0.0) == 1.0
    h = 1e-6  # virial expansion chi = 1 + 5/2 phi + ...
    assert (carnahan_starling_chi(h) - 1) / h == pytest.approx(2.5, rel=1e-5)
    assert volume_fraction(1000, 40.0, 1.0) == pytest.approx(1000 / 40 ** 3 * np.pi * 8 / 6)


def test_collision_time_scaling():
    tc = collision_time(**SCENE)
    assert collision_time(1000, 40.0, 1.0, 1.0, 4.0) == pytest.approx(tc / 2)      # ~ T^-1/2
    assert collision_time(1000, 40.0, 1.0, 4.0, 1.0) == pytest.approx(tc * 2)      # ~ m^1/2
    # dilute limit: 1/tau_c -> 4 sqrt(pi) n sigma^2 sqrt(T/m) = n sigma^2 pi <g>, <g> = 4 sqrt(T/(pi m))
    tc_dilute = collision_time(1, 1e4, 1.0, 1.0, 1.0)
    assert 1 / tc_dilute == pytest.approx(1e-12 * 4 * np.pi * 4 / np.sqrt(np.pi), rel=1e-9)


def test_tau_v_candidates_and_choice(kp):
    eps = 0.8
    c = tau_v_candidates(kp.tau_c0, eps)
    assert set(c) == set(TAU_V_FACTORS) == {"paper", "enskog-inelastic", "sonine"}
    assert c["paper"] == pytest.approx(1.5 * kp.tau_c0)
    assert c["enskog-inelastic"] == pytest.approx(1.5 * kp.tau_c0 * 2 / (1 + eps))
    assert c["sonine"] == pytest.approx(1.5 * kp.tau_c0 * 4 / (1 + eps) ** 2)
    assert kp.tau_v_candidates == pytest.approx(c)
    for name, value in c.items():
        k = kinetic_parameters(**SCENE, restitution=eps, tau_v_factor=name)
        assert k.tau_v0 == pytest.approx(value)
        assert k.D0 == pytest.approx(SCENE["temperature"] * value / SCENE["mass"])
        assert k.beta == pytest.approx(k.tau0 / value)
    # with the "sonine" choice beta (Maxwellian tau0) is (1+eps)/(1-eps)
    k = kinetic_parameters(**SCENE, restitution=eps, tau_v_factor="sonine")
    assert k.tau0_maxwell / k.tau_v0 == pytest.approx((1 + eps) / (1 - eps))
    with pytest.raises(ValueError):
        kinetic_parameters(**SCENE, restitution=eps, tau_v_factor="nope")
    with pytest.raises(ValueError):
        kinetic_parameters(**SCENE, restitution=1.0)


def test_parameters_are_frozen(kp):
    with pytest.raises(Exception):
        kp.tau0 = 1.0


def test_velocity_time_diffusivity_and_the_elastic_msd():
    from gg_taichi.theory import elastic_msd, initial_diffusivity, velocity_time

    assert velocity_time(2.0) == 3.0  # Eq. 2: tau_v(0) = 3 tau_c(0) / 2
    assert initial_diffusivity(1.5, 3.0, 0.5) == 9.0  # D0 = T0 tau_v / m
    tau_v, D = 3.0, 9.0
    t = np.array([1e-4, 1e-3])
    assert elastic_msd(t, tau_v, D) == pytest.approx(3 * D / tau_v * t**2, rel=1e-3)  # ballistic (3 T/m) t^2
    t = np.array([1e4, 1e5])
    assert elastic_msd(t, tau_v, D) == pytest.approx(6 * D * (t - tau_v), rel=1e-12)  # diffusive 6 D (t - tau_v)
