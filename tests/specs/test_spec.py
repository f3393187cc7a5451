"""The top-level Spec (gg_taichi.specs.spec): valid specs and defaults, blocks by model,
the f32 guard, the spec hash and round trips."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap

import pytest

from gg_taichi.specs import DEFAULT_LOG_SAMPLES, log_times, parse_spec, spec_hash, uniform_times
from spec_cases import BASES, EDMD, EXAMPLE_YAML, SBM, SBM_FROM_EDMD, SBM_YAML, edit, expect_error


# ---------------------------------------------------------------------------
# valid specs
# ---------------------------------------------------------------------------


def test_example_yaml_loads_with_the_right_values():
    spec = parse_spec(EXAMPLE_YAML)
    assert spec.name == "fig2-constant-eps"
    assert spec.model == "edmd"
    assert spec.system.n_particles == 1000 and isinstance(spec.system.n_particles, int)
    assert spec.system.box_length == 40.0
    assert spec.restitution.law == "constant" and spec.restitution.value == 0.8
    assert spec.sampling.t_end == 1.0e5 and isinstance(spec.sampling.t_end, float)  # YAML 1.2 float
    assert spec.sampling.uniform_t_max == 1.0e4
    assert spec.output.trajectories == "uniform"  # the boolean of earlier specs: true = uniform
    assert spec.replicas == 4 and spec.seed == 2015
    assert spec.backend.arch == "auto" and spec.backend.precision == "f64"
    assert spec.engine is None and spec.sweep is None and spec.sbm is None
    assert spec.restitution.tc is None and spec.restitution.v_star is None


def test_example_mapping_equals_example_yaml():
    spec = parse_spec(EXAMPLE_YAML)
    assert parse_spec(edit(EDMD, "name", "fig2-constant-eps")) == spec


def test_defaults_are_filled_in():
    minimal = {
        "name": "m",
        "system": {"n_particles": 10, "box_length": 20},
        "restitution": {"law": "constant", "value": 1},
        "sampling": {"t_end": 10},
        "seed": 0,
    }
    spec = parse_spec(minimal)
    assert spec.model == "edmd"
    assert spec.system.radius == 1.0 and spec.system.mass == 1.0
    assert spec.initial.temperature == 1.0 and spec.initial.placement == "random"
    assert spec.sampling.log_samples is None and spec.sampling.t_min is None
    assert len(log_times(spec)) == DEFAULT_LOG_SAMPLES + 1
    assert uniform_times(spec) is None
    assert spec.output.trajectories == "none"
    assert spec.replicas == 1
    assert spec.backend.arch == "auto" and spec.backend.precision == "f64"
    assert spec.engine is None


def test_null_blocks_mean_defaults():
    spec = parse_spec(edit(edit(edit(EDMD, "output", None), "backend", None), "initial", None))
    assert spec.output.trajectories == "none"
    assert spec.backend.arch == "auto"
    assert spec.initial.placement == "random"


def test_output_invariants():
    assert parse_spec(EDMD).output.invariants is False
    spec = parse_spec(edit(EDMD, "output.invariants", True))
    assert spec.output.invariants is True and spec.output.trajectories == "uniform"
    assert parse_spec(spec.to_yaml()) == spec
    assert spec_hash(spec) != spec_hash(parse_spec(EDMD))
    assert parse_spec(edit(SBM, "output", {"invariants": False})).output.invariants is False
    expect_error(edit(SBM, "output", {"invariants": True}), "output.invariants", "model: edmd only")
    for bad in ("yes", 1, 0, None, [True]):
        expect_error(edit(EDMD, "output.invariants", bad), "output.invariants", "expected true or false")
    expect_error(edit(EDMD, "output.invariant", True), "output.invariant", "did you mean 'invariants'?")


def _haff_ratio(data):
    """T(t_end)/T0 = (1 + t_end/tau0)^-2 from the theory module, independently of gg_taichi.specs."""
    from gg_taichi.theory import kinetic

    s, t0 = data["system"], data.get("initial", {}).get("temperature", 1.0)
    tau_c = kinetic.collision_time(s["n_particles"], s["box_length"], s.get("radius", 1.0),
                                   s.get("mass", 1.0), t0)
    tau0 = kinetic.haff_time(tau_c, data["restitution"]["value"])
    return (1.0 + data["sampling"]["t_end"] / tau0) ** -2.0, tau0


def test_f32_guard_on_deep_haff_cooling():
    from gg_taichi import specs as specs_mod
    from gg_taichi.specs import spec as spec_module  # where the f32 check reads its threshold

    f32 = edit(edit(EDMD, "backend.precision", "f32"), "backend.arch", "cpu")
    f32["sampling"] = {"t_end": 1.0e5, "log_samples": 50}
    ratio, tau0 = _haff_ratio(f32)
    assert specs_mod.haff_temperature_ratio(parse_spec(f32)) == pytest.approx(ratio, rel=1e-12)
    # the limit: (1 + t_end/tau0)^-2 = 1e-30, i.e. t_end = tau0 (1e15 - 1)
    t_max = tau0 * (specs_mod.F32_MIN_TEMPERATURE_RATIO ** -0.5 - 1.0)
    assert parse_spec(edit(f32, "sampling.t_end", 0.99 * t_max)).backend.precision == "f32"
    deep = edit(f32, "sampling.t_end", 1.01 * t_max)
    text = expect_error(deep, "backend.precision", "f32 cannot hold this run", "use precision: f64",
                        f"t_end <= {t_max:.6g}")
    assert _haff_ratio(deep)[0] < 1e-30 and "1e-30" in text
    # f64, elastic and viscoelastic runs are not guarded; an SBM spec has no predictor
    assert parse_spec(edit(deep, "backend.precision", "f64"))
    assert parse_spec(edit(deep, "restitution.value", 1.0))
    visco = edit(deep, "restitution", {"law": "viscoelastic", "c1": 0.2, "c2": 0.024})
    assert specs_mod.haff_temperature_ratio(parse_spec(visco)) is None
    assert parse_spec(edit(edit(SBM, "backend", {"precision": "f32"}), "sampling.t_end", 1e30))
    # eps = 0 cools fastest; a sweep points at the offending value
    expect_error(edit(deep, "restitution.value", 0.0), "backend.precision")
    swept = edit(edit(deep, "backend.precision", "f64"), "sweep", {"backend.precision": ["f64", "f32"]})
    expect_error(swept, "sweep.backend.precision[1]", "f32 cannot hold this run")
    # the threshold is one named constant
    try:
        spec_module.F32_MIN_TEMPERATURE_RATIO = 1e-50
        assert parse_spec(deep).backend.precision == "f32"
    finally:
        spec_module.F32_MIN_TEMPERATURE_RATIO = 1e-30


def test_sbm_specs_load():
    spec = parse_spec(SBM_YAML)
    assert spec.model == "sbm" and spec.system is None and spec.initial is None
    assert spec.sbm.law == "ultraslow" and spec.sbm.D0 == 2.0 and spec.sbm.dt_growth == 1.0
    power = parse_spec(edit(edit(SBM, "sbm.law", "power"), "sbm.alpha", 0.5))
    assert power.sbm.alpha == 0.5
    grow = parse_spec(edit(edit(SBM, "sbm.dt_growth", 1.01), "sbm.integrator", "euler"))
    assert grow.sbm.dt_growth == 1.01 and grow.sbm.integrator == "euler"
    scene = parse_spec(SBM_FROM_EDMD)
    assert scene.sbm.edmd.system.n_particles == 500
    assert scene.sbm.edmd.initial.temperature == 1.0  # initial defaults inside sbm.edmd
    assert scene.sbm.D0 is None


def test_missing_required_keys():
    expect_error(edit(EDMD, "name"), "name", "required key is missing")
    expect_error(edit(EDMD, "seed"), "seed", "required key is missing", "seed: 2015")
    expect_error(edit(EDMD, "sampling"), "sampling", "required block is missing")
    expect_error(edit(EDMD, "sampling.t_end"), "sampling.t_end", "required key is missing")
    expect_error(edit(EDMD, "system"), "system", "required with model: edmd")
    expect_error(edit(EDMD, "restitution"), "restitution", "required with model: edmd")
    expect_error(edit(EDMD, "system.n_particles"), "system.n_particles", "required key is missing")
    expect_error(edit(EDMD, "system.box_length"), "system.box_length", "required key is missing")
    expect_error(edit(EDMD, "restitution.law"), "restitution.law", "required key is missing")
    expect_error(edit(SBM, "sbm"), "sbm", "required with model: sbm")
    # dt is an optional cap for the exact integrator, required for midpoint and euler
    assert parse_spec(edit(SBM, "sbm.dt")).sbm.dt is None
    for integ in ("midpoint", "euler"):
        expect_error(edit(edit(SBM, "sbm.dt"), "sbm.integrator", integ), "sbm.dt",
                     f"required with integrator: {integ}")
    expect_error(edit(edit(SBM, "sbm.dt"), "sbm.dt_growth", 1.01), "sbm.dt_growth", "dt, which is not set")
    expect_error(edit(SBM, "sbm.n_particles"), "sbm.n_particles", "required key is missing")


def test_sbm_forbids_scene_blocks_even_if_broken():
    text = expect_error(edit(SBM, "system", {"radius": -5}), "system", "not used with model: sbm")
    assert "sbm.edmd" in text


# ---------------------------------------------------------------------------
# hashing and round trips
# ---------------------------------------------------------------------------


def test_hash_is_stable_for_the_same_spec():
    a = parse_spec(EXAMPLE_YAML)
    b = parse_spec(EXAMPLE_YAML)
    assert spec_hash(a) == spec_hash(b)
    assert re.fullmatch(r"[0-9a-f]{64}", spec_hash(a))
    # order of keys, comments, 1 vs 1.0, defaults written out: the same validated spec
    shuffled = dict(reversed(list(edit(EDMD, "name", "fig2-constant-eps").items())))
    shuffled["system"] = {"mass": 1, "radius": 1, "box_length": 40, "n_particles": 1000}
    assert spec_hash(parse_spec(shuffled)) == spec_hash(a)
    assert spec_hash(parse_spec(a.to_yaml())) == spec_hash(a)


def test_hash_is_the_same_in_another_process():
    code = textwrap.dedent(
        f"""
        from gg_taichi.specs import parse_spec, spec_hash
        print(spec_hash(parse_spec({EXAMPLE_YAML!r})))
        """
    )
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True,
                         timeout=300)
    assert out.stdout.strip() == spec_hash(parse_spec(EXAMPLE_YAML))


CHANGES = [
    ("name", "other"),
    ("description", "a note"),
    ("system.n_particles", 999),
    ("system.box_length", 40.5),
    ("system.radius", 0.99),
    ("system.mass", 2.0),
    ("restitution.value", 0.81),
    ("restitution.tc", 1e-5),
    ("restitution.v_star", 1e-3),
    ("restitution", {"law": "viscoelastic", "c1": 0.2, "c2": 0.024}),
    ("initial.temperature", 1.5),
    ("initial.placement", "lattice"),
    ("sampling.t_end", 2.0e5),
    ("sampling.log_samples", 151),
    ("sampling.t_min", 1e-3),
    ("sampling.uniform_dt", 2.0),
    ("sampling.uniform_t_max", 2.0e4),
    ("output.trajectories", False),
    ("replicas", 5),
    ("seed", 2016),
    ("backend.arch", "cuda"),
    ("backend.precision", "f32"),
    ("engine", {}),
    ("engine", {"cell_factor": 2.0}),
    ("engine", {"max_events_per_particle_per_time": 100.0}),
    ("sweep", {"restitution.value": [0.5]}),
    ("sweep", {"restitution.value": [0.5, 0.6]}),
]


def test_any_change_changes_the_hash():
    base = spec_hash(parse_spec(EDMD))
    seen = {base}
    for path, value in CHANGES:
        h = spec_hash(parse_spec(edit(EDMD, path, value)))
        assert h not in seen, (path, value)
        seen.add(h)
    sbm = {spec_hash(parse_spec(SBM)), spec_hash(parse_spec(edit(SBM, "sbm.dt_growth", 1.1))),
           spec_hash(parse_spec(edit(SBM, "sbm.integrator", "euler")))}
    assert len(sbm) == 3


@pytest.mark.parametrize("base", list(BASES))
def test_round_trip_examples(base):
    spec = parse_spec(BASES[base])
    text = spec.to_yaml()
    again = parse_spec(text)
    assert again == spec
    assert spec_hash(again) == spec_hash(spec)
    assert again.to_yaml() == text
    assert "null" not in text  # unset optional keys are left out


def test_specs_are_frozen():
    spec = parse_spec(EDMD)
    with pytest.raises(Exception):
        spec.seed = 3  # type: ignore[misc]
