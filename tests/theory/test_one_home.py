"""Every formula of the physics lives once, in gg_taichi/theory/: each of its users gives theory's value.

Users are the spec's validation and time grids (gg_taichi.specs), the engine's Python side
(gg_taichi.engine), the SBM's law (gg_taichi.sbm.law), the analysis and the report.
"""

import numpy as np
import pytest

from gg_taichi import specs, theory
from gg_taichi.analysis import fit_haff, resampling
from gg_taichi.theory import geometry, kinetic, restitution

PAPER = """name: paper
system: {n_particles: 1000, box_length: 40.0, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.8}
initial: {temperature: 1.3}
sampling: {t_end: 1000.0}
seed: 1
"""
VISCO = """name: visco
system: {n_particles: 512, box_length: 30.0}
restitution: {law: viscoelastic, c1: 0.1, c2: 0.004, v_star: 0.05}
sampling: {t_end: 100.0}
seed: 1
"""


@pytest.fixture(scope="module")
def paper():
    return specs.parse_spec(PAPER)


def test_volume_fraction_and_density(paper):
    from gg_taichi.engine import Box

    phi = geometry.volume_fraction(1000, 40.0, 1.0)
    assert phi == pytest.approx(1000 * 4 / 3 * np.pi / 40.0**3, rel=1e-15)
    assert specs.volume_fraction(paper) == phi
    assert Box(1000, 40.0, 1.0, 1.0).volume_fraction == pytest.approx(phi, rel=1e-15)
    assert Box(1000, 40.0).number_density == pytest.approx(geometry.number_density(1000, 40.0), rel=1e-15)
    assert theory.volume_fraction is geometry.volume_fraction


def test_enskog_collision_time(paper):
    tau_c = kinetic.collision_time(1000, 40.0, 1.0, 1.0, 1.3)
    phi = geometry.volume_fraction(1000, 40.0, 1.0)
    n, sigma = 1000 / 40.0**3, 2.0
    chi = (1 - phi / 2) / (1 - phi) ** 3
    assert tau_c == pytest.approx(1.0 / (4 * np.sqrt(np.pi) * n * sigma**2 * chi * np.sqrt(1.3)), rel=1e-14)
    assert specs.collision_time(paper) == tau_c  # the log grid's t_min is tau_c / 100: same bits
    assert specs.t_min(paper) == min(1e-2 * tau_c, 1e-5 * 1000.0)
    from gg_taichi.report.common import kinetic as report_kinetic

    assert report_kinetic(paper).tau_c0 == tau_c


def test_fcc_lattice(paper):
    from gg_taichi.engine import Box
    from gg_taichi.engine.placement import fcc_positions

    geo = geometry.lattice_geometry(1000, 40.0, 1.0)
    assert geo.fcc_cells == geometry.fcc_cells(1000) == 7  # 4 * 7^3 = 1372 >= 1000 > 4 * 6^3
    assert specs.lattice_geometry(paper) == geo
    sites = fcc_positions(Box(1000, 40.0), seed=1, replica=0)
    spacing = np.diff(np.unique(np.round(sites[:, 0], 6)))  # half a cell between the x planes
    assert len(sites) == 1000 and spacing.min() == pytest.approx(40.0 / geo.fcc_cells / 2, rel=1e-6)
    for n in (1, 4, 5, 32, 108, 4 * 10**3, 4 * 10**3 + 1, 10**6):
        k = geometry.fcc_cells(n)
        assert 4 * k**3 >= n and (k == 1 or 4 * (k - 1) ** 3 < n)


