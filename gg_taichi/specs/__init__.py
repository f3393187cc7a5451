"""Experiment specs: YAML loading and validation (no Taichi, no simulation).

A spec is a YAML file (or a mapping) describing one experiment: the model
(``edmd`` event-driven hard spheres, or ``sbm`` scaled Brownian motion), the
physical system, the sampling grid, replicas, seed and backend.  Every key is
documented in ``experiments/README.md``.

Public API::

    load_spec(path) -> Spec
    parse_spec(mapping_or_yaml_text, source="<string>") -> Spec
    expand_sweep(spec) -> list[Spec]
    spec_hash(spec) -> str
    Spec.to_yaml() -> str
    volume_fraction(spec) -> float
    lattice_geometry(spec) -> LatticeGeometry
    collision_time(spec) -> float
    speed_range(spec) -> float
    t_min(spec) -> float
    log_times(spec) -> numpy.ndarray
    uniform_times(spec) -> numpy.ndarray | None
    restitution_coefficient(restitution, v_n) -> numpy.ndarray
    haff_temperature_ratio(spec) -> float | None

Every problem with a spec is raised as :class:`SpecError` (a ``ValueError``)
whose ``str`` is ONE line: ``<key path>: <what is wrong>; <what to do>``.

Modules, in import order (each imports only those before it):

* :mod:`.errors`   SpecError, the one-line messages, pydantic errors -> one line, key suggestions
* :mod:`.fields`   coercers and validators of single values (numbers, choices, names, times)
* :mod:`.blocks`   the blocks System ... Expect and the EDMD scene's cross-block checks
* :mod:`.derived`  volume fraction, lattice, collision time, speed range, eps(v), Haff ratio
                   (wrappers over :mod:`gg_taichi.theory`)
* :mod:`.grids`    t_min, log_times, uniform_times
* :mod:`.sweep`    sweep normalisation, runs and names, dotted key paths (set_path)
* :mod:`.spec`     the top-level Spec, its cross-block checks, spec_hash
* :mod:`.loading`  YAML, parse_spec, read_spec_text, load_spec, expand_sweep
"""

from __future__ import annotations

# Every public name of the former single module gg_taichi/specs.py stays importable from here
# (the constants outside __all__ and read_spec_text included); __all__ is unchanged.
from ..theory.geometry import LATTICE_MARGIN, PHI_CLOSE_PACKING, LatticeGeometry
from .blocks import (
    DEFAULT_LOG_SAMPLES,
    EPS_ROUNDING,
    MAX_LOG_SAMPLES,
    MAX_PARTICLES,
    MAX_UNIFORM_POINTS,
    PHI_RANDOM_MAX,
    SPEED_RANGE_FACTOR,
    Backend,
    EdmdScene,
    Engine,
    Expect,
    Initial,
    Output,
    Restitution,
    Sampling,
    Sbm,
    System,
)
from .derived import (
    collision_time,
    haff_temperature_ratio,
    lattice_geometry,
    restitution_coefficient,
    speed_range,
    volume_fraction,
)
from .errors import SpecError
from .fields import MAX_NAME_LENGTH, MAX_TIMES
from .grids import T_MIN_SHORT_FRACTION, T_MIN_T_END_FRACTION, log_times, t_min, uniform_times
from .loading import expand_sweep, load_spec, parse_spec, read_spec_text
from .spec import F32_MIN_TEMPERATURE_RATIO, SEED_LIMIT, Spec, spec_hash
from .sweep import MAX_SWEEP_RUNS, MAX_SWEEP_VALUES

__all__ = [
    "SpecError",
    "Spec",
    "System",
    "Restitution",
    "Initial",
    "EdmdScene",
    "Sbm",
    "Sampling",
    "Output",
    "Backend",
    "Engine",
    "LatticeGeometry",
    "load_spec",
    "parse_spec",
    "expand_sweep",
    "spec_hash",
    "volume_fraction",
    "lattice_geometry",
    "collision_time",
    "speed_range",
    "t_min",
    "log_times",
    "uniform_times",
    "restitution_coefficient",
    "haff_temperature_ratio",
    "F32_MIN_TEMPERATURE_RATIO",
    "PHI_CLOSE_PACKING",
    "PHI_RANDOM_MAX",
    "DEFAULT_LOG_SAMPLES",
]
