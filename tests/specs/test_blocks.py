"""The blocks (gg_taichi.specs.blocks): restitution, engine, output and sampling keys, and the
cross-block physics checks of an EDMD scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gg_taichi.specs import (
    PHI_RANDOM_MAX,
    lattice_geometry,
    parse_spec,
    restitution_coefficient,
    volume_fraction,
)
from spec_cases import EDMD, NAN, VISCO, edit, expect_error


def test_viscoelastic_and_regularisation_keys():
    spec = parse_spec(edit(edit(VISCO, "restitution.tc", 1e-4), "restitution.v_star", 1e-3))
    assert spec.restitution.c1 == 0.2 and spec.restitution.c2 == 0.024
    assert spec.restitution.tc == 1e-4 and spec.restitution.v_star == 1e-3


def test_engine_block():
    spec = parse_spec(edit(EDMD, "engine", {"cell_factor": 1.5, "max_events_per_particle_per_time": 1e4}))
    assert spec.engine.cell_factor == 1.5
    assert spec.engine.max_events_per_particle_per_time == 1e4
    assert parse_spec(edit(EDMD, "engine", {})).engine.cell_factor == 1.0


def test_regularisation_keys_with_the_constant_law():
    spec = parse_spec(edit(edit(EDMD, "restitution.tc", 1e-3), "restitution.v_star", 0.05))
    assert spec.restitution.value == 0.8 and spec.restitution.tc == 1e-3 and spec.restitution.v_star == 0.05
    assert parse_spec(spec.to_yaml()) == spec
    # v_star: eps = 1 below the normal impact speed v_star, the law's eps at and above it
    eps = restitution_coefficient(spec.restitution, [0.0, 0.049, 0.05, 2.0])
    np.testing.assert_array_equal(eps, [1.0, 1.0, 0.8, 0.8])
    visco = parse_spec(edit(VISCO, "restitution.v_star", 0.05)).restitution
    assert restitution_coefficient(visco, 0.04) == 1.0
    assert restitution_coefficient(visco, 0.06) < 1.0
    for key in ("tc", "v_star"):
        for bad in (0, -1e-3, "soon", True):
            expect_error(edit(EDMD, f"restitution.{key}", bad), f"restitution.{key}")
    # both off unless given
    assert parse_spec(EDMD).restitution.tc is None and parse_spec(EDMD).restitution.v_star is None


def test_collapse_guard_key():
    assert parse_spec(EDMD).engine is None
    for bad in (0, -5.0, "many", True):
        expect_error(edit(EDMD, "engine", {"max_events_per_particle_per_time": bad}),
                     "engine.max_events_per_particle_per_time", "positive event rate")


def test_lattice_placement_reaches_high_density():
    spec = parse_spec(edit(edit(EDMD, "system.n_particles", 8000), "initial.placement", "lattice"))
    assert volume_fraction(spec) > 0.5


# ---------------------------------------------------------------------------
# cross-field physics checks
# ---------------------------------------------------------------------------


def test_volume_fraction_above_close_packing():
    data = edit(EDMD, "system.n_particles", 100000)
    text = expect_error(data, "system.box_length", "close packing", "impossible")
    assert "use box_length >=" in text
    data = edit(data, "initial.placement", "lattice")
    expect_error(data, "system.box_length", "close packing")


def test_random_placement_limit_suggests_lattice():
    # phi = 0.327 > 0.30 with random placement
    text = expect_error(edit(EDMD, "system.n_particles", 5000), "initial.placement", "placement: lattice", "0.38")
    assert "box_length >=" in text
    # just below the limit loads
    n = math.floor(PHI_RANDOM_MAX * 40.0**3 / (4.0 / 3.0 * math.pi))
    spec = parse_spec(edit(EDMD, "system.n_particles", n))
    assert volume_fraction(spec) <= PHI_RANDOM_MAX
    expect_error(edit(EDMD, "system.n_particles", n + 1), "initial.placement", "random placement")


def test_lattice_fit_uses_fcc():
    lattice = edit(EDMD, "initial.placement", "lattice")
    # N = 11000 in L = 40: 15^3 fcc cells, nearest neighbour 40/15/sqrt2 = 1.886 < 2
    text = expect_error(edit(lattice, "system.n_particles", 11000), "system.box_length", "fcc", "15^3 cells")
    assert "use box_length > 42.426" in text
    # N = 10976 = 4 * 14^3: nearest neighbour 2.0203 > 2 fits although phi = 0.718
    spec = parse_spec(edit(lattice, "system.n_particles", 10976))
    geo = lattice_geometry(spec)
    assert geo.fcc_cells == 14 and geo.fcc_sites == 10976 and geo.fits
    assert volume_fraction(spec) == pytest.approx(0.7184, abs=1e-4)
    # exactly touching (nn == 2a) is refused
    touching = edit(edit(lattice, "system.n_particles", 4), "system.box_length", 2.0 * math.sqrt(2.0))
    expect_error(touching, "system.box_length", "fcc")


def test_viscoelastic_range_checks():
    # c2 > 0: eps_min = 1 - c1^2/(4 c2) must be >= 0
    expect_error(edit(VISCO, "restitution.c1", 0.5), "restitution.c1", "eps_min", "c1 <= 2 sqrt(c2)")
    border = edit(edit(VISCO, "restitution.c1", 0.2), "restitution.c2", 0.01)  # eps_min == 0
    assert parse_spec(border).restitution.c2 == 0.01
    # c2 == 0: eps = 1 - c1 v^(1/5) >= 0 up to v_max = 6 sqrt(3 T0 / m)
    vmax = 6.0 * math.sqrt(3.0)
    c1_max = vmax ** (-0.2)
    ok = edit(edit(VISCO, "restitution.c2", 0.0), "restitution.c1", 0.999 * c1_max)
    assert parse_spec(ok).restitution.c2 == 0.0
    bad = edit(edit(VISCO, "restitution.c2", 0.0), "restitution.c1", 1.001 * c1_max)
    expect_error(bad, "restitution.c1", "speed range")
    # the speed range scales with sqrt(T0/m): a hotter gas refuses the same c1
    hot = edit(ok, "initial.temperature", 100.0)
    expect_error(hot, "restitution.c1", "speed range")
    # c1 = c2 = 0 is elastic
    assert parse_spec(edit(edit(VISCO, "restitution.c1", 0), "restitution.c2", 0))


def test_viscoelastic_check_names_overflowing_numbers():
    # c1^2 and (c1/(2 c2))^5 overflow a float: the message shows inf, nothing raises
    huge = edit(edit(VISCO, "restitution.c1", 1e200), "restitution.c2", 1e-3)
    expect_error(huge, "restitution.c1", "eps_min = 1 - c1^2/(4 c2) = -inf < 0", "(c1/(2 c2))^5 = inf",
                 "c1 <= 2 sqrt(c2) = 0.0632456")


# ---------------------------------------------------------------------------
# sampling.times
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "times,where,fragment",
    [
        ([], "sampling.times", "empty list"),
        ([0], "sampling.times[0]", "must be > 0"),
        ([-1, 2], "sampling.times[0]", "must be > 0"),
        ([1, 3, 2], "sampling.times[2]", "not larger than the previous"),
        ([1, 1], "sampling.times[1]", "not larger than the previous"),
        ([1, "x"], "sampling.times[1]", "expected a number"),
        ([1, NAN], "sampling.times[1]", "finite"),
        ([1, 2e5], "sampling.times[1]", "after t_end"),
        ("1, 2", "sampling.times", "expected a list of times"),
        (5, "sampling.times", "expected a list of times"),
    ],
)
def test_explicit_times_validation(times, where, fragment):
    expect_error(edit(edit(EDMD, "sampling.log_samples"), "sampling.times", times), where, fragment)


def test_times_exclude_t_min():
    data = edit(edit(edit(EDMD, "sampling.log_samples"), "sampling.times", [1.0]), "sampling.t_min", 0.1)
    expect_error(data, "sampling.t_min", "cannot be combined")
