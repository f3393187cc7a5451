"""Sweeps (gg_taichi.specs.sweep, expanded by gg_taichi.specs.loading): expansion, names, errors
at the swept value, round trips."""

from __future__ import annotations

import pytest

from gg_taichi.specs import expand_sweep, parse_spec, spec_hash
from gg_taichi.specs.sweep import PathError, set_path
from spec_cases import EDMD, EXAMPLE_YAML, NAN, SBM, edit, expect_error


EPS = [0.5, 0.7, 0.8, 0.9, 0.99]


def test_sweep_expands_one_key():
    spec = parse_spec(EXAMPLE_YAML + "sweep: {restitution.value: [0.5, 0.7, 0.8, 0.9, 0.99]}\n")
    assert spec.sweep == {"restitution.value": EPS}
    assert spec.restitution.value == 0.8  # the base keeps its own value
    runs = expand_sweep(spec)
    assert [r.name for r in runs] == [f"fig2-constant-eps--restitution.value={e}" for e in EPS]
    assert [r.restitution.value for r in runs] == EPS
    for run in runs:
        assert run.sweep is None
        assert run.system == spec.system and run.sampling == spec.sampling and run.seed == spec.seed
        assert parse_spec(run.to_yaml()) == run
    assert len({spec_hash(r) for r in runs}) == len(runs)


def test_sweep_cartesian_product_last_key_fastest():
    data = edit(EDMD, "sweep", {"restitution.value": [0.5, 0.9], "seed": [1, 2, 3]})
    runs = expand_sweep(parse_spec(data))
    assert len(runs) == 6
    assert [(r.restitution.value, r.seed) for r in runs] == [
        (0.5, 1), (0.5, 2), (0.5, 3), (0.9, 1), (0.9, 2), (0.9, 3)
    ]
    assert runs[1].name == "base--restitution.value=0.5--seed=2"


def test_sweep_fills_a_key_the_base_lacks():
    data = edit(edit(EDMD, "restitution.value"), "sweep", {"restitution.value": [0.3, 0.6]})
    spec = parse_spec(data)
    assert spec.restitution.value == 0.3
    assert [r.restitution.value for r in expand_sweep(spec)] == [0.3, 0.6]
    bad = edit(edit(EDMD, "restitution.value"), "sweep", {"restitution.value": [1.3, 0.6]})
    expect_error(bad, "sweep.restitution.value[0]", "outside [0, 1]")


def test_sweep_of_blocks_nulls_and_strings():
    data = edit(
        EDMD,
        "sweep",
        {
            "restitution": [{"law": "constant", "value": 0.5}, {"law": "viscoelastic", "c1": 0.2, "c2": 0.024}],
            "restitution.tc": None,
        },
    )
    expect_error(data, "sweep.restitution.tc", "expected a list of values")
    data["sweep"]["restitution.tc"] = [1]
    expect_error(data, "sweep.restitution.tc", "overlaps sweep.restitution")
    del data["sweep"]["restitution.tc"]
    data["sweep"]["initial.placement"] = ["random", "lattice"]
    runs = expand_sweep(parse_spec(data))
    assert [r.name for r in runs] == [
        "base--restitution=#0--initial.placement=random",
        "base--restitution=#0--initial.placement=lattice",
        "base--restitution=#1--initial.placement=random",
        "base--restitution=#1--initial.placement=lattice",
    ]
    assert runs[3].restitution.law == "viscoelastic" and runs[3].initial.placement == "lattice"
    tc = expand_sweep(parse_spec(edit(EDMD, "sweep", {"restitution.tc": [None, 0.01]})))
    assert [r.restitution.tc for r in tc] == [None, 0.01]
    assert tc[0].name == "base--restitution.tc=null"


