"""The binary collision (gg_taichi/engine/collision.py): the restitution applied at contact
and its rules against inelastic collapse (TC model, v*)."""

import numpy as np
import pytest

from gg_taichi.engine import Box, ConstantRestitution, Regularization, ViscoelasticRestitution, pool

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out


def test_tc_model_makes_close_repeats_elastic():
    """Two spheres in a tiny box meet again sooner than tc: the repeat is elastic."""
    L = 6.5
    for tc, expect_elastic in ((1e-3, False), (100.0, True)):
        eng = pool.edmd(Box(2, L), ConstantRestitution(0.5), record_events=4,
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
        eng = pool.edmd(Box(2, 40.0), ConstantRestitution(0.5), record_events=2,
                        regularization=Regularization(v_star=1e-2))
        c = 20.0
        eng.set_state(np.array([[[c - 1.5, c, c], [c + 1.5, c, c]]]),
                      np.array([[[speed / 2, 0, 0], [-speed / 2, 0, 0]]]), 0.0)
        eng.advance(2.0 / speed)
        log = eng.event_log()[0]
        assert abs(log["v_i"][0][0] - log["v_j"][0][0]) == pytest.approx(expect * speed)


@pytest.mark.parametrize("law", [ConstantRestitution(0.6), ViscoelasticRestitution(0.158, 0.015)],
                         ids=["constant", "viscoelastic"])
def test_head_on_collision_scales_the_normal_speed_by_eps_and_keeps_momentum(law):
    """A head-on pair at impact speed u leaves at eps(u) u; the total momentum stays 0 and the
    tangential velocities are untouched."""
    u = 3.0
    eng = pool.edmd(Box(2, 40.0), law, record_events=1)
    c = 20.0
    eng.set_state(np.array([[[c - 1.5, c, c], [c + 1.5, c, c]]]),
                  np.array([[[u / 2, 0.25, 0], [-u / 2, 0.25, 0]]]), 0.0)
    eng.advance(1.0)
    log = eng.event_log()[0]
    assert len(log["t"]) == 1 and log["t"][0] == pytest.approx(1.0 / u, rel=1e-12)
    vi, vj = log["v_i"][0], log["v_j"][0]
    assert vj[0] - vi[0] == pytest.approx(float(law(np.array([u]))[0]) * u, rel=1e-12)
    np.testing.assert_allclose(vi + vj, [0.0, 0.5, 0.0], atol=1e-15)
