"""Tests of the experiment spec layer (gg_taichi.specs): no Taichi, no simulation."""

from __future__ import annotations

import copy
import math
import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gg_taichi.specs import (
    DEFAULT_LOG_SAMPLES,
    PHI_CLOSE_PACKING,
    PHI_RANDOM_MAX,
    Restitution,
    Spec,
    SpecError,
    collision_time,
    expand_sweep,
    lattice_geometry,
    load_spec,
    log_times,
    parse_spec,
    restitution_coefficient,
    spec_hash,
    speed_range,
    t_min,
    uniform_times,
    volume_fraction,
)

# ---------------------------------------------------------------------------
# fixtures and helpers
# ---------------------------------------------------------------------------

EXAMPLE_YAML = """\
name: fig2-constant-eps
model: edmd                # edmd | sbm
system:
  n_particles: 1000
  box_length: 40.0
  radius: 1.0
  mass: 1.0
restitution:
  law: constant            # constant | viscoelastic
  value: 0.8               # constant law
initial:
  temperature: 1.0         # T0 = m<v^2>/3
  placement: random        # random | lattice
sampling:
  t_end: 1.0e5
  log_samples: 150         # log-spaced output times (plus t = 0) for T, MSD, VACF
  uniform_dt: 1.0          # uniform grid for the time-averaged MSD; omit to skip it
  uniform_t_max: 1.0e4
output:
  trajectories: true       # keep positions/velocities in the dataset
replicas: 4
seed: 2015
backend:
  arch: auto               # auto | cpu | cuda | vulkan | metal
  precision: f64           # f64 | f32
"""

SBM_YAML = """\
name: sbm-ultraslow
model: sbm
sbm: {n_particles: 100000, law: ultraslow, D0: 2.0, tau0: 25.0, tau_v0: 2.0, integrator: exact, dt: 0.05}
sampling:
  t_end: 1.0e4
  log_samples: 100
seed: 7
"""

EDMD = {
    "name": "base",
    "model": "edmd",
    "system": {"n_particles": 1000, "box_length": 40.0, "radius": 1.0, "mass": 1.0},
    "restitution": {"law": "constant", "value": 0.8},
    "initial": {"temperature": 1.0, "placement": "random"},
    "sampling": {"t_end": 1.0e5, "log_samples": 150, "uniform_dt": 1.0, "uniform_t_max": 1.0e4},
    "output": {"trajectories": True},
    "replicas": 4,
    "seed": 2015,
    "backend": {"arch": "auto", "precision": "f64"},
}

VISCO = copy.deepcopy(EDMD)
VISCO["restitution"] = {"law": "viscoelastic", "c1": 0.2, "c2": 0.024}

SBM = {
    "name": "sbm-base",
    "model": "sbm",
    "sbm": {
        "n_particles": 100000,
        "law": "ultraslow",
        "D0": 2.0,
        "tau0": 25.0,
        "tau_v0": 2.0,
        "integrator": "exact",
        "dt": 0.05,
    },
    "sampling": {"t_end": 1.0e4, "log_samples": 100},
    "seed": 7,
}

SCENE = {
    "system": {"n_particles": 500, "box_length": 30.0},
    "restitution": {"law": "constant", "value": 0.9},
}
SBM_FROM_EDMD = copy.deepcopy(SBM)
SBM_FROM_EDMD["sbm"] = {
    "n_particles": 1000,
    "law": "from_edmd",
    "dt": 0.05,
    "edmd": copy.deepcopy(SCENE),
}

BASES = {"edmd": EDMD, "visco": VISCO, "sbm": SBM, "from_edmd": SBM_FROM_EDMD}

_DELETE = object()


def edit(base: dict, path: str, value=_DELETE) -> dict:
    """A deep copy of base with the dotted path set to value (or deleted)."""
    d = copy.deepcopy(base)
    *parents, last = path.split(".")
    cur = d
    for p in parents:
        if not isinstance(cur.get(p), dict):
            cur[p] = {}
        cur = cur[p]
    if value is _DELETE:
        cur.pop(last, None)
    else:
        cur[last] = value
    return d


def assert_clean(err: SpecError) -> str:
    text = str(err)
    assert isinstance(err, ValueError)
    assert "\n" not in text
    assert text.strip() == text and text
    low = text.lower()
    assert "pydantic" not in low
    assert "validation error" not in low
    assert "input_value" not in low
    assert err.problems and err.problems[0] == text
    return text


def expect_error(data, path: str, *fragments: str) -> str:
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    text = assert_clean(info.value)
    assert text.startswith(f"{path}: "), text
    for frag in fragments:
        assert frag in text, text
    return text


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
    assert spec.output.trajectories is True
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
    assert spec.output.trajectories is False
    assert spec.replicas == 1
    assert spec.backend.arch == "auto" and spec.backend.precision == "f64"
    assert spec.engine is None


def test_null_blocks_mean_defaults():
    spec = parse_spec(edit(edit(edit(EDMD, "output", None), "backend", None), "initial", None))
    assert spec.output.trajectories is False
    assert spec.backend.arch == "auto"
    assert spec.initial.placement == "random"


def test_yaml_12_floats_and_numeric_strings():
    text = EXAMPLE_YAML.replace("t_end: 1.0e5", "t_end: 1e5").replace("radius: 1.0", "radius: '1.0'")
    spec = parse_spec(text)
    assert spec.sampling.t_end == 1e5 and spec.system.radius == 1.0
    # integral floats are accepted for integers, e.g. n_particles: 1.0e5
    spec = parse_spec(edit(edit(EDMD, "system.n_particles", 1.0e3), "system.box_length", 400.0))
    assert spec.system.n_particles == 1000 and isinstance(spec.system.n_particles, int)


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


