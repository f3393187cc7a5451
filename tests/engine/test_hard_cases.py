"""Hard cases for the engine (issue 7): round-off at contact, simultaneous events,
inelastic collapse and its regularisations (the rules themselves: test_collision.py;
deep cooling and its momentum drift: test_sampling.py).

The engine must never hang, never let spheres overlap and never fail silently.
"""

import re

import numpy as np
import pytest

from gg_taichi.engine import Box, CollapseError, ConstantRestitution, Regularization, pool

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

SIGMA = 2.0  # sphere diameter (radius 1)


def pair(dx, dv, eps=1.0, L=40.0, record=8):
    """Two spheres at separation dx (3-vector) and relative velocity dv, centred in the box (one compiled
    engine per (L, record) from the pool: set_state restarts it)."""
    eng = pool.edmd(Box(2, L), ConstantRestitution(eps), record_events=record)
    c = np.full(3, L / 2)
    dx, dv = np.asarray(dx, float), np.asarray(dv, float)
    pos = np.array([[c + dx / 2, c - dx / 2]])
    vel = np.array([[dv / 2, -dv / 2]])
    eng.set_state(pos, vel, 0.0)
    return eng


def test_overlapping_approaching_pair_collides_at_once_and_only_once():
    # 1e-13 sigma of overlap: what a collision's round-off leaves behind
    eng = pair([SIGMA * (1 - 1e-13), 0, 0], [-1.0, 0, 0])
    eng.advance(5.0)  # they fly apart; a second meeting needs ~ L - 2a = 38 time units
    log = eng.event_log()[0]
    assert len(log["t"]) == 1 and log["t"][0] == 0.0
    np.testing.assert_allclose(log["v_i"][0], [0.5, 0, 0], rtol=1e-12)  # reversed


def test_overlapping_receding_pair_is_left_alone():
    eng = pair([SIGMA * (1 - 1e-13), 0, 0], [+1.0, 0, 0])
    eng.advance(5.0)
    assert eng.snapshot(5.0).n_collisions[0] == 0


def test_pair_at_rest_relative_to_each_other_never_collides_and_the_loop_ends():
    eng = pool.edmd(Box(2, 20.0), ConstantRestitution(0.8))
    pos = np.array([[[10.0, 10, 10], [12.0, 10, 10]]])  # touching
    vel = np.array([[[0.3, -0.2, 0.1], [0.3, -0.2, 0.1]]])  # same velocity
    eng.set_state(pos, vel, 0.0)
    s = list(eng.sample([0.0, 1e4]))[-1]
    assert s.n_collisions[0] == 0 and s.n_crossings[0] > 0
    np.testing.assert_allclose(s.position[0, 0], [3010.0, -1990.0, 1010.0], rtol=1e-12)


@pytest.mark.parametrize("miss", [1e-12, 1e-9, 1e-6])
def test_grazing_collision_happens_once(miss):
    """Impact parameter sigma (1 - miss): the discriminant is ~ 0; one collision, not two."""
    b = SIGMA * (1 - miss)
    eng = pair([-10.0, b, 0], [1.0, 0, 0])
    eng.advance(20.0)
    log = eng.event_log()[0]
    assert len(log["t"]) == 1
    t_exact = 10.0 - np.sqrt(SIGMA**2 - b**2)
    assert abs(log["t"][0] - t_exact) < 1e-6
    s = eng.snapshot(20.0)
    assert np.linalg.norm(s.position[0, 0] - s.position[0, 1]) > SIGMA


def test_grazing_miss_is_not_a_collision():
    eng = pair([-10.0, SIGMA * (1 + 1e-9), 0], [1.0, 0, 0])
    eng.advance(20.0)
    assert eng.snapshot(20.0).n_collisions[0] == 0


def test_symmetric_three_body_simultaneous_collision_is_deterministic():
    """Both outer spheres hit the middle one at the same instant (an exact tie)."""
    pos = np.array([[[10.0, 15, 15], [13.0, 15, 15], [16.0, 15, 15]]])
    vel = np.array([[[1.0, 0, 0], [0.0, 0, 0], [-1.0, 0, 0]]])

    def run():
        eng = pool.edmd(Box(3, 30.0), ConstantRestitution(1.0), record_events=10)
        eng.set_state(pos, vel, 0.0)
        eng.advance(5.0)
        return eng.snapshot(5.0), eng.event_log()[0]

    (a, la), (b, lb) = run(), run()
    assert np.array_equal(a.velocity, b.velocity) and np.array_equal(la["i"], lb["i"])
    assert 2 <= a.n_collisions[0] <= 3  # a tie resolved in sequence: no repeats
    assert la["t"][0] == la["t"][1] == 1.0  # the two contacts are simultaneous
    np.testing.assert_allclose(a.velocity[0].sum(0), 0.0, atol=1e-15)  # momentum
    np.testing.assert_allclose((a.velocity[0] ** 2).sum(), 2.0, rtol=1e-14)  # energy
    d = np.diff(a.position[0, :, 0])
    assert np.all(d >= SIGMA * (1 - 1e-12))


