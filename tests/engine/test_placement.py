"""The initial state (gg_taichi/engine/placement.py): random sequential addition, the fcc
lattice and Maxwellian velocities at exactly T0."""

import numpy as np
import pytest

from gg_taichi.engine import Box, ConstantRestitution, pool
from gg_taichi.engine.placement import PlacementError, fcc_positions
from gg_taichi.theory.geometry import fcc_cells, lattice_geometry

from test_invariants import min_pair_distance


@pytest.mark.slow
def test_initial_state_exact_temperature_zero_momentum():
    box = Box(1000, 40.0)
    eng = pool.edmd(box, ConstantRestitution(0.8), replicas=3)
    eng.initialize(2.5, "random", seed=1)
    s = eng.snapshot(0.0)
    T = (s.velocity**2).sum(-1).mean(-1) / 3.0  # T = m<v^2>/3
    np.testing.assert_allclose(T, 2.5, rtol=1e-13)
    assert np.abs(s.velocity.sum(1)).max() < 1e-12
    assert np.all(min_pair_distance(s.position, box.box_length) >= 2.0)
    # Maxwellian: kurtosis of a component is 3; pooled over the 3 components (9000 draws,
    # standard error ~0.05; one component alone, 3000 draws, sits at 3.34 for this seed)
    vx = s.velocity.ravel()
    assert abs(np.mean(vx**4) / np.mean(vx**2) ** 2 - 3.0) < 0.3


@pytest.mark.slow
def test_lattice_start():
    box = Box(500, 16.0)  # phi = 0.51 -> fcc with 4 * 5^3 = 500 sites, gap 2.26 > 2a
    eng = pool.edmd(box, ConstantRestitution(1.0))
    eng.initialize(1.0, "lattice", seed=2)
    s = eng.snapshot(0.0)
    assert min_pair_distance(s.position, 16.0)[0] >= 2.0
    eng.advance(5.0)
    assert min_pair_distance(eng.snapshot(5.0).position, 16.0)[0] >= 2.0 * (1 - 1e-9)


@pytest.mark.parametrize("n, k", [(1, 1), (4, 1), (5, 2), (32, 2), (33, 3), (500, 5), (501, 6), (2048, 8),
                                  (4 * 1000**3, 1000), (4 * 1000**3 + 1, 1001)])
def test_fcc_lattice_size_is_the_exact_integer_ceiling(n, k):
    """k = ceil((N/4)^(1/3)) unit cells per side, exactly (no float cube root at 4 k^3)."""
    assert fcc_cells(n) == k
    if n <= 2048:
        x = fcc_positions(Box(n, 4.0 * k), seed=1, replica=0)
        assert x.shape == (n, 3)
        # sites of k^3 unit cells of edge a = L / k, offset by a quarter cell: x / a = 1/4 mod 1/2
        a = 4.0 * k / k
        assert np.allclose((x / a) % 0.5, 0.25)


def test_fcc_sites_fill_the_box_and_keep_apart():
    box = Box(500, 16.0)  # 4 * 5^3 sites: every site used
    x = fcc_positions(box, seed=0, replica=0)
    assert len(np.unique(x, axis=0)) == 500
    assert np.all((x > 0) & (x < box.box_length))
    nn = lattice_geometry(500, 16.0, 1.0).fcc_nn_distance
    assert min_pair_distance(x[None], 16.0)[0] == pytest.approx(nn, rel=1e-12)


def test_fcc_subset_is_keyed_by_seed_and_replica():
    box = Box(100, 20.0)  # 4 * 3^3 = 108 sites, 100 drawn
    a = fcc_positions(box, seed=3, replica=0)
    assert np.array_equal(a, fcc_positions(box, seed=3, replica=0))
    assert not np.array_equal(a, fcc_positions(box, seed=3, replica=1))
    assert not np.array_equal(a, fcc_positions(box, seed=4, replica=0))
    assert len(np.unique(a, axis=0)) == 100


def test_fcc_that_does_not_fit_is_refused_with_the_remedy():
    # 4 * 5^3 = 500 sites in L: nearest neighbours L / (5 sqrt 2) apart, 2a = 2 needs L > 14.142
    geo = lattice_geometry(500, 14.1, 1.0)
    assert not geo.fits and lattice_geometry(500, 14.2, 1.0).fits
    with pytest.raises(PlacementError, match="does not fit N = 500 .* enlarge the box"):
        fcc_positions(Box(500, 14.1), seed=0, replica=0)
    assert fcc_positions(Box(500, 14.2), seed=0, replica=0).shape == (500, 3)


def test_a_single_sphere_always_fits():
    """One sphere has no neighbour: the lattice check does not apply (engine's exception)."""
    box = Box(1, 2.5)  # 4 sites, nearest neighbours 1.77 apart < 2a
    assert not lattice_geometry(1, 2.5, 1.0).fits
    x = fcc_positions(box, seed=0, replica=0)
    assert x.shape == (1, 3) and np.all((x > 0) & (x < 2.5))


@pytest.mark.slow
def test_jammed_random_placement_names_the_remedy():
    eng = pool.edmd(Box(100, 12.0), ConstantRestitution(1.0))  # phi = 0.24, jams with few attempts
    with pytest.raises(PlacementError, match="placement: lattice"):
        eng.initialize(1.0, "random", seed=0, max_attempts_per_particle=1)
