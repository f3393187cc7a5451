"""Collision laws: bounds, monotonicity, the series' minimum, kernel = NumPy = theory."""

import numpy as np
import pytest

from gg_taichi.backend import ti
from gg_taichi.engine import ConstantRestitution, Regularization, ViscoelasticRestitution, restitution_law
from gg_taichi.engine import restitution as rest
from gg_taichi.engine.collision import CollisionRules, impact_restitution
from gg_taichi.engine.restitution import VISCOELASTIC, law_parameters, restitution
from gg_taichi.theory import restitution as theory


def test_constant_law_bounds():
    assert ConstantRestitution(0.8)(np.array([0.1, 10.0])).tolist() == [0.8, 0.8]
    for bad in (-0.1, 1.01):
        with pytest.raises(ValueError):
            ConstantRestitution(bad)


def test_viscoelastic_minimum_at_brilliantov_poeschel_ratio():
    c1 = 0.3
    law = ViscoelasticRestitution(c1, 0.6 * c1**2)
    assert law.eps_min == pytest.approx(7 / 12)
    assert c1 * law.v_star ** 0.2 == pytest.approx(1 / 1.2)  # c1 v*^{1/5} = 0.833
    v = np.geomspace(1e-8, 1e8, 2001)
    eps = law(v)
    assert np.all((eps >= 0) & (eps <= 1))
    assert np.all(np.diff(eps) <= 1e-15), "non-increasing in v"
    assert eps[-1] == pytest.approx(7 / 12)  # held at the minimum past v*
    assert law(np.array([0.0]))[0] == 1.0


def test_viscoelastic_without_c2_is_clipped_at_zero():
    law = ViscoelasticRestitution(0.5, 0.0)
    assert law(np.array([1e6]))[0] == 0.0


def test_kernel_matches_numpy():
    law = ViscoelasticRestitution(0.2, 0.024)
    p = ti.field(ti.f64, shape=4)
    p.from_numpy(law.params())
    v = np.geomspace(1e-6, 1e9, 64)
    vin = ti.field(ti.f64, shape=64)
    vin.from_numpy(v)
    out = ti.field(ti.f64, shape=64)

    @ti.kernel
    def k():
        for i in range(64):
            out[i] = restitution(VISCOELASTIC, p, vin[i])

    k()
    np.testing.assert_allclose(out.to_numpy(), law(v), rtol=1e-13)


def test_law_from_spec_names():
    assert restitution_law("constant", value=0.5) == ConstantRestitution(0.5)
    assert restitution_law("viscoelastic", c1=0.1, c2=0.006) == ViscoelasticRestitution(0.1, 0.006)
    with pytest.raises(ValueError, match="unknown law"):
        restitution_law("plastic")


def test_fifth_root_to_the_last_bits_without_a_64_bit_pow():
    """v^(1/5) by an f32 pow and Newton steps (no 64-bit transcendental: SPIR-V has none),
    from 1e-300 to 1e300 and 0 at 0: x^5 = v to 5 x 1.2 ulp (checked in long double; NumPy's
    v**0.2 is no reference: 0.2 is not 1/5 in binary, 8e-15 off at 1e-300)."""
    from gg_taichi.engine.restitution import fifth_root

    v = np.concatenate([[0.0], np.geomspace(1e-300, 1e300, 997), np.geomspace(0.5, 2.0, 50)])
    vin = ti.field(ti.f64, shape=v.size)
    out = ti.field(ti.f64, shape=v.size)
    vin.from_numpy(v)

    @ti.kernel
    def k():
        for i in range(v.size):
            out[i] = fifth_root(vin[i])

    k()
    got = out.to_numpy()
    assert got[0] == 0.0
    x = got[1:].astype(np.longdouble)
    rel = np.abs(x**5 / v[1:].astype(np.longdouble) - 1)
    assert float(rel.max()) < 5 * 1.2 * 2.0**-52, float(rel.max())


def test_parameter_slots_hold_what_their_names_say():
    law = ViscoelasticRestitution(0.158, 0.015)
    p = law_parameters(law, Regularization(tc=1e-5, v_star=2e-3))
    assert p.shape == (rest.N_PARAMS,)
    assert p[rest.P_C1] == 0.158 and p[rest.P_C2] == 0.015
    assert p[rest.P_X_STAR] == theory.viscoelastic_x_star(0.158, 0.015)
    assert p[rest.P_EPS_MIN] == theory.viscoelastic_eps_min(0.158, 0.015) == law.eps_min
    assert p[rest.P_V_STAR] == 2e-3 and p[rest.P_TC] == 1e-5
    assert law.v_star == theory.viscoelastic_v_star(0.158, 0.015)
    q = law_parameters(ConstantRestitution(0.8), Regularization())
    assert q[rest.P_VALUE] == 0.8 and q[rest.P_V_STAR] == 0.0 and q[rest.P_TC] == 0.0
    # no series minimum without c2: no cap on v^(1/5) (a finite stand-in in the field)
    assert law_parameters(ViscoelasticRestitution(0.5, 0.0), Regularization())[rest.P_X_STAR] == rest.X_STAR_NONE


class _LawState:
    """The part of the engine's state the collision's eps reads: ``law_p`` (and t_last)."""

    def __init__(self, params):
        self.law_p = ti.field(ti.f64, shape=rest.N_PARAMS)
        self.law_p.from_numpy(params)
        self.t_last = ti.field(ti.f64, shape=(1, 1))


@pytest.mark.parametrize("name, law, kw", [
    ("constant", ConstantRestitution(0.8), dict(value=0.8)),
    ("viscoelastic", ViscoelasticRestitution(0.158, 0.015), dict(c1=0.158, c2=0.015)),
    ("viscoelastic", ViscoelasticRestitution(0.3, 0.0), dict(c1=0.3, c2=0.0)),
], ids=["constant", "viscoelastic", "viscoelastic-c2=0"])
@pytest.mark.parametrize("v_star", [None, 0.05, 1e3])
def test_collision_eps_equals_the_theory_on_a_grid_of_speeds(name, law, kw, v_star):
    """The kernel's eps of an impact (the law, then the v* rule: ``collision.impact_restitution``,
    what ``collide`` applies) equals ``theory.restitution.restitution_coefficient``."""
    reg = Regularization(v_star=v_star)
    st = _LawState(law_parameters(law, reg))
    rules = CollisionRules(kind=law.kind, v_star=v_star is not None)
    v = np.concatenate([np.geomspace(1e-8, 1e8, 400), [0.049999, 0.05, 0.050001, 999.99, 1e3, 1000.01]])
    vin = ti.field(ti.f64, shape=v.size)
    vin.from_numpy(v)
    out = ti.field(ti.f64, shape=v.size)

    @ti.kernel
    def k():
        for i in range(v.size):
            out[i] = impact_restitution(st, rules, 0, 0, 0, 0.0, vin[i])

    k()
    want = theory.restitution_coefficient(v, name, v_star=v_star, **kw)
    np.testing.assert_allclose(out.to_numpy(), want, rtol=1e-13, atol=0)
    np.testing.assert_allclose(law(v), theory.restitution_coefficient(v, name, **kw), rtol=0, atol=0)
    if v_star is not None:
        assert np.all(out.to_numpy()[v < v_star] == 1.0) and np.any(want[v >= v_star] < 1.0)
