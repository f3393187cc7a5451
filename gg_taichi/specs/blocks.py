"""The blocks of a spec: System, Restitution, Initial, EdmdScene, Sbm, Sampling, Output,
Backend, Engine, Expect (pydantic models, frozen), and the cross-block checks of an EDMD scene.

The physics the checks need (volume fraction, fcc lattice, eps_min and v* of the
viscoelastic series) comes from :mod:`gg_taichi.theory`; the top-level :class:`~.spec.Spec`
assembles these blocks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Callable, Literal, Optional

from pydantic import BeforeValidator, Field, model_validator

from ..theory import geometry as _geometry
from ..theory import restitution as _restitution
from ..theory.geometry import PHI_CLOSE_PACKING, LatticeGeometry
from .errors import _fail, _g
from .fields import _Block, _boolean, _check_times, _choice, _Eps, _number, _pow, _trajectory_level

# ----------------------------------------------------------------------------
# constants (documented in experiments/README.md)
# ----------------------------------------------------------------------------

#: random sequential addition jams near 0.38; random placement is refused above this
PHI_RANDOM_MAX = 0.30
#: log-spaced samples when neither ``log_samples`` nor ``times`` is given
DEFAULT_LOG_SAMPLES = 100
#: speed range for the viscoelastic check: v_max = SPEED_RANGE_FACTOR * sqrt(3 T0 / m)
SPEED_RANGE_FACTOR = 6.0
#: eps_min down to -EPS_ROUNDING counts as 0 (c1 = 2 sqrt(c2) exactly, up to rounding)
EPS_ROUNDING = 1e-12

MAX_PARTICLES = 10**8
MAX_LOG_SAMPLES = 100_000
MAX_UNIFORM_POINTS = 10**7


def _overflow_safe(f: Callable[[float, float], float], c1: float, c2: float, overflow: float) -> float:
    """f(c1, c2) of the theory, ``overflow`` where a float power overflows (a message must
    name the problem, not raise)."""
    try:
        return float(f(c1, c2))
    except OverflowError:
        return overflow


def _count(what: str) -> BeforeValidator:
    """A whole number of ``what`` (spheres, walkers) between 1 and MAX_PARTICLES."""
    return _number(
        integer=True,
        ge=1,
        le=MAX_PARTICLES,
        hint=f"use a whole number of {what} between 1 and {MAX_PARTICLES}",
    )


# ----------------------------------------------------------------------------
# EDMD scene
# ----------------------------------------------------------------------------


class System(_Block):
    """N hard spheres of radius a and mass m in a periodic cubic box of side L."""

    n_particles: Annotated[int, _count("spheres")] = Field(
        description="number of spheres N, e.g. n_particles: 1000"
    )
    box_length: Annotated[
        float, _number(gt=0, hint="use the side L of the periodic cubic box, a positive length")
    ] = Field(description="side L of the periodic cubic box, e.g. box_length: 40.0")
    radius: Annotated[
        float, _number(gt=0, hint="use the sphere radius a, a positive length")
    ] = Field(1.0, description="sphere radius a")
    mass: Annotated[float, _number(gt=0, hint="use the sphere mass m, a positive number")] = (
        Field(1.0, description="sphere mass m")
    )


class Restitution(_Block):
    """Normal coefficient of restitution eps (constant, or viscoelastic eps(v_n))."""

    law: Annotated[Literal["constant", "viscoelastic"], _choice("constant", "viscoelastic")] = (
        Field(description="restitution law: constant or viscoelastic")
    )
    value: Optional[_Eps] = Field(None, description="constant eps, e.g. value: 0.8")
    c1: Optional[
        Annotated[float, _number(ge=0, hint="use c1 >= 0 (eps = 1 - c1 v^(1/5) + c2 v^(2/5))")]
    ] = Field(None, description="viscoelastic c1, e.g. c1: 0.2")
    c2: Optional[
        Annotated[float, _number(ge=0, hint="use c2 >= 0 (eps = 1 - c1 v^(1/5) + c2 v^(2/5))")]
    ] = Field(None, description="viscoelastic c2, e.g. c2: 0.024")
    tc: Optional[
        Annotated[float, _number(gt=0, hint="use a positive TC-model time, or omit tc")]
    ] = Field(None, description="TC model time (optional)")
    v_star: Optional[
        Annotated[float, _number(gt=0, hint="use a positive impact speed, or omit v_star")]
    ] = Field(None, description="elastic below this impact speed (optional)")

    @model_validator(mode="after")
    def _law_keys(self) -> "Restitution":
        if self.law == "constant":
            if self.value is None:
                raise _fail(
                    "required with law: constant; add the coefficient of restitution,"
                    " e.g. value: 0.8",
                    "value",
                )
            for k in ("c1", "c2"):
                if getattr(self, k) is not None:
                    raise _fail(
                        "only used with law: viscoelastic; remove it or set law: viscoelastic", k
                    )
        else:
            if self.value is not None:
                raise _fail(
                    "only used with law: constant; remove it (viscoelastic eps comes from c1, c2)"
                    " or set law: constant",
                    "value",
                )
            for k, ex in (("c1", "0.2"), ("c2", "0.024")):
                if getattr(self, k) is None:
                    raise _fail(
                        f"required with law: viscoelastic; add it, e.g. {k}: {ex}"
                        " (eps = 1 - c1 v^(1/5) + c2 v^(2/5))",
                        k,
                    )
            c1, c2 = float(self.c1), float(self.c2)  # type: ignore[arg-type]
            if c2 > 0:
                eps_min = _overflow_safe(_restitution.viscoelastic_eps_min, c1, c2, -math.inf)
                if not eps_min >= -EPS_ROUNDING:
                    v_min = _overflow_safe(_restitution.viscoelastic_v_star, c1, c2, math.inf)
                    raise _fail(
                        f"c1 = {_g(c1)}, c2 = {_g(c2)} give eps_min = 1 - c1^2/(4 c2) ="
                        f" {_g(eps_min)} < 0 at the series minimum v = (c1/(2 c2))^5 ="
                        f" {_g(v_min)}; use c1 <= 2 sqrt(c2) ="
                        f" {_g(2 * math.sqrt(c2))} or c2 >= c1^2/4 = {_g(c1 * c1 / 4)}",
                        "c1",
                    )
        return self


class Initial(_Block):
    """Initial state: Maxwellian velocities at temperature T0, positions placed."""

    temperature: Annotated[
        float, _number(gt=0, hint="use a positive temperature T0 = m<v^2>/3")
    ] = Field(1.0, description="initial granular temperature T0 = m<v^2>/3")
    placement: Annotated[Literal["random", "lattice"], _choice("random", "lattice")] = Field(
        "random", description="random (non-overlapping random sequential addition) or lattice (fcc)"
    )


def _lattice(system: System) -> LatticeGeometry:
    return _geometry.lattice_geometry(system.n_particles, system.box_length, system.radius)


def _phi(system: System) -> float:
    return _geometry.volume_fraction(system.n_particles, system.box_length, system.radius)


def _speed_range(system: System, initial: Initial) -> float:
    return SPEED_RANGE_FACTOR * math.sqrt(3.0 * initial.temperature / system.mass)


def _check_scene(system: System, restitution: Restitution, initial: Initial) -> None:
    """Cross-block checks of an EDMD scene (paths relative to the scene)."""
    length, a, n_part = system.box_length, system.radius, system.n_particles
    if not length > 2.0 * a:
        raise _fail(
            f"{_g(length)} is not larger than a sphere (diameter 2*radius = {_g(2 * a)});"
            f" use box_length > {_g(2 * a)}",
            "system.box_length",
        )
    phi = _phi(system)
    if phi > PHI_CLOSE_PACKING:
        need = length * _pow(phi / PHI_CLOSE_PACKING, 1.0 / 3.0)
        raise _fail(
            f"volume fraction phi = N (4/3) pi a^3 / L^3 = {_g(phi)} exceeds close packing"
            f" {PHI_CLOSE_PACKING:.4f} (impossible); use box_length >= {_g(need)}"
            " or fewer / smaller spheres",
            "system.box_length",
        )
    if initial.placement == "random" and phi > PHI_RANDOM_MAX:
        need = length * _pow(phi / PHI_RANDOM_MAX, 1.0 / 3.0)
        raise _fail(
            f"random placement cannot reach volume fraction {_g(phi)} (random sequential"
            f" addition jams near 0.38; limit {PHI_RANDOM_MAX}); use placement: lattice"
            f" or box_length >= {_g(need)}",
            "initial.placement",
        )
    if initial.placement == "lattice":
        geo = _lattice(system)
        if not geo.fits:
            raise _fail(
                f"{n_part} spheres do not fit the engine's fcc lattice ({geo.fcc_cells}^3 cells,"
                f" {geo.fcc_sites} sites, nearest-neighbour distance {_g(geo.fcc_nn_distance)}"
                f" <= diameter {_g(geo.diameter)}); use box_length > {_g(geo.min_box_length)}"
                " or fewer / smaller spheres",
                "system.box_length",
            )
    if restitution.law == "viscoelastic":
        c1, c2 = float(restitution.c1), float(restitution.c2)  # type: ignore[arg-type]
        if c2 == 0.0 and c1 > 0.0:
            vmax = _speed_range(system, initial)
            eps_at_vmax = 1.0 - c1 * _pow(vmax, 0.2)
            if not eps_at_vmax >= -EPS_ROUNDING:
                raise _fail(
                    f"with c2 = 0, eps(v) = 1 - c1 v^(1/5) is below 0 for v >"
                    f" {_g(_pow(1.0 / c1, 5))}, inside the speed range 6 sqrt(3 T0/m) ="
                    f" {_g(vmax)}; use c1 <= {_g(_pow(vmax, -0.2))} or c2 > 0",
                    "restitution.c1",
                )


class EdmdScene(_Block):
    """An EDMD scene (system / restitution / initial), e.g. under ``sbm.edmd``."""

    system: System = Field(description="the spheres and the box")
    restitution: Restitution = Field(description="the restitution law")
    initial: Initial = Field(default_factory=Initial, description="the initial state")

    @model_validator(mode="before")
    @classmethod
    def _null_initial(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and "initial" in data and data["initial"] is None:
            data = {k: v for k, v in data.items() if k != "initial"}
        return data

    @model_validator(mode="after")
    def _scene(self) -> "EdmdScene":
        _check_scene(self.system, self.restitution, self.initial)
        return self


# ----------------------------------------------------------------------------
# SBM
# ----------------------------------------------------------------------------

_SBM_LAW_PARAMS = ("D0", "tau0", "tau_v0")


class Sbm(_Block):
    """Scaled Brownian motion of independent walkers."""

    n_particles: Annotated[int, _count("walkers")] = Field(
        description="number of independent walkers, e.g. n_particles: 100000"
    )
    law: Annotated[
        Literal["ultraslow", "power", "from_edmd"], _choice("ultraslow", "power", "from_edmd")
    ] = Field(description="diffusivity law: ultraslow, power or from_edmd")
    D0: Optional[Annotated[float, _number(gt=0, hint="use a positive diffusivity D0")]] = Field(
        None, description="initial diffusivity D0, e.g. D0: 2.0"
    )
    tau0: Optional[Annotated[float, _number(gt=0, hint="use a positive time scale tau0")]] = (
        Field(None, description="time scale tau0 of the diffusivity law, e.g. tau0: 25.0")
    )
    tau_v0: Optional[
        Annotated[float, _number(gt=0, hint="use a positive velocity relaxation time tau_v0")]
    ] = Field(None, description="initial velocity relaxation time tau_v0, e.g. tau_v0: 2.0")
    alpha: Optional[
        Annotated[
            float,
            _number(gt=0, lt=2, hint="use an anomalous exponent 0 < alpha < 2 (MSD ~ t^alpha)"),
        ]
    ] = Field(None, description="anomalous exponent alpha of law: power, e.g. alpha: 0.5")
    integrator: Annotated[
        Literal["exact", "midpoint", "euler"], _choice("exact", "midpoint", "euler")
    ] = Field(
        "exact",
        description="exact (the exact transition whatever the step; default), midpoint"
        " (coefficients frozen at each step's midpoint) or euler (Euler-Maruyama)",
    )
    dt: Optional[Annotated[float, _number(gt=0, hint="use a positive (initial) time step")]] = (
        Field(
            None,
            description="optional cap on the (initial) time step, e.g. dt: 0.05; without it the"
            " exact integrator takes one step per output interval (required for midpoint and euler)",
        )
    )
    dt_growth: Annotated[
        float,
        _number(ge=1, hint="use a geometric growth factor >= 1 (1 = constant step)"),
    ] = Field(1.0, description="geometric growth factor >= 1 of the step cap dt")
    edmd: Optional[EdmdScene] = Field(
        None, description="EDMD scene (system/restitution/initial) for law: from_edmd"
    )
    tau_v: Optional[
        Annotated[
            Literal["paper", "enskog-inelastic", "sonine"],
            _choice("paper", "enskog-inelastic", "sonine"),
        ]
    ] = Field(
        None,
        description="law: from_edmd with constant eps: which kinetic-theory tau_v(0) the walkers"
        " get (default sonine, 4/(1+eps)^2 x 3 tau_c/2: what the gas's velocity correlations support)",
    )

    @model_validator(mode="after")
    def _law_keys(self) -> "Sbm":
        if self.dt is None and self.integrator != "exact":
            raise _fail(
                f"required with integrator: {self.integrator} (its error grows with the step);"
                " add a step, e.g. dt: 0.05, or use integrator: exact",
                "dt",
            )
        if self.dt is None and self.dt_growth != 1.0:
            raise _fail(
                "grows the step cap dt, which is not set; add dt (e.g. dt: 0.05) or remove dt_growth",
                "dt_growth",
            )
        if self.tau_v is not None and (
            self.law != "from_edmd" or self.edmd is None or self.edmd.restitution.law != "constant"
        ):
            raise _fail(
                "only used with law: from_edmd of a constant-eps scene (a viscoelastic scene"
                " takes tau_v(0) = 3 tau_c/2); remove it",
                "tau_v",
            )
        if self.law == "from_edmd":
            if self.edmd is None:
                raise _fail(
                    "required with law: from_edmd; add an edmd: block with system,"
                    " restitution and initial",
                    "edmd",
                )
            for k in (*_SBM_LAW_PARAMS, "alpha"):
                if getattr(self, k) is not None:
                    raise _fail(
                        f"not used with law: from_edmd (the SBM parameters are derived from"
                        f" sbm.edmd); remove {k}",
                        k,
                    )
        else:
            if self.edmd is not None:
                raise _fail(
                    f"only used with law: from_edmd; remove it or set law: from_edmd",
                    "edmd",
                )
            examples = {"D0": "2.0", "tau0": "25.0", "tau_v0": "2.0"}
            for k in _SBM_LAW_PARAMS:
                if getattr(self, k) is None:
                    raise _fail(
                        f"required with law: {self.law}; add it, e.g. {k}: {examples[k]}", k
                    )
            if self.law == "power" and self.alpha is None:
                raise _fail("required with law: power; add it, e.g. alpha: 0.5", "alpha")
            if self.law == "ultraslow" and self.alpha is not None:
                raise _fail("only used with law: power; remove it or set law: power", "alpha")
        return self



# ----------------------------------------------------------------------------
# sampling, output, backend, engine, expect
# ----------------------------------------------------------------------------


class Sampling(_Block):
    """Output times: t = 0 plus a log grid (or explicit times), and an optional uniform grid."""

    t_end: Annotated[float, _number(gt=0, hint="use the positive end time of the run")] = Field(
        description="end time of the run, e.g. t_end: 1.0e5"
    )
    log_samples: Optional[
        Annotated[
            int,
            _number(
                integer=True,
                ge=1,
                le=MAX_LOG_SAMPLES,
                hint=f"use a whole number of log-spaced samples between 1 and {MAX_LOG_SAMPLES}",
            ),
        ]
    ] = Field(None, description=f"number of log-spaced times (default {DEFAULT_LOG_SAMPLES})")
    t_min: Optional[
        Annotated[float, _number(gt=0, hint="use a positive first log-spaced time, or omit it")]
    ] = Field(None, description="first log-spaced time (default: see README)")
    times: Optional[Annotated[tuple[float, ...], BeforeValidator(_check_times)]] = Field(
        None, description="explicit output times replacing the log grid"
    )
    uniform_dt: Optional[
        Annotated[float, _number(gt=0, hint="use a positive spacing, or omit uniform_dt")]
    ] = Field(None, description="spacing of the uniform grid (omit: no uniform grid)")
    uniform_t_max: Optional[
        Annotated[float, _number(gt=0, hint="use a positive end of the uniform grid")]
    ] = Field(None, description="end of the uniform grid (default t_end)")

    @model_validator(mode="after")
    def _grid(self) -> "Sampling":
        t_end = self.t_end
        if self.times is not None:
            for k in ("log_samples", "t_min"):
                if getattr(self, k) is not None:
                    raise _fail(
                        f"cannot be combined with sampling.times (explicit times replace the log"
                        f" grid); remove {k} or times",
                        k,
                    )
            if self.times[-1] > t_end:
                raise _fail(
                    f"{_g(self.times[-1])} is after t_end = {_g(t_end)}; use times <= t_end"
                    " or raise t_end",
                    f"times[{len(self.times) - 1}]",
                )
        if self.t_min is not None and not self.t_min < t_end:
            raise _fail(
                f"{_g(self.t_min)} is not below t_end = {_g(t_end)}; use t_min < t_end",
                "t_min",
            )
        if self.uniform_dt is None:
            if self.uniform_t_max is not None:
                raise _fail(
                    "given without uniform_dt; add uniform_dt (the grid spacing) or remove"
                    " uniform_t_max",
                    "uniform_t_max",
                )
        else:
            dt = self.uniform_dt
            t_max = self.uniform_t_max if self.uniform_t_max is not None else t_end
            key = "uniform_t_max" if self.uniform_t_max is not None else "uniform_dt"
            if t_max > t_end:
                raise _fail(
                    f"{_g(t_max)} is after t_end = {_g(t_end)}; use uniform_t_max <= t_end",
                    "uniform_t_max",
                )
            if t_max < dt:
                raise _fail(
                    f"uniform grid end {_g(t_max)} is below its spacing uniform_dt = {_g(dt)};"
                    " use uniform_t_max >= uniform_dt (or a smaller uniform_dt)",
                    key,
                )
            points = t_max / dt
            if not points < MAX_UNIFORM_POINTS:
                raise _fail(
                    f"the uniform grid would have {_g(points)} points (limit"
                    f" {MAX_UNIFORM_POINTS}); use a larger uniform_dt or a smaller uniform_t_max",
                    "uniform_dt",
                )
        return self


class Output(_Block):
    trajectories: Annotated[
        Literal["none", "log", "uniform"], BeforeValidator(_trajectory_level)
    ] = Field("none", description="none: T, MSD, TAMSD and counters only; log: also positions and velocities"
              " on the log grid (the HCS monitor, velocity correlations); uniform: also the positions on the"
              " uniform grid (large: R x n_uniform x N x 3 floats); true = uniform, false = none")
    invariants: Annotated[
        bool,
        _boolean(
            "use true to record per-sample invariants (minimum gap, momentum, compressibility),"
            " false to skip them"
        ),
    ] = Field(False, description="record per-sample invariants in the EDMD dataset")


class Backend(_Block):
    arch: Annotated[
        Literal["auto", "cpu", "cuda", "vulkan", "metal"],
        _choice("auto", "cpu", "cuda", "vulkan", "metal"),
    ] = Field("auto", description="Taichi arch")
    precision: Annotated[Literal["f64", "f32"], _choice("f64", "f32")] = Field(
        "f64", description="floating point precision"
    )


class Engine(_Block):
    """Optional EDMD engine knobs (all off / default unless given)."""

    cell_factor: Annotated[
        float,
        _number(ge=1, hint="use a factor >= 1 (cell side = cell_factor x sphere diameter)"),
    ] = Field(1.0, description="cell-list cell side in sphere diameters (>= 1)")
    max_events_per_particle_per_time: Optional[
        Annotated[
            float,
            _number(gt=0, hint="use a positive event rate (events per particle per unit time)"),
        ]
    ] = Field(None, description="abort the run above this event rate (collapse guard)")



class Expect(_Block):
    """What the spec's author expects of the run: read by the report, never by the engine."""

    stop: Annotated[Literal["none", "collapse"], _choice("none", "collapse")] = Field(
        "none",
        description="collapse: the run is meant to stop for a physical reason (exit 3, a hard case);"
        " its report then passes only if the stop is detected cleanly",
    )
