"""Hard cases for the engine (issue 7): round-off at contact, simultaneous events,
inelastic collapse and its regularisations, deep cooling.

The engine must never hang, never let spheres overlap and never fail silently.
"""

import numpy as np
import pytest

from gg_taichi.engine import EDMD, Box, CollapseError, ConstantRestitution, Regularization
from gg_taichi.theory import kinetic_parameters

SIGMA = 2.0  # sphere diameter (radius 1)


_ENGINES = {}  # one compiled engine per configuration: set_state restarts it


def pair(dx, dv, eps=1.0, L=40.0, record=8):
    """Two spheres at separation dx (3-vector) and relative velocity dv, centred in the box."""
    key = (eps, L, record)
    if key not in _ENGINES:
        _ENGINES[key] = EDMD(Box(2, L), ConstantRestitution(eps), record_events=record)
    eng = _ENGINES[key]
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
    eng = EDMD(Box(2, 20.0), ConstantRestitution(0.8))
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
        eng = EDMD(Box(3, 30.0), ConstantRestitution(1.0), record_events=10)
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
    from gg_taichi.engine.edmd import fcc_positions

    box = Box(256, 20.0)  # 4 x 4^3 sites, phi = 0.13
    x = fcc_positions(box, seed=0, replica=0)[None]
    axis = np.arange(box.n_particles) % 3
    sign = np.where((np.arange(box.n_particles) // 3) % 2 == 0, 1.0, -1.0)
    v = np.zeros_like(x)
    v[0, np.arange(box.n_particles), axis] = sign
    v -= v.mean(axis=1, keepdims=True)

    def run():
        eng = EDMD(box, ConstantRestitution(1.0))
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
    eng = EDMD(DENSE, ConstantRestitution(0.2), replicas=1, regularization=reg,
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


@pytest.mark.parametrize("reg", [Regularization(tc=1e-5), Regularization(v_star=1e-4)], ids=["tc", "v_star"])
def test_regularisations_carry_the_collapsing_gas_through(reg):
    eng, samples = collapse_run(reg)
    s = samples[-1]
    assert s.time == 30.0 and s.n_collisions[0] > 10 * DENSE.n_particles
    from test_invariants import min_pair_distance

    assert min_pair_distance(s.position, DENSE.box_length)[0] >= SIGMA * (1 - 1e-9)
    T = (s.velocity**2).sum(-1).mean() / 3
    assert T < 0.1  # still cooling: the regularisation only acts on collapsing chains


def test_tc_model_makes_close_repeats_elastic():
    """Two spheres in a tiny box meet again sooner than tc: the repeat is elastic."""
    L = 6.5
    for tc, expect_elastic in ((1e-3, False), (100.0, True)):
        eng = EDMD(Box(2, L), ConstantRestitution(0.5), record_events=4,
                   regularization=Regularization(tc=tc))
        c = L / 2
        eng.set_state(np.array([[[c - 1.5, c, c], [c + 1.5, c, c]]]),
                      np.array([[[1.0, 0, 0], [-1.0, 0, 0]]]), 0.0)
        eng.advance(10.0)
        log = eng.event_log()[0]
        assert len(log["t"]) >= 2
        v_rel = [abs(vi[0] - vj[0]) for vi, vj in zip(log["v_i"], log["v_j"])]
        assert v_rel[0] == pytest.approx(1.0)  # first collision: eps = 0.5 of 2
        assert (v_rel[1] == pytest.approx(v_rel[0])) == expect_elastic


def test_v_star_rule_is_elastic_below_and_inelastic_above():
    for speed, expect in ((1e-3, 1.0), (1.0, 0.5)):
        eng = EDMD(Box(2, 40.0), ConstantRestitution(0.5), record_events=2,
                   regularization=Regularization(v_star=1e-2))
        c = 20.0
        eng.set_state(np.array([[[c - 1.5, c, c], [c + 1.5, c, c]]]),
                      np.array([[[speed / 2, 0, 0], [-speed / 2, 0, 0]]]), 0.0)
        eng.advance(2.0 / speed)
        log = eng.event_log()[0]
        assert abs(log["v_i"][0][0] - log["v_j"][0][0]) == pytest.approx(expect * speed)


# ------------------------------------------------------------------ deep cooling
def test_deep_cooling_holds_haff_to_1e_minus_40():
    """The paper scene to T/T0 ~ 1e-40 (t = 4e21): local tau0 within 5 % of the fit."""
    kp = kinetic_parameters(1000, 40.0, 1.0, 1.0, 1.0, 0.8)
    eng = EDMD(Box(1000, 40.0), ConstantRestitution(0.8), replicas=4)
    eng.initialize(1.0, "random", seed=7)
    times = np.concatenate([[0.0], np.geomspace(1.0, 4e21, 90)])
    T, P = [], []
    for s in eng.sample(times):
        T.append((s.velocity**2).sum(-1).mean(-1) / 3)
        P.append(np.linalg.norm(s.velocity.mean(axis=1), axis=-1) / np.sqrt(T[-1]))
    T, P = np.array(T).mean(1), np.array(P)
    assert T[-1] < 1e-40
    assert eng.stats.drift_removals > 0  # the round-off drift did need removing
    assert P.max() < 1e-10
    x = T ** -0.5  # Haff: T^{-1/2} = 1 + t / tau0
    late = times[1:] > 10 * kp.tau0
    # local tau0 over each pair of samples, pooled into decades (noise of single intervals)
    local = np.diff(times) / np.diff(x)
    decades = np.floor(np.log10(times[1:]))
    per_decade = np.array([np.median(local[(decades == d) & late]) for d in np.unique(decades[late])])
    fit = np.polyfit(times[1:][late], x[1:][late], 1)
    tau0_fit = 1.0 / fit[0]
    assert abs(tau0_fit / kp.tau0 - 1) < 0.05
    assert np.all(np.abs(per_decade / tau0_fit - 1) < 0.05), per_decade