def test_sweep_errors():
    expect_error(edit(EDMD, "sweep", {"restitution.value": [0.5, 1.3]}), "sweep.restitution.value[1]",
                 "1.3 is outside [0, 1]")
    expect_error(edit(EDMD, "sweep", {"restitution.valeu": [0.5]}), "sweep.restitution.valeu",
                 "did you mean 'restitution.value'?")
    expect_error(edit(EDMD, "sweep", {"restitution.value": 0.5}), "sweep.restitution.value", "list of values")
    expect_error(edit(EDMD, "sweep", {"restitution.value": []}), "sweep.restitution.value", "empty list")
    expect_error(edit(EDMD, "sweep", {"restitution.value": [0.5, 0.5]}), "sweep.restitution.value[1]",
                 "repeats")
    expect_error(edit(EDMD, "sweep", {"name": ["a", "b"]}), "sweep.name", "cannot be swept")
    expect_error(edit(EDMD, "sweep", {"seed": [NAN]}), "sweep.seed[0]", "finite")
    expect_error(edit(EDMD, "sweep", {"seed": list(range(101)), "replicas": list(range(1, 101))}), "sweep",
                 "limit 10000")
    # a combination error names the run
    text = expect_error(edit(EDMD, "sweep", {"system.n_particles": [1000, 5000]}), "initial.placement",
                        "(in sweep run 'base--system.n_particles=5000')")
    assert "random placement" in text
    # an error inside a swept block names the sweep value
    data = edit(EDMD, "sweep", {"restitution": [{"law": "constant", "value": 0.5}, {"law": "constant", "value": 3}]})
    expect_error(data, "sweep.restitution[1]", "restitution.value: 3 is outside [0, 1]")


def test_sweep_name_collision():
    data = edit(EDMD, "sweep", {"seed": [1, "1"]})
    expect_error(data, "sweep", "same name")


def test_expand_sweep_without_sweep_is_the_spec():
    spec = parse_spec(EDMD)
    assert expand_sweep(spec) == [spec]


def test_sweep_round_trips():
    spec = parse_spec(edit(SBM, "sweep", {"sbm.D0": [1.0, 2.0], "sbm.dt_growth": [1.0, 1.05]}))
    assert parse_spec(spec.to_yaml()) == spec
    assert spec_hash(parse_spec(spec.to_yaml())) == spec_hash(spec)
    assert [r.name for r in expand_sweep(spec)][-1] == "sbm-base--sbm.D0=2.0--sbm.dt_growth=1.05"


# ---------------------------------------------------------------------------
# dotted key paths (set_path: also the studies' `set:` overrides)
# ---------------------------------------------------------------------------


def test_set_path_copies_the_blocks_it_walks_and_creates_missing_ones():
    shared = {"t_end": 1.0}
    data = {"sampling": shared, "system": None}
    set_path(data, "sampling.t_end", 2.0)
    assert data["sampling"] == {"t_end": 2.0} and shared == {"t_end": 1.0}  # a copy was changed
    set_path(data, "system.n_particles", 10)  # a null block becomes a block
    set_path(data, "engine.cell_factor", 1.5)  # a missing block is created
    set_path(data, "seed", 3)
    assert data == {"sampling": {"t_end": 2.0}, "system": {"n_particles": 10}, "engine": {"cell_factor": 1.5},
                    "seed": 3}


@pytest.mark.parametrize("data,path,prefix", [
    ({"sampling": {"t_end": 1.0}}, "sampling.t_end.x", "sampling.t_end"),
    ({"seed": 3}, "seed.a.b", "seed"),
    ({"sbm": {"edmd": [1]}}, "sbm.edmd.system.radius", "sbm.edmd"),
])
def test_set_path_names_the_prefix_that_is_not_a_block(data, path, prefix):
    with pytest.raises(PathError) as info:
        set_path(data, path, 1)
    assert info.value.path == path and info.value.prefix == prefix
    assert str(info.value) == f"{path}: '{prefix}' is not a block"


def test_sweep_through_a_broken_block_reports_the_block():
    # the sweep leaves a base block that is not a mapping alone: validation names that block
    data = edit(edit(EDMD, "system", 5), "sweep", {"system.n_particles": [10, 20]})
    expect_error(data, "system", "expected a block of keys (a mapping), got a number 5")