def test_output_invariants():
    assert parse_spec(EDMD).output.invariants is False
    spec = parse_spec(edit(EDMD, "output.invariants", True))
    assert spec.output.invariants is True and spec.output.trajectories is True
    assert parse_spec(spec.to_yaml()) == spec
    assert spec_hash(spec) != spec_hash(parse_spec(EDMD))
    assert parse_spec(edit(SBM, "output", {"invariants": False})).output.invariants is False
    expect_error(edit(SBM, "output", {"invariants": True}), "output.invariants", "model: edmd only")
    for bad in ("yes", 1, 0, None, [True]):
        expect_error(edit(EDMD, "output.invariants", bad), "output.invariants", "expected true or false")
    expect_error(edit(EDMD, "output.invariant", True), "output.invariant", "did you mean 'invariants'?")


def _haff_ratio(data):
    """T(t_end)/T0 = (1 + t_end/tau0)^-2 from the theory module, independently of specs.py."""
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


def test_lattice_placement_reaches_high_density():
    spec = parse_spec(edit(edit(EDMD, "system.n_particles", 8000), "initial.placement", "lattice"))
    assert volume_fraction(spec) > 0.5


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
# bad values, key by key
# ---------------------------------------------------------------------------

NAN, INF = float("nan"), float("inf")