def test_lattice_start_with_equal_speeds():
    """fcc sites, every speed equal and along an axis: crossings and collisions tie in
    bulk.  No overlap, energy and momentum kept, same bits twice."""
    from gg_taichi.engine.placement import fcc_positions

    box = Box(256, 20.0)  # 4 x 4^3 sites, phi = 0.13
    x = fcc_positions(box, seed=0, replica=0)[None]
    axis = np.arange(box.n_particles) % 3
    sign = np.where((np.arange(box.n_particles) // 3) % 2 == 0, 1.0, -1.0)
    v = np.zeros_like(x)
    v[0, np.arange(box.n_particles), axis] = sign
    v -= v.mean(axis=1, keepdims=True)

    def run():
        eng = pool.edmd(box, ConstantRestitution(1.0))
        eng.set_state(x, v, 0.0)
        return list(eng.sample([0.0, 2.0, 50.0]))

    a, b = run(), run()
    assert np.array_equal(a[-1].position, b[-1].position)
    s = a[-1]
    assert s.n_collisions[0] > 2 * box.n_particles
    np.testing.assert_allclose((s.velocity**2).sum(), (v**2).sum(), rtol=1e-12)
    assert np.abs(s.velocity.sum(axis=1)).max() < 1e-12
    from test_invariants import min_pair_distance

    assert min_pair_distance(s.position, box.box_length)[0] >= SIGMA * (1 - 1e-9)


# ------------------------------------------------------------------ inelastic collapse
DENSE = Box(1000, 24.08)  # phi = 0.30


def collapse_run(reg=None, max_event_rate=None, t_end=30.0):
    eng = pool.edmd(DENSE, ConstantRestitution(0.2), replicas=1, regularization=reg,
                    max_event_rate=max_event_rate)
    eng.initialize(1.0, "random", seed=1)
    return eng, list(eng.sample(np.concatenate([[0.0], np.geomspace(0.01, t_end, 20)])))


def test_collapse_without_regularisation_is_detected_by_the_stall():
    with pytest.raises(CollapseError, match="restitution.tc"):
        collapse_run()


def test_collapse_detected_by_the_event_rate_bound():
    # a bound below the collapse's rate but far above the gas's (~30 events per particle
    # per unit time at T0): it trips first, with the rate in the message
    with pytest.raises(CollapseError, match="max_events_per_particle_per_time"):
        collapse_run(max_event_rate=2e3)


def test_a_collapse_at_one_instant_names_the_events_that_ran_there():
    # the bound of the hard-case spec (1e4): the gas's rate stays below it until a chunk of events runs at
    # one instant; the message counts those events (it once read "0") and the collisions or crossings among
    # them. Which they are is round-off's: mostly touching pairs found receding on an Intel Xeon, all
    # collisions on an AMD EPYC
    with pytest.raises(CollapseError) as stop:
        collapse_run(max_event_rate=1e4)
    ran = re.search(r"(\d+) events ran without time advancing at t = \S+ \((\d+) of them", str(stop.value))
    assert ran, str(stop.value)
    assert int(ran.group(1)) == max(100_000, 200 * DENSE.n_particles) >= int(ran.group(2)), str(stop.value)


@pytest.mark.parametrize("reg", [Regularization(tc=1e-5), Regularization(v_star=1e-4)], ids=["tc", "v_star"])
def test_regularisations_carry_the_collapsing_gas_through(reg):
    eng, samples = collapse_run(reg)
    s = samples[-1]
    assert s.time == 30.0 and s.n_collisions[0] > 10 * DENSE.n_particles
    from test_invariants import min_pair_distance

    assert min_pair_distance(s.position, DENSE.box_length)[0] >= SIGMA * (1 - 1e-9)
    T = (s.velocity**2).sum(-1).mean() / 3
    assert T < 0.1  # still cooling: the regularisation only acts on collapsing chains
