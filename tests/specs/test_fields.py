"""Single values (gg_taichi.specs.fields): numbers, choices, booleans, text and names, key by
key, each bad value a one-line error naming the key."""

from __future__ import annotations

import pytest

from gg_taichi.specs import parse_spec
from spec_cases import BASES, EDMD, EXAMPLE_YAML, INF, NAN, SBM, SCENE, _DELETE, edit, expect_error


def test_yaml_12_floats_and_numeric_strings():
    text = EXAMPLE_YAML.replace("t_end: 1.0e5", "t_end: 1e5").replace("radius: 1.0", "radius: '1.0'")
    spec = parse_spec(text)
    assert spec.sampling.t_end == 1e5 and spec.system.radius == 1.0
    # integral floats are accepted for integers, e.g. n_particles: 1.0e5
    spec = parse_spec(edit(edit(EDMD, "system.n_particles", 1.0e3), "system.box_length", 400.0))
    assert spec.system.n_particles == 1000 and isinstance(spec.system.n_particles, int)


# ---------------------------------------------------------------------------
# bad values, key by key
# ---------------------------------------------------------------------------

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
    ("edmd", "output.trajectories", "yes", "output.trajectories", "none | log | uniform (true = uniform"),
    ("edmd", "output.trajectories", "lg", "output.trajectories", "did you mean 'log'?"),
    ("edmd", "output.trajectories", 1, "output.trajectories", "none | log | uniform"),
    ("edmd", "output.trajectories", None, "output.trajectories", "none | log | uniform"),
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