# (base, key path, bad value, path named in the error, fragment of the message)
BAD_VALUES = [
    ("edmd", "name", 12, "name", "quote it"),
    ("edmd", "name", "", "name", "empty"),
    ("edmd", "name", "a b", "name", "not a usable run name"),
    ("edmd", "name", "-x", "name", "starting with a letter or digit"),
    ("edmd", "name", "x" * 201, "name", "limit 200"),
    ("edmd", "name", None, "name", "expected text"),
    ("edmd", "description", 5, "description", "expected text"),
    ("edmd", "model", "md", "model", "edmd | sbm"),
    ("edmd", "model", None, "model", "edmd | sbm"),
    ("edmd", "model", 3, "model", "edmd | sbm"),
    ("edmd", "system", 5, "system", "expected a block of keys"),
    ("edmd", "system", [1, 2], "system", "expected a block of keys"),
    ("edmd", "system.n_particles", 0, "system.n_particles", "outside [1, 100000000]"),
    ("edmd", "system.n_particles", -5, "system.n_particles", "outside"),
    ("edmd", "system.n_particles", 2.5, "system.n_particles", "whole number"),
    ("edmd", "system.n_particles", "many", "system.n_particles", "whole number"),
    ("edmd", "system.n_particles", True, "system.n_particles", "whole number"),
    ("edmd", "system.n_particles", None, "system.n_particles", "whole number"),
    ("edmd", "system.n_particles", 10**9, "system.n_particles", "outside"),
    ("edmd", "system.box_length", 0, "system.box_length", "must be > 0"),
    ("edmd", "system.box_length", -1.0, "system.box_length", "must be > 0"),
    ("edmd", "system.box_length", "x", "system.box_length", "expected a number"),
    ("edmd", "system.box_length", True, "system.box_length", "expected a number"),
    ("edmd", "system.box_length", NAN, "system.box_length", "finite"),
    ("edmd", "system.box_length", INF, "system.box_length", "finite"),
    ("edmd", "system.box_length", 2.0, "system.box_length", "not larger than a sphere"),
    ("edmd", "system.box_length", 1.5, "system.box_length", "use box_length > 2"),
    ("edmd", "system.radius", 0, "system.radius", "must be > 0"),
    ("edmd", "system.radius", -1, "system.radius", "must be > 0"),
    ("edmd", "system.radius", "x", "system.radius", "expected a number"),
    ("edmd", "system.radius", False, "system.radius", "expected a number"),
    ("edmd", "system.radius", NAN, "system.radius", "finite"),
    ("edmd", "system.mass", 0, "system.mass", "must be > 0"),
    ("edmd", "system.mass", -2.0, "system.mass", "must be > 0"),
    ("edmd", "system.mass", "x", "system.mass", "expected a number"),
    ("edmd", "system.mass", [1], "system.mass", "expected a number"),
    ("edmd", "restitution.law", "elastic", "restitution.law", "constant | viscoelastic"),
    ("edmd", "restitution.law", 1, "restitution.law", "constant | viscoelastic"),
    ("edmd", "restitution.law", None, "restitution.law", "constant | viscoelastic"),
    ("edmd", "restitution.value", 1.3, "restitution.value", "outside [0, 1]"),
    ("edmd", "restitution.value", -0.1, "restitution.value", "outside [0, 1]"),
    ("edmd", "restitution.value", "x", "restitution.value", "expected a number"),
    ("edmd", "restitution.value", True, "restitution.value", "expected a number"),
    ("edmd", "restitution.value", NAN, "restitution.value", "finite"),
    ("edmd", "restitution.value", None, "restitution.value", "required with law: constant"),
    ("edmd", "restitution.c1", 0.2, "restitution.c1", "only used with law: viscoelastic"),
    ("edmd", "restitution.c2", 0.2, "restitution.c2", "only used with law: viscoelastic"),
    ("visco", "restitution.value", 0.8, "restitution.value", "only used with law: constant"),
    ("visco", "restitution.c1", None, "restitution.c1", "required with law: viscoelastic"),
    ("visco", "restitution.c2", None, "restitution.c2", "required with law: viscoelastic"),
    ("visco", "restitution.c1", -0.1, "restitution.c1", "must be >= 0"),
    ("visco", "restitution.c1", "x", "restitution.c1", "expected a number"),
    ("visco", "restitution.c2", -1, "restitution.c2", "must be >= 0"),
    ("visco", "restitution.c1", 0.4, "restitution.c1", "eps_min"),  # 1 - 0.16/0.096 < 0
    ("edmd", "restitution.tc", 0, "restitution.tc", "must be > 0"),
    ("edmd", "restitution.tc", -1, "restitution.tc", "must be > 0"),
    ("edmd", "restitution.tc", "x", "restitution.tc", "expected a number"),
    ("edmd", "restitution.v_star", 0, "restitution.v_star", "must be > 0"),
    ("edmd", "restitution.v_star", -1e-3, "restitution.v_star", "must be > 0"),
    ("edmd", "initial.temperature", 0, "initial.temperature", "must be > 0"),
    ("edmd", "initial.temperature", -1, "initial.temperature", "must be > 0"),
    ("edmd", "initial.temperature", "hot", "initial.temperature", "expected a number"),
    ("edmd", "initial.placement", "grid", "initial.placement", "random | lattice"),
    ("edmd", "initial.placement", 3, "initial.placement", "random | lattice"),
    ("edmd", "sampling", None, "sampling", "the block is empty (null)"),
    ("edmd", "sampling.t_end", 0, "sampling.t_end", "must be > 0"),
    ("edmd", "sampling.t_end", -1, "sampling.t_end", "must be > 0"),
    ("edmd", "sampling.t_end", "x", "sampling.t_end", "expected a number"),
    ("edmd", "sampling.t_end", INF, "sampling.t_end", "finite"),
    ("edmd", "sampling.t_end", 10.0, "sampling.uniform_t_max", "after t_end"),
    ("edmd", "sampling.log_samples", 0, "sampling.log_samples", "outside [1, 100000]"),
    ("edmd", "sampling.log_samples", 1.5, "sampling.log_samples", "whole number"),
    ("edmd", "sampling.log_samples", 10**6, "sampling.log_samples", "outside"),
    ("edmd", "sampling.log_samples", "x", "sampling.log_samples", "whole number"),
    ("edmd", "sampling.t_min", 0, "sampling.t_min", "must be > 0"),
    ("edmd", "sampling.t_min", -1, "sampling.t_min", "must be > 0"),
    ("edmd", "sampling.t_min", 1e6, "sampling.t_min", "not below t_end"),
    ("edmd", "sampling.t_min", 1e5, "sampling.t_min", "not below t_end"),
    ("edmd", "sampling.t_min", 99999.99999999, "sampling.log_samples", "strictly increasing"),
    ("edmd", "sampling.times", [1.0], "sampling.log_samples", "cannot be combined"),
    ("edmd", "sampling.uniform_dt", 0, "sampling.uniform_dt", "must be > 0"),
    ("edmd", "sampling.uniform_dt", -1, "sampling.uniform_dt", "must be > 0"),
    ("edmd", "sampling.uniform_dt", "x", "sampling.uniform_dt", "expected a number"),
    ("edmd", "sampling.uniform_dt", 1e-4, "sampling.uniform_dt", "limit 10000000"),
    ("edmd", "sampling.uniform_dt", None, "sampling.uniform_t_max", "without uniform_dt"),
    ("edmd", "sampling.uniform_t_max", 1e6, "sampling.uniform_t_max", "after t_end"),
    ("edmd", "sampling.uniform_t_max", 0.5, "sampling.uniform_t_max", "below its spacing"),
    ("edmd", "sampling.uniform_t_max", 0, "sampling.uniform_t_max", "must be > 0"),
    ("edmd", "output.trajectories", "yes", "output.trajectories", "true or false"),
    ("edmd", "output.trajectories", 1, "output.trajectories", "true or false"),
    ("edmd", "output.trajectories", None, "output.trajectories", "true or false"),
    ("edmd", "replicas", 0, "replicas", "must be >= 1"),
    ("edmd", "replicas", -1, "replicas", "must be >= 1"),
    ("edmd", "replicas", 1.5, "replicas", "whole number"),
    ("edmd", "replicas", "x", "replicas", "whole number"),
    ("edmd", "seed", -1, "seed", "outside [0, 2**63)"),
    ("edmd", "seed", 2**63, "seed", "outside [0, 2**63)"),
    ("edmd", "seed", 1.5, "seed", "whole number"),
    ("edmd", "seed", "x", "seed", "whole number"),
    ("edmd", "seed", True, "seed", "whole number"),
    ("edmd", "seed", None, "seed", "whole number"),
    ("edmd", "backend.arch", "tpu", "backend.arch", "auto | cpu | cuda | vulkan | metal"),
    ("edmd", "backend.arch", "CUDA", "backend.arch", "did you mean 'cuda'?"),
    ("edmd", "backend.arch", 1, "backend.arch", "auto | cpu"),
    ("edmd", "backend.precision", "f16", "backend.precision", "f64 | f32"),
    ("edmd", "backend.precision", 64, "backend.precision", "f64 | f32"),
    ("edmd", "backend.arch", "metal", "backend.precision", "not supported by Taichi on metal"),
    ("edmd", "engine", 1, "engine", "expected a block of keys"),
    ("edmd", "engine.cell_factor", 0.5, "engine.cell_factor", "must be >= 1"),
    ("edmd", "engine.cell_factor", 0, "engine.cell_factor", "must be >= 1"),
    ("edmd", "engine.cell_factor", "x", "engine.cell_factor", "expected a number"),
    ("edmd", "engine.max_events_per_particle_per_time", 0, "engine.max_events_per_particle_per_time", "must be > 0"),
    ("edmd", "engine.max_events_per_particle_per_time", -1, "engine.max_events_per_particle_per_time", "must be > 0"),
    ("edmd", "sbm", {"n_particles": 1}, "sbm", "only used with model: sbm"),
    ("sbm", "system", {"n_particles": 1}, "system", "not used with model: sbm"),
    ("sbm", "restitution", {"law": "constant"}, "restitution", "not used with model: sbm"),
    ("sbm", "initial", {}, "initial", "not used with model: sbm"),
    ("sbm", "engine", {}, "engine", "not used with model: sbm"),
    ("sbm", "sbm", None, "sbm", "required with model: sbm"),
    ("sbm", "sbm", 3, "sbm", "expected a block of keys"),
    ("sbm", "sbm.n_particles", 0, "sbm.n_particles", "outside"),
    ("sbm", "sbm.n_particles", 1.5, "sbm.n_particles", "whole number"),
    ("sbm", "sbm.law", "fast", "sbm.law", "ultraslow | power | from_edmd"),
    ("sbm", "sbm.law", None, "sbm.law", "ultraslow | power | from_edmd"),
    ("sbm", "sbm.law", "power", "sbm.alpha", "required with law: power"),
    ("sbm", "sbm.law", "from_edmd", "sbm.edmd", "required with law: from_edmd"),
    ("sbm", "sbm.D0", 0, "sbm.D0", "must be > 0"),
    ("sbm", "sbm.D0", None, "sbm.D0", "required with law: ultraslow"),
    ("sbm", "sbm.tau0", -1, "sbm.tau0", "must be > 0"),
    ("sbm", "sbm.tau0", None, "sbm.tau0", "required with law: ultraslow"),
    ("sbm", "sbm.tau_v0", 0, "sbm.tau_v0", "must be > 0"),
    ("sbm", "sbm.tau_v0", "x", "sbm.tau_v0", "expected a number"),
    ("sbm", "sbm.alpha", 0.5, "sbm.alpha", "only used with law: power"),
    ("sbm", "sbm.integrator", "rk4", "sbm.integrator", "exact | midpoint | euler"),
    ("sbm", "sbm.dt", 0, "sbm.dt", "must be > 0"),
    ("sbm", "sbm.dt", "x", "sbm.dt", "expected a number"),
    ("sbm", "sbm.dt", 1e5, "sbm.dt", "longer than the run"),
    ("sbm", "sbm.dt_growth", 0.99, "sbm.dt_growth", "must be >= 1"),
    ("sbm", "sbm.dt_growth", "x", "sbm.dt_growth", "expected a number"),
    ("sbm", "sbm.edmd", SCENE, "sbm.edmd", "only used with law: from_edmd"),
    ("from_edmd", "sbm.D0", 2.0, "sbm.D0", "not used with law: from_edmd"),
    ("from_edmd", "sbm.alpha", 0.5, "sbm.alpha", "not used with law: from_edmd"),
    ("from_edmd", "sbm.tau_v", "enskog", "sbm.tau_v", "paper | enskog-inelastic | sonine"),
    ("sbm", "sbm.tau_v", "sonine", "sbm.tau_v", "only used with law: from_edmd of a constant-eps scene"),
    ("from_edmd", "sbm.edmd", 3, "sbm.edmd", "expected a block of keys"),
    ("from_edmd", "sbm.edmd.system.radius", -1, "sbm.edmd.system.radius", "must be > 0"),
    ("from_edmd", "sbm.edmd.system.box_length", 4.0, "sbm.edmd.system.box_length", "close packing"),
    ("from_edmd", "sbm.edmd.restitution.value", 2, "sbm.edmd.restitution.value", "outside [0, 1]"),
    ("from_edmd", "sbm.edmd.restitution", None, "sbm.edmd.restitution", "the block is empty (null)"),
    ("from_edmd", "sbm.edmd.restitution", _DELETE, "sbm.edmd.restitution", "required block is missing"),
    ("from_edmd", "sbm.edmd.initial.placement", "grid", "sbm.edmd.initial.placement", "random | lattice"),
    ("sweep", "sweep", 3, "sweep", "expected a mapping of dotted key paths"),
    ("sweep", "sweep", {}, "sweep", "is empty"),
]


