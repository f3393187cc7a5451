"""Conservation laws, no overlaps, determinism (issue 2, correctness)."""

import numpy as np
import pytest

from gg_taichi.engine import Box, ConstantRestitution, ViscoelasticRestitution, pool

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out


def min_pair_distance(position, box_length):
    """Smallest minimum-image distance over all pairs, per replica: (R,)."""
    out = []
    for x in position:
        d = x[:, None, :] - x[None, :, :]
        d -= box_length * np.round(d / box_length)
        r2 = (d**2).sum(-1)
        np.fill_diagonal(r2, np.inf)
        out.append(np.sqrt(r2.min()))
    return np.array(out)


def kinetic_energy(sample, mass=1.0):
    return 0.5 * mass * (sample.velocity**2).sum(axis=(-1, -2))


def test_elastic_energy_conserved_over_a_million_collisions():
    eng = pool.edmd(Box(1000, 40.0), ConstantRestitution(1.0), replicas=1)
    eng.initialize(1.0, "random", seed=7)
    e0 = kinetic_energy(eng.snapshot(0.0))
    t, s = 0.0, None
    while s is None or s.n_collisions[0] < 1_000_000:
        t += 200.0
        eng.advance(t)
        s = eng.snapshot(t)
    drift = np.abs(kinetic_energy(s) / e0 - 1.0)
    assert s.n_collisions[0] >= 1_000_000
    assert drift.max() < 1e-10, drift


@pytest.mark.parametrize("law", [ConstantRestitution(1.0), ConstantRestitution(0.8),
                                 ConstantRestitution(0.3), ViscoelasticRestitution(0.2, 0.024)],
                         ids=["elastic", "eps0.8", "eps0.3", "viscoelastic"])
def test_momentum_zero_and_no_overlap_at_every_sample(law):
    box = Box(500, 31.75)  # the paper's density
    eng = pool.edmd(box, law, replicas=2)
    eng.initialize(1.0, "random", seed=3)
    for s in eng.sample(np.concatenate([[0.0], np.geomspace(0.1, 300.0, 25)])):
        p = s.velocity.sum(axis=1)  # (R, 3), m = 1
        v_th = np.sqrt((s.velocity**2).sum(-1).mean(-1))  # sqrt(3T/m)
        assert np.all(np.linalg.norm(p, axis=-1) <= 1e-12 * box.n_particles * v_th), (s.time, p)
        assert np.all(min_pair_distance(s.position, box.box_length) >= 2.0 * (1 - 1e-9)), s.time
    assert s.n_collisions.min() > 5 * box.n_particles


def test_overlap_check_can_fail():
    x = np.array([[[0.0, 0.0, 0.0], [1.9, 0.0, 0.0]]])
    assert min_pair_distance(x, 10.0)[0] < 2.0 * (1 - 1e-9)
    x = np.array([[[0.1, 0.0, 0.0], [9.0, 0.0, 0.0]]])  # across the boundary
    assert min_pair_distance(x, 10.0)[0] < 2.0 * (1 - 1e-9)


def test_determinism_same_bits_and_replicas_differ():
    def run():
        eng = pool.edmd(Box(300, 26.7), ConstantRestitution(0.8), replicas=3)
        eng.initialize(1.0, "random", seed=2015)
        eng.advance(50.0)
        return eng.snapshot(50.0)

    a, b = run(), run()
    assert np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)
    assert np.array_equal(a.n_collisions, b.n_collisions)
    assert not np.allclose(a.position[0], a.position[1])
    assert len(set(a.n_collisions.tolist())) > 1


def test_single_particle_reaches_t_end():
    eng = pool.edmd(Box(1, 10.0), ConstantRestitution(0.8))
    eng.set_state(np.array([[[5.0, 5.0, 5.0]]]), np.array([[[1.0, 0.5, -0.25]]]), 0.0)
    s = list(eng.sample([0.0, 1e3]))[-1]
    np.testing.assert_allclose(s.position[0, 0], [1005.0, 505.0, 5.0 - 250.0], rtol=1e-12)
    assert s.n_collisions[0] == 0 and s.n_crossings[0] > 0


def test_replica_split_gives_the_same_bits():
    """Replicas 0-2 in one engine equal replica 2 alone with replica_offset = 2."""
    box, law = Box(200, 23.4), ConstantRestitution(0.8)
    whole = pool.edmd(box, law, replicas=3)
    whole.initialize(1.0, "random", seed=77)
    part = pool.edmd(box, law, replicas=1)
    part.initialize(1.0, "random", seed=77, replica_offset=2)
    a = list(whole.sample([0.0, 30.0]))[-1]
    b = list(part.sample([0.0, 30.0]))[-1]
    assert np.array_equal(a.position[2], b.position[0])
    assert np.array_equal(a.velocity[2], b.velocity[0])
    assert a.n_collisions[2] == b.n_collisions[0]


def test_three_body_inelastic_collapse_is_detected():
    """Collinear spheres with eps = 0.05 < 7 - 4 sqrt(3): infinitely many collisions in finite time."""
    from gg_taichi.engine import CollapseError

    eng = pool.edmd(Box(3, 30.0), ConstantRestitution(0.05))
    pos = np.array([[[10.0, 15, 15], [12.5, 15, 15], [15.0, 15, 15]]])
    vel = np.array([[[1.0, 0, 0], [0.0, 0, 0], [-1.0, 0, 0]]])
    eng.set_state(pos, vel, 0.0)
    with pytest.raises(CollapseError, match="inelastic collapse"):
        eng.advance(100.0)
    # the same set-up with eps = 0.5 is three collisions and done
    eng = pool.edmd(Box(3, 30.0), ConstantRestitution(0.5))
    eng.set_state(pos, vel, 0.0)
    eng.advance(100.0)
    assert 1 <= eng.snapshot(100.0).n_collisions[0] < 10
