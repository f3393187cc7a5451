"""SpecError and the one-line messages (gg_taichi.specs.errors): attributes, unknown keys and
their suggestions, non-text keys."""

from __future__ import annotations

import copy

import pytest

from gg_taichi.specs import SpecError, parse_spec
from spec_cases import BASES, EDMD, SBM_FROM_EDMD, assert_clean, edit, expect_error


def test_spec_error_is_value_error_with_attributes():
    with pytest.raises(ValueError) as info:
        parse_spec(edit(EDMD, "restitution.value", 1.3))
    err = info.value
    assert isinstance(err, SpecError)
    assert err.path == "restitution.value" and err.source == "<string>"
    assert str(err) == (
        "restitution.value: 1.3 is outside [0, 1]; use a value between 0 (perfectly inelastic)"
        " and 1 (elastic)"
    )


# ---------------------------------------------------------------------------
# unknown keys
# ---------------------------------------------------------------------------

UNKNOWN = [
    ("edmd", "system.n_particle", "system.n_particle: unknown key; did you mean 'n_particles'?"),
    ("edmd", "sampleing", "sampleing: unknown key; did you mean 'sampling'?"),
    ("edmd", "restitution.vale", "restitution.vale: unknown key; did you mean 'value'?"),
    ("edmd", "initial.temprature", "initial.temprature: unknown key; did you mean 'temperature'?"),
    ("edmd", "sampling.log_sample", "sampling.log_sample: unknown key; did you mean 'log_samples'?"),
    ("edmd", "sampling.uniform_tmax", "sampling.uniform_tmax: unknown key; did you mean 'uniform_t_max'?"),
    ("edmd", "backend.archh", "backend.archh: unknown key; did you mean 'arch'?"),
    ("edmd", "output.trajectory", "output.trajectory: unknown key; did you mean 'trajectories'?"),
    ("edmd", "engine.cell_factr", "engine.cell_factr: unknown key; did you mean 'cell_factor'?"),
    ("edmd", "replica", "replica: unknown key; did you mean 'replicas'?"),
    ("sbm", "sbm.tau_v00", "sbm.tau_v00: unknown key; did you mean 'tau_v0'?"),
    ("sbm", "sbm.dtgrowth", "sbm.dtgrowth: unknown key; did you mean 'dt_growth'?"),
    ("from_edmd", "sbm.edmd.system.radiu", "sbm.edmd.system.radiu: unknown key; did you mean 'radius'?"),
    ("from_edmd", "sbm.edmd.initals", "sbm.edmd.initals: unknown key; did you mean 'initial'?"),
]


@pytest.mark.parametrize("base,path,expected", UNKNOWN, ids=[p for _, p, _ in UNKNOWN])
def test_unknown_key_suggests_closest(base, path, expected):
    with pytest.raises(SpecError) as info:
        parse_spec(edit(BASES[base], path, 1))
    assert assert_clean(info.value) == expected


def test_typo_reported_before_the_missing_key_it_causes():
    data = edit(edit(EDMD, "system.n_particles"), "system.n_particle", 1000)
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    assert str(info.value) == "system.n_particle: unknown key; did you mean 'n_particles'?"
    assert any("system.n_particles: required" in p for p in info.value.problems)


def test_key_in_the_wrong_block():
    text = expect_error(edit(EDMD, "system.temperature", 2.0), "system.temperature", "'initial.temperature'")
    assert "unknown key" in text
    text = expect_error(edit(EDMD, "n_particles", 10), "n_particles", "'system.n_particles'")
    text = expect_error(edit(SBM_FROM_EDMD, "sbm.edmd.system.placement", "x"), "sbm.edmd.system.placement",
                        "'sbm.edmd.initial.placement'")


def test_unknown_key_without_close_match_lists_valid_keys():
    text = expect_error(edit(EDMD, "system.zzzzzz", 1), "system.zzzzzz", "valid keys here")
    assert "n_particles, box_length, radius, mass" in text


def test_non_text_keys():
    data = copy.deepcopy(EDMD)
    data[5] = 1
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    assert_clean(info.value)