@pytest.mark.parametrize(
    "base,path,value,where,fragment",
    BAD_VALUES,
    ids=[f"{b}:{p}={v!r}"[:60] for b, p, v, _, _ in BAD_VALUES],
)
def test_bad_value_is_one_line_naming_the_key(base, path, value, where, fragment):
    data = edit(BASES.get(base, EDMD), path, value)
    expect_error(data, where, fragment)


def test_sbm_alpha_bounds():
    # alpha must lie strictly inside (0, 2) with law: power
    power = edit(SBM, "sbm.law", "power")
    for alpha in (0, 2, -1, 2.5):
        expect_error(edit(power, "sbm.alpha", alpha), "sbm.alpha", "outside (0, 2)")
    for alpha in (1e-9, 1.0, 1.999):
        assert parse_spec(edit(power, "sbm.alpha", alpha)).sbm.alpha == alpha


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


def test_sbm_forbids_scene_blocks_even_if_broken():
    text = expect_error(edit(SBM, "system", {"radius": -5}), "system", "not used with model: sbm")
    assert "sbm.edmd" in text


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


# ---------------------------------------------------------------------------
# files and YAML
# ---------------------------------------------------------------------------


def test_load_spec_reads_a_file(tmp_path):
    p = tmp_path / "spec.yaml"
    p.write_text(EXAMPLE_YAML)
    spec = load_spec(p)
    assert spec == parse_spec(EXAMPLE_YAML)
    assert load_spec(str(p)) == spec


