"""Derived quantities (gg_taichi.specs.derived): volume fraction, lattice, collision time,
speed range, eps(v_n)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gg_taichi.specs import (
    Restitution,
    collision_time,
    lattice_geometry,
    parse_spec,
    restitution_coefficient,
    speed_range,
    volume_fraction,
)
from spec_cases import EDMD, SBM, SBM_FROM_EDMD, edit


def test_volume_fraction_and_lattice_geometry():
    spec = parse_spec(EDMD)
    assert volume_fraction(spec) == pytest.approx(1000 * 4 / 3 * math.pi / 40.0**3)
    assert volume_fraction(spec.system) == volume_fraction(spec)
    geo = lattice_geometry(spec)
    assert (geo.fcc_cells, geo.fcc_sites, geo.sc_per_side) == (7, 1372, 10)
    assert geo.fcc_nn_distance == pytest.approx(40.0 / 7 / math.sqrt(2))
    assert geo.sc_spacing == pytest.approx(4.0)
    for n, cells in [(1, 1), (4, 1), (5, 2), (32, 2), (33, 3), (4 * 27, 3), (4 * 27 + 1, 4)]:
        g = lattice_geometry(parse_spec(edit(edit(EDMD, "system.n_particles", n), "initial.placement", "lattice")))
        assert g.fcc_cells == cells and g.fcc_sites >= n
    assert volume_fraction(parse_spec(SBM_FROM_EDMD)) == pytest.approx(500 * 4 / 3 * math.pi / 30.0**3)
    with pytest.raises(ValueError):
        volume_fraction(parse_spec(SBM))


def test_collision_time_is_enskog():
    spec = parse_spec(EDMD)
    phi = volume_fraction(spec)
    chi = (1 - phi / 2) / (1 - phi) ** 3
    n = 1000 / 40.0**3
    omega = 4 * math.sqrt(math.pi) * n * 2.0**2 * chi * 1.0
    assert collision_time(spec) == pytest.approx(1 / omega)
    # dilute limit: mean free path / mean speed
    dilute = parse_spec(edit(EDMD, "system.box_length", 4000.0))
    lam = 1 / (math.sqrt(2) * math.pi * 4.0 * 1000 / 4000.0**3)
    vbar = math.sqrt(8 / math.pi)
    assert collision_time(dilute) == pytest.approx(lam / vbar, rel=1e-6)


def test_speed_range_and_restitution_coefficient():
    spec = parse_spec(edit(EDMD, "initial.temperature", 4.0))
    assert speed_range(spec) == pytest.approx(6 * math.sqrt(12.0))
    const = Restitution(law="constant", value=0.8)
    assert restitution_coefficient(const, [0.0, 1.0, 100.0]).tolist() == [0.8, 0.8, 0.8]
    visco = Restitution(law="viscoelastic", c1=0.2, c2=0.024)
    v = np.array([0.0, 1.0, 1e10])
    eps = restitution_coefficient(visco, v)
    assert eps[0] == 1.0
    assert eps[1] == pytest.approx(1 - 0.2 + 0.024)
    assert eps[2] == pytest.approx(1 - 0.2**2 / (4 * 0.024))  # clamped at the minimum
    reg = Restitution(law="constant", value=0.5, v_star=0.1)
    assert restitution_coefficient(reg, [0.05, 0.2]).tolist() == [1.0, 0.5]