def test_restitution_law():
    from gg_taichi.engine import ConstantRestitution, ViscoelasticRestitution

    v = np.geomspace(1e-6, 1e3, 200)
    visco = specs.parse_spec(VISCO).restitution
    ref = restitution.restitution_coefficient(v, "viscoelastic", c1=0.1, c2=0.004, v_star=0.05)
    assert np.array_equal(specs.restitution_coefficient(visco, v), ref)
    x = np.minimum(v**0.2, 0.1 / 0.008)
    by_hand = np.where(v < 0.05, 1.0, np.clip(1 - 0.1 * x + 0.004 * x * x, 0, 1))
    assert np.allclose(ref, by_hand, rtol=1e-14, atol=0)
    assert np.array_equal(ViscoelasticRestitution(0.1, 0.004)(v),
                          restitution.viscoelastic_restitution(v, 0.1, 0.004))
    assert ViscoelasticRestitution(0.1, 0.004).v_star == restitution.viscoelastic_v_star(0.1, 0.004)
    assert ViscoelasticRestitution(0.1, 0.004).eps_min == restitution.viscoelastic_eps_min(0.1, 0.004)
    assert np.array_equal(ConstantRestitution(0.8)(v), restitution.restitution_coefficient(v, "constant", value=0.8))


def test_haff_law(paper):
    tau0 = float(kinetic.haff_time(kinetic.collision_time(1000, 40.0, 1.0, 1.0, 1.3), 0.8))
    assert specs.haff_temperature_ratio(paper) == pytest.approx(float(theory.haff_temperature(1000.0, 1.0, tau0)),
                                                                rel=1e-14)
    t = np.linspace(0.0, 500.0, 60)
    fit = fit_haff(t, theory.haff_temperature(t, 1.3, tau0))  # the analysis fits theory's law exactly
    assert [fit.params["T0"], fit.params["tau0"]] == pytest.approx([1.3, tau0], rel=1e-9)


def test_sbm_law_and_compressibility():
    from gg_taichi.sbm.law import SbmLaw

    law = SbmLaw(D0=0.7, tau0=12.0, tau_v0=1.5, alpha=1 / 6)
    t = np.geomspace(1e-3, 1e4, 50)
    assert np.array_equal(law.diffusivity(t), theory.sbm_diffusivity(t, 12.0, 0.7, 1 / 6))
    assert np.array_equal(law.tau_v(t), theory.sbm_tau_v(t, 12.0, 1.5, 1 / 6))
    # Z = 1 + W / (3 N T dt): the task recorder's Z is theory's
    from gg_taichi.harness import tasks

    assert tasks.virial_compressibility is kinetic.virial_compressibility
    assert kinetic.virial_compressibility(6.0, 10, 2.0, 0.5) == 1.0 + 6.0 / (3 * 10 * 2.0 * 0.5)


def test_the_report_and_the_analysis_share_one_error_estimate():
    import sys

    from gg_taichi.report import checks, common, plotting, stability

    figures = sys.modules["gg_taichi.report.figures"]  # the package's name `figures` is the dispatcher
    assert checks.slope_jackknife is resampling.slope_jackknife
    assert checks.mean_sem is figures.mean_sem is plotting.mean_sem is resampling.mean_sem
    assert common.sigma_level is resampling.sigma_level
    assert stability.carnahan_starling_z is kinetic.carnahan_starling_z


def test_velocity_time_and_diffusivity_of_the_report_and_the_sbm():
    from gg_taichi.report.common import visco
    from gg_taichi.sbm.law import law_from_spec

    spec = specs.parse_spec(VISCO)
    tau_c = kinetic.collision_time(512, 30.0, 1.0, 1.0, 1.0)
    vp = visco(spec)
    assert vp.tau_v0 == kinetic.velocity_time(tau_c) == 1.5 * tau_c
    assert vp.D0 == kinetic.initial_diffusivity(1.0, vp.tau_v0, 1.0)
    sbm = specs.parse_spec("name: s\nmodel: sbm\nsbm: {n_particles: 10, law: from_edmd, edmd: {system: {n_particles: 512, "
                           "box_length: 30.0}, restitution: {law: viscoelastic, c1: 0.1, c2: 0.004}}}\n"
                           "sampling: {t_end: 10.0}\nseed: 1\n")
    law = law_from_spec(sbm.sbm)
    assert (law.tau_v0, law.D0, law.alpha) == (vp.tau_v0, vp.D0, 1.0 / 6.0)