def test_missing_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SpecError) as info:
        load_spec("spec.yaml")
    assert str(info.value) == "spec.yaml: no such file"


def test_directory_and_bad_encoding(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d").mkdir()
    with pytest.raises(SpecError, match="is a directory"):
        load_spec("d")
    (tmp_path / "bad.yaml").write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(SpecError, match="bad.yaml: not UTF-8"):
        load_spec("bad.yaml")


def test_yaml_syntax_error_has_the_line_number(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    lines = EXAMPLE_YAML.splitlines()
    assert lines[6].startswith("  mass")
    lines[6] = "  mass: [1.0"  # line 7: an unclosed flow sequence ...
    (tmp_path / "spec.yaml").write_text("\n".join(lines) + "\n")
    with pytest.raises(SpecError) as info:
        load_spec("spec.yaml")
    text = assert_clean(info.value)
    assert text.startswith("spec.yaml line 8: YAML syntax error: "), text  # ... detected on line 8

    lines = EXAMPLE_YAML.splitlines()
    lines[6] = "  mass: 1.0: 2"  # line 7: mapping values are not allowed here
    (tmp_path / "spec.yaml").write_text("\n".join(lines) + "\n")
    with pytest.raises(SpecError) as info:
        load_spec("spec.yaml")
    assert str(info.value).startswith("spec.yaml line 7: YAML syntax error: mapping values")
    assert info.value.path is None and info.value.source == "spec.yaml"


def test_yaml_text_errors_use_the_source_name():
    with pytest.raises(SpecError) as info:
        parse_spec("name: x\n  bad: 1\n")
    assert str(info.value).startswith("<string> line 2: YAML syntax error:")
    with pytest.raises(SpecError) as info:
        parse_spec("name: {", source="my.yaml")
    assert str(info.value).startswith("my.yaml line 1: YAML syntax error:")


def test_duplicate_keys_are_refused_with_line():
    text = EXAMPLE_YAML.replace("  mass: 1.0\n", "  mass: 1.0\n  radius: 2.0\n")
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="spec.yaml")
    assert str(info.value) == "spec.yaml line 8: duplicate key 'radius'; remove one of them"


@pytest.mark.parametrize(
    "text,fragment",
    [
        ("", "the spec is empty"),
        ("# only a comment\n", "the spec is empty"),
        ("- 1\n- 2\n", "top level must be a mapping"),
        ("spec.yaml", "load_spec(path)"),
        ("42", "top level must be a mapping"),
        ("\x00", "YAML error"),
        ("a: 1\n---\nb: 2\n", "YAML syntax error"),
        ("a: *nope\n", "YAML syntax error"),
        ("a: !!python/object:os.system x\n", "YAML syntax error"),
    ],
)
def test_yaml_top_level_problems(text, fragment):
    with pytest.raises(SpecError) as info:
        parse_spec(text)
    assert fragment in assert_clean(info.value)


def test_other_input_types():
    with pytest.raises(SpecError, match="top level must be a mapping"):
        parse_spec(42)
    with pytest.raises(SpecError, match="the spec is empty"):
        parse_spec(None)
    spec = parse_spec(EXAMPLE_YAML)
    assert parse_spec(spec) == spec
    assert parse_spec(EXAMPLE_YAML.encode()) == spec


# ---------------------------------------------------------------------------
# sweeps
# ---------------------------------------------------------------------------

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
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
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


# ---------------------------------------------------------------------------
# derived quantities
# ---------------------------------------------------------------------------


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


def test_t_min_default_rule():
    spec = parse_spec(EDMD)  # t_end = 1e5, tau_c ~ 1.9
    assert t_min(spec) == pytest.approx(collision_time(spec) / 100)
    short = parse_spec(edit(edit(edit(EDMD, "sampling.t_end", 100.0), "sampling.uniform_t_max", 100.0),
                            "sampling.uniform_dt", 1.0))
    assert t_min(short) == pytest.approx(100.0 * 1e-5)
    assert t_min(parse_spec(edit(EDMD, "sampling.t_min", 0.5))) == 0.5
    sbm = parse_spec(SBM)  # tau_v0 = 2
    assert t_min(sbm) == pytest.approx(0.02)
    scene = parse_spec(SBM_FROM_EDMD)
    assert t_min(scene) == pytest.approx(min(collision_time(scene.sbm.edmd) / 100, 1e4 * 1e-5))


def test_log_times():
    spec = parse_spec(EDMD)
    lt = log_times(spec)
    assert len(lt) == 151 and lt[0] == 0.0 and lt[-1] == 1.0e5
    assert lt[1] == pytest.approx(t_min(spec))
    assert np.all(np.diff(lt) > 0)
    ratios = lt[2:] / lt[1:-1]
    assert np.allclose(ratios, ratios[0])
    one = parse_spec(edit(EDMD, "sampling.log_samples", 1))
    assert log_times(one).tolist() == [0.0, 1.0e5]
    explicit = parse_spec(edit(edit(EDMD, "sampling.log_samples"), "sampling.times", [1, 10, 100.5]))
    assert log_times(explicit).tolist() == [0.0, 1.0, 10.0, 100.5]
    assert explicit.sampling.times == (1.0, 10.0, 100.5)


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


def test_uniform_times():
    spec = parse_spec(EDMD)
    ut = uniform_times(spec)
    assert len(ut) == 10001 and ut[0] == 0 and ut[-1] == pytest.approx(1.0e4)
    assert np.allclose(np.diff(ut), 1.0)
    no_max = parse_spec(edit(edit(EDMD, "sampling.uniform_t_max"), "sampling.t_end", 50.0))
    assert uniform_times(no_max)[-1] == pytest.approx(50.0)
    odd = parse_spec(edit(EDMD, "sampling.uniform_t_max", 10.5))
    assert uniform_times(odd)[-1] == pytest.approx(10.0)
    # 0.1 * 3 is 0.30000000000000004: the grid still ends at k = 3
    tenth = parse_spec(edit(edit(EDMD, "sampling.uniform_dt", 0.1), "sampling.uniform_t_max", 0.3))
    assert len(uniform_times(tenth)) == 4
    assert uniform_times(parse_spec(edit(edit(EDMD, "sampling.uniform_dt"), "sampling.uniform_t_max"))) is None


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


def test_no_taichi_import():
    code = "import sys, gg_taichi.specs; assert 'taichi' not in sys.modules, 'taichi imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------------------
# hypothesis: random valid specs load; random broken specs raise only SpecError
# ---------------------------------------------------------------------------

NAMES = st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.+=#-]{0,20}", fullmatch=True)
FIN = dict(allow_nan=False, allow_infinity=False, allow_subnormal=False)  # Taichi init (conftest) flushes subnormals


def _fcc_cells(n: int) -> int:
    c = 1
    while 4 * c**3 < n:
        c += 1
    return c


@st.composite
def scenes(draw):
    n = draw(st.integers(1, 3000))
    a = draw(st.floats(0.05, 5.0, **FIN))
    placement = draw(st.sampled_from(["random", "lattice"]))
    if placement == "random":
        phi = draw(st.floats(1e-6, 0.29, **FIN))
        box = max((n * 4.0 / 3.0 * math.pi * a**3 / phi) ** (1.0 / 3.0), 2.5 * a)
    else:
        box = _fcc_cells(n) * math.sqrt(2.0) * 2.0 * a * draw(st.floats(1.001, 3.0, **FIN))
    system = {"n_particles": n, "box_length": box}
    if draw(st.booleans()):
        system["radius"] = a
    elif a != 1.0:
        system["box_length"] = box / a  # radius defaults to 1: rescale lengths
    mass = draw(st.floats(0.01, 100.0, **FIN))
    system["mass"] = mass
    temp = draw(st.floats(0.01, 100.0, **FIN))
    if draw(st.booleans()):
        rest = {"law": "constant", "value": draw(st.floats(0.0, 1.0, **FIN))}
    else:
        c2 = draw(st.one_of(st.just(0.0), st.floats(1e-6, 0.5, **FIN)))
        if c2 > 0:
            c1 = draw(st.floats(0.0, 0.999 * 2.0 * math.sqrt(c2), **FIN))
        else:
            vmax = 6.0 * math.sqrt(3.0 * temp / mass)
            c1 = draw(st.floats(0.0, 0.999 * vmax ** (-0.2), **FIN))
        rest = {"law": "viscoelastic", "c1": c1, "c2": c2}
    if draw(st.booleans()):
        rest["tc"] = draw(st.floats(1e-8, 1.0, **FIN))
    if draw(st.booleans()):
        rest["v_star"] = draw(st.floats(1e-8, 1.0, **FIN))
    initial = {"temperature": temp, "placement": placement}
    return {"system": system, "restitution": rest, "initial": initial}


@st.composite
def samplings(draw):
    t_end = draw(st.floats(1e-2, 1e6, **FIN))
    s = {"t_end": t_end}
    mode = draw(st.sampled_from(["default", "log", "times"]))
    if mode == "log":
        s["log_samples"] = draw(st.integers(1, 300))
        if draw(st.booleans()):
            s["t_min"] = t_end * draw(st.floats(1e-8, 0.5, **FIN))
    elif mode == "times":
        ts = draw(st.lists(st.floats(1e-6, 1.0, **FIN), min_size=1, max_size=20, unique=True))
        s["times"] = sorted({t * t_end for t in ts})
    if draw(st.booleans()):
        dt = t_end * draw(st.floats(1e-4, 1.0, **FIN))
        s["uniform_dt"] = dt
        if draw(st.booleans()):
            s["uniform_t_max"] = min(t_end, dt * draw(st.floats(1.0, 1e4, **FIN)))
    return s


@st.composite
def common(draw, spec):
    spec["name"] = draw(NAMES)
    if draw(st.booleans()):
        spec["description"] = draw(st.text(max_size=30))
    spec["sampling"] = draw(samplings())
    if draw(st.booleans()):
        invariants = st.booleans() if spec.get("model") != "sbm" else st.just(False)
        spec["output"] = draw(st.fixed_dictionaries({}, optional={"trajectories": st.booleans(),
                                                               "invariants": invariants}))
    if draw(st.booleans()):
        spec["replicas"] = draw(st.integers(1, 64))
    spec["seed"] = draw(st.integers(0, 2**63 - 1))
    if draw(st.booleans()):
        arch = draw(st.sampled_from(["auto", "cpu", "cuda", "vulkan", "metal"]))
        prec = "f32" if arch == "metal" else draw(st.sampled_from(["f64", "f32"]))
        spec["backend"] = {"arch": arch, "precision": prec}
    return spec


@st.composite
def edmd_specs(draw):
    spec = {"model": "edmd"} if draw(st.booleans()) else {}
    spec.update(draw(scenes()))
    if draw(st.booleans()):
        eng = {}
        if draw(st.booleans()):
            eng["cell_factor"] = draw(st.floats(1.0, 4.0, **FIN))
        if draw(st.booleans()):
            eng["max_events_per_particle_per_time"] = draw(st.floats(1e-3, 1e9, **FIN))
        spec["engine"] = eng
    return draw(common(spec))


@st.composite
def sbm_specs(draw):
    law = draw(st.sampled_from(["ultraslow", "power", "from_edmd"]))
    block = {"n_particles": draw(st.integers(1, 10**6)), "law": law}
    if law == "from_edmd":
        block["edmd"] = draw(scenes())
    else:
        for k in ("D0", "tau0", "tau_v0"):
            block[k] = draw(st.floats(1e-3, 1e3, **FIN))
        if law == "power":
            block["alpha"] = draw(st.floats(1e-3, 1.999, **FIN))
    if draw(st.booleans()):
        block["integrator"] = draw(st.sampled_from(["exact", "euler"]))
    if draw(st.booleans()):
        block["dt_growth"] = draw(st.floats(1.0, 2.0, **FIN))
    spec = draw(common({"model": "sbm", "sbm": block}))
    block["dt"] = spec["sampling"]["t_end"] * draw(st.floats(1e-6, 1.0, **FIN))
    return spec


valid_specs = st.one_of(edmd_specs(), sbm_specs())

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(valid_specs)
def test_random_valid_specs_load_and_round_trip(data):
    spec = parse_spec(data)
    assert isinstance(spec, Spec)
    via_yaml = parse_spec(yaml.safe_dump(data))
    assert via_yaml == spec
    again = parse_spec(spec.to_yaml())
    assert again == spec and spec_hash(again) == spec_hash(spec)
    lt = log_times(spec)
    assert lt[0] == 0.0 and np.all(np.diff(lt) > 0) and lt[-1] <= spec.sampling.t_end
    ut = uniform_times(spec)
    if ut is not None:
        assert ut[0] == 0.0 and ut[-1] <= spec.sampling.t_end * (1 + 1e-9) and len(ut) >= 2


JUNK = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats()
    | st.text(max_size=8)
    | st.sampled_from(["edmd", "sbm", "lattice", "viscoelastic", "power", "from_edmd", "metal", "f32", "1e5"]),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)
KEYS = st.sampled_from(
    ["name", "model", "system", "restitution", "initial", "sbm", "sampling", "output", "replicas", "seed",
     "backend", "engine", "sweep", "value", "c1", "c2", "law", "edmd", "times", "t_min", "n_particles",
     "box_length", "radius", "dt", "alpha", "restitution.value", "seed"]
) | st.text(max_size=6)


def _paths(d, prefix=()):
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out.append(prefix + (k,))
            out.extend(_paths(v, prefix + (k,)))
    return out


@st.composite
def mutated_specs(draw):
    data = copy.deepcopy(draw(valid_specs))
    for _ in range(draw(st.integers(1, 4))):
        paths = _paths(data)
        op = draw(st.sampled_from(["set", "delete", "add", "sweep"]))
        if op == "sweep":
            data["sweep"] = draw(st.dictionaries(KEYS, st.lists(JUNK, max_size=3) | JUNK, max_size=3))
            continue
        if not paths:
            data[draw(KEYS)] = draw(JUNK)
            continue
        path = draw(st.sampled_from(paths))
        cur = data
        for k in path[:-1]:
            cur = cur[k]
        if op == "set":
            cur[path[-1]] = draw(JUNK)
        elif op == "delete":
            del cur[path[-1]]
        else:
            target = cur[path[-1]] if isinstance(cur[path[-1]], dict) else cur
            target[draw(KEYS)] = draw(JUNK)
    return data


@FUZZ
@given(mutated_specs())
def test_mutated_specs_load_or_raise_spec_error(data):
    try:
        spec = parse_spec(data)
    except SpecError as err:
        assert_clean(err)
        return
    runs = expand_sweep(spec)
    assert len({r.name for r in runs}) == len(runs)
    assert parse_spec(spec.to_yaml()) == spec


@FUZZ
@given(valid_specs, st.data())
def test_mutated_yaml_text_loads_or_raises_spec_error(data, draw):
    text = yaml.safe_dump(data)
    for _ in range(draw.draw(st.integers(1, 3))):
        pos = draw.draw(st.integers(0, len(text)))
        if draw.draw(st.booleans()) and pos < len(text):
            text = text[:pos] + text[pos + 1 :]
        else:
            text = text[:pos] + draw.draw(st.sampled_from(list(":-[]{}#&*!|>'\"%@`, \n\t0x.e"))) + text[pos:]
    try:
        parse_spec(text)
    except SpecError as err:
        assert_clean(err)


@FUZZ
@given(st.text(max_size=80))
def test_random_text_loads_or_raises_spec_error(text):
    try:
        parse_spec(text)
    except SpecError as err:
        assert_clean(err)


@FUZZ
@given(JUNK)
def test_random_objects_raise_spec_error(obj):
    with pytest.raises(SpecError) as info:
        parse_spec(obj)
    assert_clean(info.value)


SWEEPABLE = [
    "restitution.value", "restitution.tc", "system.n_particles", "system.box_length", "system.radius",
    "initial.temperature", "initial.placement", "sampling.t_end", "sampling.log_samples", "seed", "replicas",
    "backend.precision", "output.trajectories", "engine.cell_factor",
]
SWEEP_VALUES = st.one_of(
    st.floats(-2.0, 1e4, **FIN), st.integers(-5, 20000), st.booleans(), st.none(),
    st.sampled_from(["random", "lattice", "f32", "f64"]),
)


@FUZZ
@given(st.dictionaries(st.sampled_from(SWEEPABLE), st.lists(SWEEP_VALUES, min_size=1, max_size=4), min_size=1,
                       max_size=3))
def test_random_sweeps_expand_or_raise_spec_error(sweep):
    try:
        spec = parse_spec(edit(EDMD, "sweep", sweep))
    except SpecError as err:
        assert_clean(err)
        return
    runs = expand_sweep(spec)
    assert len(runs) == math.prod(len(v) for v in sweep.values())
    assert len({r.name for r in runs}) == len(runs)
    assert all(r.sweep is None and r.name.startswith("base--") for r in runs)


# ---------------------------------------------------------------------------
# hypothesis: one mutation that is invalid by construction always gives a one-line SpecError
# naming the mutated key (wrong type, out of range, unknown key, dropped required key) or the
# YAML line (garbage YAML)
# ---------------------------------------------------------------------------

_CHOICE_KEYS = {"model", "law", "placement", "arch", "precision", "integrator"}
_TEXT_KEYS = {"name", "description"}
_BOOL_KEYS = {"trajectories", "invariants"}


def _leaves(d, prefix=()):
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out.extend(_leaves(v, prefix + (k,)))
        else:
            out.append(prefix + (k,))
    return out


def _blocks(d, prefix=()):
    out = [prefix]
    for k, v in d.items():
        if isinstance(v, dict):
            out.extend(_blocks(v, prefix + (k,)))
    return out


def _required(data):
    """Key paths of data that validation requires (for the law and model in use)."""
    req = [("name",), ("seed",), ("sampling",), ("sampling", "t_end")]

    def scene(pre):
        out = [pre + ("system",), pre + ("restitution",), pre + ("system", "n_particles"),
               pre + ("system", "box_length"), pre + ("restitution", "law")]
        rest = _get(data, pre + ("restitution",))
        out += [pre + ("restitution", k) for k in (("value",) if rest["law"] == "constant" else ("c1", "c2"))]
        return out

    if data.get("model", "edmd") == "edmd":
        req += scene(())
    else:
        sbm = data["sbm"]
        req += [("sbm",), ("sbm", "n_particles"), ("sbm", "law"), ("sbm", "dt")]
        if sbm["law"] == "from_edmd":
            req += [("sbm", "edmd")] + scene(("sbm", "edmd"))
        else:
            req += [("sbm", k) for k in ("D0", "tau0", "tau_v0")] + ([("sbm", "alpha")] if sbm["law"] == "power" else [])
    return req


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def _wrong_type(key, value):
    if key in _TEXT_KEYS:
        return st.sampled_from([3, 2.5, True, [1], {"a": 1}])
    if key in _BOOL_KEYS:
        return st.sampled_from(["yes", "true", 1, 0, 0.5, [True], None])
    if key in _CHOICE_KEYS:
        return st.sampled_from(["zzz", "", 3, True, ["cpu"], {"a": 1}])
    if key == "times":
        return st.sampled_from(["abc", "", True, 1.0, {"a": 1.0}, [1.0, "x"], [[1.0]], [float("nan")]])
    return st.sampled_from(["abc", "", True, False, [1.0], {"a": 1.0}, float("nan"), float("inf"), "-inf"])


@st.composite
def invalid_specs(draw):
    """(mapping or YAML text, what the message must contain)."""
    data = copy.deepcopy(draw(valid_specs))
    data.pop("description", None)  # multi-line scalars would swallow inserted YAML lines
    kind = draw(st.sampled_from(["type", "range", "unknown", "drop", "yaml"]))
    if kind == "type":
        path = draw(st.sampled_from(_leaves(data)))
        parent = _get(data, path[:-1])
        parent[path[-1]] = draw(_wrong_type(path[-1], parent[path[-1]]))
        return data, ".".join(path)
    if kind == "range":
        numeric = [p for p in _leaves(data) if p[-1] not in _TEXT_KEYS | _BOOL_KEYS | _CHOICE_KEYS]
        path = draw(st.sampled_from(numeric))
        parent = _get(data, path[:-1])
        if path[-1] == "times":
            parent["times"] = draw(st.sampled_from([[-1.0], [0.0], [2.0, 1.0], [1.0, 1.0], []]))
        elif path[-1] == "value":
            parent["value"] = draw(st.sampled_from([-0.5, 1.0 + 1e-9, 2.0, -1e-300]))
        else:  # every other number of a spec must be positive (dt_growth >= 1, seed >= 0)
            parent[path[-1]] = draw(st.sampled_from([-1, -1.0, -1e300]))
        return data, ".".join(path)
    if kind == "unknown":
        block = draw(st.sampled_from(_blocks(data)))
        key = draw(st.from_regex(r"zz[a-z_]{0,8}", fullmatch=True))
        _get(data, block)[key] = draw(JUNK)
        return data, ".".join(block + (key,))
    if kind == "drop":
        path = draw(st.sampled_from(_required(data)))
        del _get(data, path[:-1])[path[-1]]
        return data, ".".join(path)
    lines = yaml.safe_dump(data).splitlines()
    at = draw(st.integers(0, len(lines)))
    junk = draw(st.sampled_from(["oops: [unclosed", "x: y: z", "- not: a mapping here", "{", "'open", "\tname: tab"]))
    return "\n".join(lines[:at] + [junk] + lines[at:]) + "\n", "line"


@FUZZ
@given(invalid_specs())
def test_invalid_mutations_always_raise_one_line_spec_error(case):
    data, needle = case
    try:
        parse_spec(data, source="fuzz.yaml")
    except SpecError as err:
        text = assert_clean(err)
    except Exception as exc:  # noqa: BLE001 - the property: nothing but SpecError
        raise AssertionError(f"{type(exc).__name__} escaped: {exc}") from exc
    else:
        raise AssertionError(f"accepted an invalid spec (expected an error naming {needle!r})")
    assert needle in text, (needle, text)
