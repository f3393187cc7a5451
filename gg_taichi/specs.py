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
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
import numbers
import os
import re
from collections.abc import Mapping
from typing import Annotated, Any, Literal, NamedTuple, Optional, Union, get_args

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from .theory import geometry as _geometry
from .theory import kinetic as _kinetic
from .theory import restitution as _restitution
from .theory.geometry import LATTICE_MARGIN, PHI_CLOSE_PACKING, LatticeGeometry  # noqa: F401 (public)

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

# ----------------------------------------------------------------------------
# constants (documented in experiments/README.md)
# ----------------------------------------------------------------------------

#: random sequential addition jams near 0.38; random placement is refused above this
PHI_RANDOM_MAX = 0.30
#: log-spaced samples when neither ``log_samples`` nor ``times`` is given
DEFAULT_LOG_SAMPLES = 100
#: the default t_min is at most this fraction of the model's short time scale
T_MIN_SHORT_FRACTION = 1e-2
#: ... and at most this fraction of t_end (so the grid spans >= 5 decades)
T_MIN_T_END_FRACTION = 1e-5
#: speed range for the viscoelastic check: v_max = SPEED_RANGE_FACTOR * sqrt(3 T0 / m)
SPEED_RANGE_FACTOR = 6.0
#: eps_min down to -EPS_ROUNDING counts as 0 (c1 = 2 sqrt(c2) exactly, up to rounding)
EPS_ROUNDING = 1e-12
#: f32 guard: precision f32 is refused for constant eps < 1 when Haff's estimate
#: T(t_end)/T0 = (1 + t_end/tau0)^-2 falls below this.  The predictor squares
#: b = dr.dv ~ sigma v_th, so b^2 ~ sigma^2 T/m leaves the f32 normals (min 1.2e-38)
#: near T/T0 ~ 1e-38 (a = m = T0 = 1); 1e-30 keeps 8 decades of margin for the
#: spread of speeds and impact parameters.  The engine may tune it.
F32_MIN_TEMPERATURE_RATIO = 1e-30

MAX_PARTICLES = 10**8
MAX_LOG_SAMPLES = 100_000
MAX_TIMES = 100_000
MAX_UNIFORM_POINTS = 10**7
MAX_SWEEP_VALUES = 1000
MAX_SWEEP_RUNS = 10_000
MAX_NAME_LENGTH = 200
SEED_LIMIT = 2**63

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=#-]*$")
_README = "experiments/README.md"


# ----------------------------------------------------------------------------
# the error type
# ----------------------------------------------------------------------------


class SpecError(ValueError):
    """A problem with an experiment spec.

    ``str(err)`` is one line, ``<key path>: <problem>; <what to do>`` (or
    ``<source> line N: ...`` for YAML problems).  Attributes:

    * ``path``: the dotted key path (``None`` for file / YAML problems),
    * ``source``: the file name or ``"<string>"``,
    * ``problems``: every one-line problem found (the first is ``str(err)``).
    """

    def __init__(
        self,
        message: str,
        *,
        path: Optional[str] = None,
        source: Optional[str] = None,
        problems: Optional[list[str]] = None,
    ) -> None:
        message = _one_line(message)
        super().__init__(message)
        self.message = message
        self.path = path
        self.source = source
        self.problems = list(problems) if problems else [message]


def _one_line(text: str) -> str:
    return re.sub(r"\s*\n\s*", " ", str(text)).strip()


def _fail(msg: str, sub: Optional[str] = None) -> PydanticCustomError:
    """An error raised inside a validator; ``sub`` extends the key path."""
    ctx: dict[str, Any] = {"m": msg}
    if sub:
        ctx["sub"] = sub
    return PydanticCustomError("spec", "{m}", ctx)


# ----------------------------------------------------------------------------
# value formatting and coercion
# ----------------------------------------------------------------------------


def _show(v: Any, limit: int = 60) -> str:
    """A value as the user would recognise it (YAML-ish), on one short line."""
    if v is None:
        s = "null"
    elif isinstance(v, bool):
        s = "true" if v else "false"
    elif isinstance(v, str):
        s = repr(v)
    elif isinstance(v, numbers.Integral):
        s = str(int(v))
    elif isinstance(v, float):
        s = repr(v)
    else:
        try:
            s = repr(v)
        except Exception:  # pragma: no cover - exotic objects
            s = f"<{type(v).__name__}>"
    s = _one_line(s)
    if len(s) > limit:
        s = s[: limit - 3] + "..."
    return s


def _g(x: float) -> str:
    """A computed number, compactly."""
    if isinstance(x, numbers.Integral) and not isinstance(x, bool):
        return str(int(x))
    return f"{x:.6g}"


def _kind(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, str):
        return "text"
    if isinstance(v, Mapping):
        return "a mapping"
    if isinstance(v, (list, tuple)):
        return "a list"
    if isinstance(v, numbers.Number):
        return "a number"
    return type(v).__name__


def _to_float(v: Any, hint: str) -> float:
    if isinstance(v, (bool, np.bool_)) or v is None:
        raise _fail(f"expected a number, got {_show(v)}; {hint}")
    if isinstance(v, numbers.Real):
        try:
            x = float(v)
        except (OverflowError, ValueError):
            raise _fail(f"{_show(v)} is too large; {hint}") from None
    elif isinstance(v, str):
        try:
            x = float(v.strip())
        except ValueError:
            raise _fail(f"expected a number, got {_show(v)}; {hint}") from None
    else:
        raise _fail(f"expected a number, got {_kind(v)} {_show(v)}; {hint}")
    if not math.isfinite(x):
        raise _fail(f"{_show(v)} is not a finite number; {hint}")
    return x


def _to_int(v: Any, hint: str) -> int:
    if isinstance(v, (bool, np.bool_)) or v is None:
        raise _fail(f"expected a whole number, got {_show(v)}; {hint}")
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, str):
        s = v.strip()
        try:
            return int(s)
        except ValueError:
            pass
        try:
            v = float(s)
        except ValueError:
            raise _fail(f"expected a whole number, got {_show(v)}; {hint}") from None
    if isinstance(v, numbers.Real):
        x = float(v)
        if math.isfinite(x) and x.is_integer():
            return int(x)
        raise _fail(f"expected a whole number, got {_show(v)}; {hint}")
    raise _fail(f"expected a whole number, got {_kind(v)} {_show(v)}; {hint}")


def _number(
    *,
    integer: bool = False,
    gt: Optional[float] = None,
    ge: Optional[float] = None,
    lt: Optional[float] = None,
    le: Optional[float] = None,
    hint: str,
    bounds_text: Optional[str] = None,
) -> BeforeValidator:
    """A BeforeValidator: strict number (no booleans), finite, within bounds."""

    def check(v: Any) -> Union[int, float]:
        x = _to_int(v, hint) if integer else _to_float(v, hint)
        bad = (
            (gt is not None and not x > gt)
            or (ge is not None and not x >= ge)
            or (lt is not None and not x < lt)
            or (le is not None and not x <= le)
        )
        if bad:
            if bounds_text is not None:
                text = bounds_text
            else:
                lo = gt if gt is not None else ge
                hi = lt if lt is not None else le
                if lo is not None and hi is not None:
                    text = (
                        f"is outside {'(' if gt is not None else '['}{_g(lo)}, "
                        f"{_g(hi)}{')' if lt is not None else ']'}"
                    )
                elif gt is not None:
                    text = f"must be > {_g(gt)}"
                elif ge is not None:
                    text = f"must be >= {_g(ge)}"
                elif lt is not None:
                    text = f"must be < {_g(lt)}"
                else:
                    text = f"must be <= {_g(le)}"  # type: ignore[arg-type]
            raise _fail(f"{_show(v)} {text}; {hint}")
        return x

    return BeforeValidator(check)


def _choice(*options: str) -> BeforeValidator:
    listed = " | ".join(options)

    def check(v: Any) -> str:
        if isinstance(v, str) and v in options:
            return v
        close = (
            difflib.get_close_matches(v.strip().lower(), options, n=1, cutoff=0.5)
            if isinstance(v, str)
            else []
        )
        tail = f"did you mean '{close[0]}'?" if close else f"use one of {listed}"
        raise _fail(f"{_show(v)} is not one of {listed}; {tail}")

    return BeforeValidator(check)


def _boolean(hint: str) -> BeforeValidator:
    def check(v: Any) -> bool:
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        raise _fail(f"expected true or false, got {_show(v)}; {hint}")

    return BeforeValidator(check)


def _text(hint: str) -> BeforeValidator:
    def check(v: Any) -> str:
        if isinstance(v, str):
            return v
        raise _fail(f"expected text, got {_kind(v)} {_show(v)}; {hint}")

    return BeforeValidator(check)


def _check_name(v: Any) -> str:
    hint = "use letters, digits and _ . - + = # (e.g. name: fig2-constant-eps)"
    if not isinstance(v, str):
        raise _fail(f"expected text, got {_kind(v)} {_show(v)}; quote it, e.g. name: '{_show(v)}'")
    if not v:
        raise _fail(f"is empty; {hint}")
    if len(v) > MAX_NAME_LENGTH:
        raise _fail(
            f"is {len(v)} characters long (limit {MAX_NAME_LENGTH}); shorten it"
            " (sweep runs append '--key=value' parts)"
        )
    if not _NAME_RE.match(v):
        raise _fail(f"{_show(v)} is not a usable run name; {hint}, starting with a letter or digit")
    return v


# ----------------------------------------------------------------------------
# annotated field types
# ----------------------------------------------------------------------------

_Eps = Annotated[
    float,
    _number(ge=0, le=1, hint="use a value between 0 (perfectly inelastic) and 1 (elastic)"),
]


class _Block(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ----------------------------------------------------------------------------
# EDMD scene
# ----------------------------------------------------------------------------


class System(_Block):
    """N hard spheres of radius a and mass m in a periodic cubic box of side L."""

    n_particles: Annotated[
        int,
        _number(
            integer=True,
            ge=1,
            le=MAX_PARTICLES,
            hint=f"use a whole number of spheres between 1 and {MAX_PARTICLES}",
        ),
    ] = Field(description="number of spheres N, e.g. n_particles: 1000")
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
                eps_min = 1.0 - (c1 * c1) / (4.0 * c2)
                if not eps_min >= -EPS_ROUNDING:
                    raise _fail(
                        f"c1 = {_g(c1)}, c2 = {_g(c2)} give eps_min = 1 - c1^2/(4 c2) ="
                        f" {_g(eps_min)} < 0 at the series minimum v = (c1/(2 c2))^5 ="
                        f" {_g(_pow(c1 / (2 * c2), 5))}; use c1 <= 2 sqrt(c2) ="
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


def _pow(x: float, p: float) -> float:
    try:
        return float(x) ** p
    except OverflowError:
        return math.inf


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


def _haff_tau0(spec: "Spec") -> Optional[float]:
    """Haff time tau0 of an EDMD spec with constant eps < 1 (kinetic theory, with the
    Sonine a2 correction, from the initial Enskog collision time); None otherwise."""
    rest = spec.restitution
    if spec.model != "edmd" or rest is None or rest.law != "constant" or not rest.value < 1.0:
        return None
    from .theory.kinetic import haff_time  # the theory package loads SciPy: only when needed

    return float(haff_time(collision_time(spec), float(rest.value)))  # type: ignore[arg-type]


def haff_temperature_ratio(spec: "Spec") -> Optional[float]:
    """Haff's estimate T(t_end)/T0 = (1 + t_end/tau0)^-2 of an EDMD spec with constant
    eps < 1; None for other specs (elastic, viscoelastic, SBM)."""
    tau0 = _haff_tau0(spec)
    return None if tau0 is None else _pow(1.0 + spec.sampling.t_end / tau0, -2.0)


def _check_f32(spec: "Spec") -> None:
    tau0 = _haff_tau0(spec)
    if tau0 is None:
        return
    ratio = _pow(1.0 + spec.sampling.t_end / tau0, -2.0)
    if ratio >= F32_MIN_TEMPERATURE_RATIO:
        return
    t_max = tau0 * (F32_MIN_TEMPERATURE_RATIO**-0.5 - 1.0)
    raise _fail(
        f"f32 cannot hold this run: Haff's law gives T(t_end)/T0 = (1 + t_end/tau0)^-2 ="
        f" {_g(ratio)} (tau0 = {_g(tau0)}), below {_g(F32_MIN_TEMPERATURE_RATIO)} where the"
        " collision predictor's products of speeds underflow in f32; use precision: f64"
        f" (or sampling.t_end <= {_g(t_max)})",
        "backend.precision",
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

    n_particles: Annotated[
        int,
        _number(
            integer=True,
            ge=1,
            le=MAX_PARTICLES,
            hint=f"use a whole number of walkers between 1 and {MAX_PARTICLES}",
        ),
    ] = Field(description="number of independent walkers, e.g. n_particles: 100000")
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
# sampling, output, backend, engine
# ----------------------------------------------------------------------------


def _check_times(v: Any) -> Any:
    if v is None:
        return None
    hint = "give strictly increasing positive times, e.g. times: [0.1, 1.0, 10.0]"
    if isinstance(v, (str, bytes)) or not isinstance(v, (list, tuple)):
        raise _fail(f"expected a list of times, got {_kind(v)} {_show(v)}; {hint}")
    if not v:
        raise _fail(f"is an empty list; {hint}, or remove times")
    if len(v) > MAX_TIMES:
        raise _fail(f"has {len(v)} entries (limit {MAX_TIMES}); give fewer times")
    out: list[float] = []
    for i, item in enumerate(v):
        try:
            x = _to_float(item, hint)
        except PydanticCustomError as err:
            raise _fail(err.context["m"], f"[{i}]") from None  # type: ignore[index]
        if not x > 0:
            raise _fail(f"{_show(item)} must be > 0 (t = 0 is always sampled); {hint}", f"[{i}]")
        if out and not x > out[-1]:
            raise _fail(
                f"{_show(item)} is not larger than the previous time {_g(out[-1])}; {hint}",
                f"[{i}]",
            )
        out.append(x)
    return tuple(out)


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
        bool, _boolean("use true to keep positions/velocities in the dataset, false to drop them")
    ] = Field(False, description="keep positions/velocities in the dataset")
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


# ----------------------------------------------------------------------------
# sweeps
# ----------------------------------------------------------------------------

_MISSING = object()


def _clean_value(v: Any, where: str) -> Any:
    """A plain YAML/JSON value (None dropped inside mappings), or a SpecError-like problem."""
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real):
        x = float(v)
        if not math.isfinite(x):
            raise _fail(f"{_show(v)} is not a finite number; use a finite value", where)
        return x
    if isinstance(v, Mapping):
        out = {}
        for k, item in v.items():
            if not isinstance(k, str):
                raise _fail(f"mapping key {_show(k)} is not text; use key names", where)
            if item is not None:
                out[k] = _clean_value(item, where)
        return out
    if isinstance(v, (list, tuple)):
        return [_clean_value(item, where) for item in v]
    raise _fail(f"{_kind(v)} {_show(v)} is not a plain YAML value; use numbers, text or lists", where)


def _normalize_sweep(raw: Any) -> Optional[dict[str, list[Any]]]:
    if raw is None:
        return None
    example = "e.g. sweep: {restitution.value: [0.5, 0.9]}"
    if not isinstance(raw, Mapping):
        raise _fail(
            f"expected a mapping of dotted key paths to lists of values, got {_kind(raw)}"
            f" {_show(raw)}; write {example}"
        )
    if not raw:
        raise _fail(f"is empty; add a key path with a list of values ({example}) or remove sweep")
    out: dict[str, list[Any]] = {}
    total = 1
    for key, vals in raw.items():
        if not isinstance(key, str):
            raise _fail(f"key {_show(key)} is not a dotted key path; {example}")
        sub = key
        if key in ("name", "sweep") or key.startswith("sweep."):
            raise _fail(
                "cannot be swept (run names are derived from name and the swept values);"
                " remove it",
                sub,
            )
        if key not in _SWEEP_PATHS:
            close = difflib.get_close_matches(key, sorted(_SWEEP_PATHS), n=1, cutoff=0.6)
            tail = (
                f"did you mean '{close[0]}'?"
                if close
                else f"use a dotted key path of the spec, {example}"
            )
            raise _fail(f"unknown key path; {tail}", sub)
        if isinstance(vals, (str, bytes)) or not isinstance(vals, (list, tuple)):
            raise _fail(
                f"expected a list of values, got {_kind(vals)} {_show(vals)}; write"
                f" {key}: [{_show(vals)}, ...]",
                sub,
            )
        if not vals:
            raise _fail("is an empty list; give at least one value, or remove the key", sub)
        if len(vals) > MAX_SWEEP_VALUES:
            raise _fail(
                f"has {len(vals)} values (limit {MAX_SWEEP_VALUES}); split the sweep", sub
            )
        clean = [_clean_value(v, f"{sub}[{i}]") for i, v in enumerate(vals)]
        for j in range(1, len(clean)):
            for i in range(j):
                if clean[i] == clean[j]:
                    raise _fail(
                        f"{_show(clean[j])} repeats {key}[{i}]; remove the duplicate",
                        f"{sub}[{j}]",
                    )
        for other in out:
            if key.startswith(other + ".") or other.startswith(key + "."):
                raise _fail(f"overlaps sweep.{other}; sweep either a block or its keys", sub)
        out[key] = clean
        total *= len(clean)
    if total > MAX_SWEEP_RUNS:
        raise _fail(
            f"expands to {total} runs (limit {MAX_SWEEP_RUNS}); split it into several specs"
        )
    return out


# ----------------------------------------------------------------------------
# the spec
# ----------------------------------------------------------------------------

_SCENE_KEYS = ("system", "restitution", "initial")


class Expect(_Block):
    """What the spec's author expects of the run: read by the report, never by the engine."""

    stop: Annotated[Literal["none", "collapse"], _choice("none", "collapse")] = Field(
        "none",
        description="collapse: the run is meant to stop for a physical reason (exit 3, a hard case);"
        " its report then passes only if the stop is detected cleanly",
    )


#: top-level keys added after datasets were first written: left out of spec_hash while unset,
#: so that adding them to the schema does not invalidate every cached dataset
_HASH_OMIT_UNSET = ("expect",)


class Spec(_Block):
    """One validated experiment spec (see experiments/README.md for every key)."""

    name: Annotated[str, BeforeValidator(_check_name)] = Field(
        description="run name, e.g. name: fig2-constant-eps"
    )
    description: Optional[
        Annotated[str, _text("use free text, e.g. description: 'Haff law, eps = 0.8'")]
    ] = Field(None, description="free text (not used by the engine)")
    model: Annotated[Literal["edmd", "sbm"], _choice("edmd", "sbm")] = Field(
        "edmd", description="edmd or sbm"
    )
    system: Optional[System] = Field(None, description="the spheres and the box (edmd)")
    restitution: Optional[Restitution] = Field(None, description="the restitution law (edmd)")
    initial: Optional[Initial] = Field(None, description="the initial state (edmd)")
    sbm: Optional[Sbm] = Field(None, description="the SBM block (sbm)")
    sampling: Sampling = Field(description="the output times")
    output: Output = Field(default_factory=Output, description="what the dataset keeps")
    replicas: Annotated[
        int,
        _number(
            integer=True, ge=1, hint="use a whole number of independent replicas >= 1"
        ),
    ] = Field(1, description="independent replicas")
    seed: Annotated[
        int,
        _number(
            integer=True,
            ge=0,
            lt=SEED_LIMIT,
            hint="use a non-negative whole number below 2**63, e.g. seed: 2015",
            bounds_text="is outside [0, 2**63)",
        ),
    ] = Field(description="master seed, e.g. seed: 2015")
    backend: Backend = Field(default_factory=Backend, description="Taichi backend")
    engine: Optional[Engine] = Field(None, description="optional EDMD engine knobs")
    expect: Optional[Expect] = Field(
        None, description="the expected outcome, e.g. expect: {stop: collapse} for a hard case"
    )
    sweep: Optional[dict[str, list[Any]]] = Field(
        None, description="dotted key paths to lists of values (Cartesian product)"
    )

    # -- validation ---------------------------------------------------------

    @model_validator(mode="before")
    @classmethod
    def _model_blocks(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data
        data = dict(data)
        for k in ("output", "backend"):
            if k in data and data[k] is None:
                del data[k]  # an empty block means "all defaults"
        model = data.get("model", "edmd")
        if model == "sbm":
            for k in (*_SCENE_KEYS, "engine"):
                if k in data:
                    where = (
                        "put the EDMD scene under sbm.edmd with sbm.law: from_edmd"
                        if k != "engine"
                        else "the engine block is for model: edmd"
                    )
                    raise _fail(f"not used with model: sbm; remove it ({where})", k)
        elif model == "edmd":
            if "sbm" in data:
                raise _fail("only used with model: sbm; remove it or set model: sbm", "sbm")
            if data.get("initial") is None:
                data["initial"] = {}
        return data

    @field_validator("sweep", mode="before")
    @classmethod
    def _sweep(cls, v: Any) -> Any:
        return _normalize_sweep(v)

    @model_validator(mode="after")
    def _cross(self) -> "Spec":
        if self.model == "edmd":
            if self.system is None:
                raise _fail(
                    "required with model: edmd; add a system: block (n_particles, box_length,"
                    " radius, mass)",
                    "system",
                )
            if self.restitution is None:
                raise _fail(
                    "required with model: edmd; add a restitution: block, e.g."
                    " {law: constant, value: 0.8}",
                    "restitution",
                )
            _check_scene(self.system, self.restitution, self.initial or Initial())
        else:
            if self.sbm is None:
                raise _fail(
                    "required with model: sbm; add an sbm: block (n_particles, law, D0, tau0,"
                    " tau_v0, dt)",
                    "sbm",
                )
            if self.output.invariants:
                raise _fail(
                    "the invariants (minimum gap, momentum, compressibility) are recorded for"
                    " model: edmd only; remove it or set it to false",
                    "output.invariants",
                )
            if self.sbm.dt is not None and self.sbm.dt > self.sampling.t_end:
                raise _fail(
                    f"{_g(self.sbm.dt)} is longer than the run (sampling.t_end ="
                    f" {_g(self.sampling.t_end)}); use dt <= t_end",
                    "sbm.dt",
                )
        if self.sampling.times is None:
            tm = t_min(self)
            key = "sampling.t_min" if self.sampling.t_min is not None else "sampling.t_end"
            if not (math.isfinite(tm) and tm > 0.0):
                raise _fail(
                    f"the default first log time is {_g(tm)}, not a usable positive time;"
                    " set sampling.t_min explicitly",
                    key,
                )
            lt = log_times(self)
            if not bool(np.all(np.diff(lt) > 0)):
                raise _fail(
                    f"{_n_log(self)} log-spaced times between t_min = {_g(tm)} and t_end ="
                    f" {_g(self.sampling.t_end)} are not strictly increasing in floating point;"
                    " use fewer log_samples or a wider range",
                    "sampling.log_samples",
                )
        if self.model == "edmd" and self.backend.precision == "f32":
            _check_f32(self)
        if self.backend.arch == "metal" and self.backend.precision == "f64":
            raise _fail(
                "f64 is not supported by Taichi on metal; use precision: f32 or another arch",
                "backend.precision",
            )
        return self

    # -- conveniences ------------------------------------------------------

    @property
    def scene(self) -> Optional[EdmdScene]:
        """The EDMD scene (top level for edmd, sbm.edmd for sbm from_edmd), else None."""
        if self.model == "edmd":
            return EdmdScene.model_construct(
                system=self.system, restitution=self.restitution, initial=self.initial
            )
        return self.sbm.edmd if self.sbm is not None else None

    def to_dict(self) -> dict[str, Any]:
        """Plain data, with unset optional keys (None) left out: what to_yaml writes."""
        return _plain(self)

    def to_yaml(self) -> str:
        """YAML text that parse_spec turns back into an equal Spec (same spec_hash)."""
        data = self.to_dict()
        # PyYAML writes U+0085 (NEL) raw with allow_unicode and reads it back as a line
        # break: escape everything in that (rare) case
        plain = "\x85" not in json.dumps(data, ensure_ascii=False)
        return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, allow_unicode=plain)


def _plain(m: BaseModel) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in type(m).model_fields:
        v = getattr(m, key)
        if v is None:
            continue
        out[key] = _plain(v) if isinstance(v, BaseModel) else _jsonable(v)
    return out


def _jsonable(v: Any) -> Any:
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, Mapping):
        return {k: _jsonable(x) for k, x in v.items()}
    return v


# key paths (for typo suggestions and sweeps) -----------------------------


def _submodel(annotation: Any) -> Optional[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _submodel(arg)
        if found is not None:
            return found
    return None


def _all_paths(model: type[BaseModel], prefix: str = "") -> list[str]:
    out = []
    for key, info in model.model_fields.items():
        path = prefix + key
        out.append(path)
        sub = _submodel(info.annotation)
        if sub is not None:
            out.extend(_all_paths(sub, path + "."))
    return out


_ALL_PATHS: list[str] = _all_paths(Spec)
_SWEEP_PATHS: frozenset[str] = frozenset(
    p for p in _ALL_PATHS if p not in ("name", "sweep") and not p.startswith("sweep.")
)


def _model_at(parts: list[Any]) -> Optional[type[BaseModel]]:
    model: Optional[type[BaseModel]] = Spec
    for part in parts:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return None
        model = _submodel(model.model_fields[part].annotation)
    return model


def _field_at(parts: list[Any]) -> Any:
    parent = _model_at(parts[:-1]) if parts else None
    if parent is None or not isinstance(parts[-1], str):
        return None
    return parent.model_fields.get(parts[-1])


# ----------------------------------------------------------------------------
# pydantic errors -> one line
# ----------------------------------------------------------------------------


_PLAIN_KEY = re.compile(r"^[A-Za-z0-9_]+$")


def _fmt_path(parts: list[Any], quote: bool = False) -> str:
    """Dotted path; with quote, keys that are not plain names show as ['key']."""
    out = ""
    for p in parts:
        if isinstance(p, int) and not isinstance(p, bool):
            out += f"[{p}]"
            continue
        s = str(p)
        if quote and not _PLAIN_KEY.match(s):
            out += f"[{_show(s, 40)}]"
        else:
            out += s if (not out or s.startswith("[")) else "." + s
    return out


def _unknown_key_message(parts: list[Any]) -> str:
    key = str(parts[-1])
    parent_parts = parts[:-1]
    parent = _model_at(parent_parts)
    names = list(parent.model_fields) if parent is not None else []
    close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
    if close:
        return f"unknown key; did you mean '{close[0]}'?"
    # a key of another block?
    parent_path = _fmt_path(parent_parts)
    in_sbm_scene = parent_path.startswith("sbm.edmd")
    leaves = [p for p in _ALL_PATHS if p.rsplit(".", 1)[-1] == key and p != _fmt_path(parts)]
    if not leaves:
        leaf_names = sorted({p.rsplit(".", 1)[-1] for p in _ALL_PATHS})
        near = difflib.get_close_matches(key, leaf_names, n=1, cutoff=0.75)
        if near:
            leaves = [p for p in _ALL_PATHS if p.rsplit(".", 1)[-1] == near[0]]
    leaves = [p for p in leaves if p.startswith("sbm.edmd") == in_sbm_scene] or leaves
    leaves = [p for p in leaves if not p.startswith("sweep")]
    if leaves:
        shown = " or ".join(f"'{p}'" for p in leaves[:3])
        return f"unknown key here; did you mean {shown}? (see {_README})"
    valid = ", ".join(names) if names else "see " + _README
    return f"unknown key; valid keys here: {valid}"


def _error_line(err: Mapping[str, Any]) -> tuple[str, str]:
    parts = list(err.get("loc", ()))
    shown = _fmt_path(parts, quote=True)
    typ = err.get("type", "")
    ctx = err.get("ctx") or {}
    inp = err.get("input")
    if typ == "spec":
        sub = ctx.get("sub")
        if sub:
            parts.append(sub)
            shown = _fmt_path([shown, sub]) if shown else sub
        msg = str(ctx.get("m", err.get("msg", "")))
    elif typ == "extra_forbidden":
        msg = _unknown_key_message(parts)
    elif typ == "invalid_key":
        shown = _fmt_path(parts[:-1], quote=True)
        msg = f"key {_show(inp)} is not a key name; use text keys (see {_README})"
    elif typ == "missing":
        info = _field_at(parts)
        what = f" ({info.description})" if info is not None and info.description else ""
        kind = "block" if info is not None and _submodel(info.annotation) else "key"
        msg = f"required {kind} is missing; add it{what}"
    elif typ in ("model_type", "model_attributes_type", "dict_type", "mapping_type") and inp is None:
        info = _field_at(parts)
        what = f" ({info.description})" if info is not None and info.description else ""
        msg = f"the block is empty (null); add its keys indented below it{what}"
    elif typ in ("model_type", "model_attributes_type", "dict_type", "mapping_type"):
        msg = (
            f"expected a block of keys (a mapping), got {_kind(inp)} {_show(inp)};"
            " write the block's keys indented below it, one 'key: value' per line"
        )
    elif typ in ("string_type", "str_type"):
        msg = f"expected text, got {_kind(inp)} {_show(inp)}; quote it"
    else:
        msg = f"{err.get('msg', 'invalid value')} (got {_show(inp)}); see {_README}"
    return shown, _one_line(f"{shown}: {msg}" if shown else msg)


def _to_spec_error(exc: ValidationError, source: str) -> SpecError:
    errs = exc.errors(include_url=False)
    order = sorted(range(len(errs)), key=lambda i: (errs[i].get("type") != "extra_forbidden", i))
    lines = [_error_line(errs[i]) for i in order]
    if not lines:  # pragma: no cover - pydantic always reports something
        return SpecError(f"{source}: invalid spec", source=source)
    return SpecError(lines[0][1], path=lines[0][0] or None, source=source, problems=[l for _, l in lines])


# ----------------------------------------------------------------------------
# YAML
# ----------------------------------------------------------------------------


class _DuplicateKey(yaml.MarkedYAMLError):
    pass


class _Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys.

    PyYAML reads ``1e5`` / ``1.0e5`` (YAML 1.2 floats) as text; the number validators
    accept numeric text, so they work as numbers while text keys keep them as text.
    """

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:  # type: ignore[override]
        if isinstance(node, yaml.MappingNode):
            seen: set[tuple[str, str]] = set()
            for key_node, _ in node.value:
                if isinstance(key_node, yaml.ScalarNode):
                    ident = (key_node.tag, key_node.value)
                    if ident in seen:
                        raise _DuplicateKey(
                            None, None, f"duplicate key '{key_node.value}'", key_node.start_mark
                        )
                    seen.add(ident)
        return super().construct_mapping(node, deep=deep)




def _load_yaml(text: str, source: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except _DuplicateKey as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark is not None else "?"
        raise SpecError(
            f"{source} line {line}: {exc.problem}; remove one of them", source=source
        ) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        what = exc.problem or exc.context or "invalid YAML"
        if exc.context and exc.problem:
            what = f"{exc.problem} ({exc.context})"
        where = f" line {mark.line + 1}" if mark is not None else ""
        col = f" at column {mark.column + 1}" if mark is not None else ""
        raise SpecError(
            f"{source}{where}: YAML syntax error: {what}{col}; fix the YAML there",
            source=source,
        ) from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{source}: YAML error: {_one_line(exc)}; fix the YAML", source=source) from None
    except RecursionError:
        raise SpecError(f"{source}: YAML nesting is too deep", source=source) from None


# ----------------------------------------------------------------------------
# public entry points
# ----------------------------------------------------------------------------


def _validate(data: Any, source: str) -> Spec:
    try:
        return Spec.model_validate(data)
    except ValidationError as exc:
        raise _to_spec_error(exc, source) from None
    except RecursionError:
        raise SpecError(f"{source}: spec nesting is too deep", source=source) from None


def _get_path(data: Any, path: str) -> Any:
    cur = data
    for part in path.split("."):
        if not isinstance(cur, Mapping) or part not in cur or cur[part] is None:
            return _MISSING
        cur = cur[part]
    return cur


def _set_path(data: dict[str, Any], path: str, value: Any) -> None:
    parts = path.split(".")
    cur = data
    for part in parts[:-1]:
        nxt = cur.get(part)
        if nxt is None:
            nxt = {}
        elif not isinstance(nxt, Mapping):
            return  # the spec's own validation reports the broken block
        nxt = dict(nxt)
        cur[part] = nxt
        cur = nxt
    cur[parts[-1]] = value


def _name_part(key: str, value: Any, index: int) -> str:
    if value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (int, float, str)):
        text = repr(value) if isinstance(value, float) else str(value)
    else:
        text = f"#{index}"
    return f"--{key}={text}"


def _runs(base: Mapping[str, Any], sweep: dict[str, list[Any]]) -> list[tuple[str, dict[str, Any], tuple[int, ...]]]:
    keys = list(sweep)
    body = {k: v for k, v in base.items() if k != "sweep"}
    out = []
    for idx in itertools.product(*(range(len(sweep[k])) for k in keys)):
        run = copy.deepcopy(body)
        name = str(body.get("name", ""))
        for k, i in zip(keys, idx):
            value = copy.deepcopy(sweep[k][i])
            _set_path(run, k, value)
            name += _name_part(k, value, i)
        run["name"] = name
        out.append((name, run, idx))
    return out


def _rewrite_for_sweep(
    err: SpecError, sweep: Mapping[str, list[Any]], idx: tuple[int, ...], source: str
) -> Optional[SpecError]:
    """An error at (or inside) a swept key, re-addressed to the sweep value that caused it."""
    path = err.path or ""
    for key, i in zip(sweep, idx):
        if path == key or path.startswith(key + ".") or path.startswith(key + "["):
            new_path = f"sweep.{key}[{i}]"
            tail = err.message[len(path) + 2 :] if err.message.startswith(path + ": ") else err.message
            if path != key:
                tail = f"{path}: {tail}"
            return SpecError(f"{new_path}: {tail}", path=new_path, source=source)
    return None


def _validate_run(
    run: dict[str, Any],
    name: str,
    idx: tuple[int, ...],
    sweep: Mapping[str, list[Any]],
    source: str,
) -> Spec:
    try:
        return _validate(run, source)
    except SpecError as err:
        new = _rewrite_for_sweep(err, sweep, idx, source)
        if new is None:
            new = SpecError(f"{err.message} (in sweep run '{name}')", path=err.path, source=source)
        raise new from None


def _input_mapping(obj: Any, source: str) -> dict[str, Any]:
    if isinstance(obj, Spec):
        return obj.to_dict()
    if isinstance(obj, (bytes, bytearray)):
        try:
            obj = bytes(obj).decode("utf-8")
        except UnicodeDecodeError:
            raise SpecError(f"{source}: not UTF-8 text", source=source) from None
    if isinstance(obj, str):
        data = _load_yaml(obj, source)
    else:
        data = obj
    if data is None:
        raise SpecError(
            f"{source}: the spec is empty; write at least name, sampling and seed"
            f" (see {_README})",
            source=source,
        )
    if not isinstance(data, Mapping):
        hint = (
            "; to read a file use load_spec(path)"
            if isinstance(obj, str) and isinstance(data, str)
            else ""
        )
        raise SpecError(
            f"{source}: the top level must be a mapping of keys (name: ..., model: ...), got"
            f" {_kind(data)} {_show(data)}{hint}",
            source=source,
        )
    return dict(data)


def parse_spec(mapping_or_yaml_text: Any, source: str = "<string>") -> Spec:
    """Validate a spec given as YAML text or a mapping; raise SpecError (one line) if invalid.

    With a ``sweep:`` block every expanded run is validated too.  A swept key
    that the base spec leaves out takes the sweep's first value in the base.
    """
    data = _input_mapping(mapping_or_yaml_text, source)
    if data.get("sweep") is None:
        return _validate(data, source)
    try:
        sweep = _normalize_sweep(data["sweep"])
    except PydanticCustomError as err:
        ctx = err.context or {}
        path = "sweep" + (f".{ctx['sub']}" if ctx.get("sub") else "")
        raise SpecError(f"{path}: {ctx.get('m', err.message())}", path=path, source=source) from None
    assert sweep is not None
    base = copy.deepcopy({k: v for k, v in data.items() if k != "sweep"})
    filled = []
    for key, values in sweep.items():
        if _get_path(base, key) is _MISSING:
            _set_path(base, key, copy.deepcopy(values[0]))
            filled.append(key)
    base["sweep"] = sweep
    # the base spec first (a swept key it lacked reports as the sweep's first value) ...
    try:
        spec = _validate(base, source)
    except SpecError as err:
        new = _rewrite_for_sweep(err, {k: sweep[k] for k in filled}, (0,) * len(filled), source)
        raise (new or err) from None
    # ... then every run
    names: set[str] = set()
    for name, run, idx in _runs(spec.to_dict(), sweep):
        if name in names:
            raise SpecError(
                f"sweep: two runs get the same name '{name}'; make the swept values distinct",
                path="sweep",
                source=source,
            )
        names.add(name)
        _validate_run(run, name, idx, sweep, source)
    return spec


def read_spec_text(path: Union[str, os.PathLike[str]], error: type = None, what: str = "a spec file") -> str:
    """The UTF-8 text of a spec file, or ``error`` (default :class:`SpecError`, one line)
    naming the file and what is wrong (missing, a folder, unreadable, not UTF-8)."""
    error = error or SpecError
    source = os.fspath(path)
    try:
        with open(source, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise error(f"{source}: no such file", source=source) from None
    except IsADirectoryError:
        raise error(f"{source}: is a directory, not {what}", source=source) from None
    except PermissionError:
        raise error(f"{source}: permission denied", source=source) from None
    except OSError as exc:
        raise error(f"{source}: cannot read ({exc.strerror})", source=source) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{source}: not UTF-8 text; save the spec as UTF-8", source=source) from None


def load_spec(path: Union[str, os.PathLike[str]]) -> Spec:
    """Read and validate a YAML spec file; raise SpecError (one line) if unusable."""
    return parse_spec(read_spec_text(path), source=os.fspath(path))


def expand_sweep(spec: Spec) -> list[Spec]:
    """The runs of a spec: ``[spec]`` without a sweep, else one validated Spec per point
    of the Cartesian product (last key varies fastest), named
    ``<name>--<key>=<value>[--<key>=<value>...]`` and without a sweep block."""
    if spec.sweep is None:
        return [spec]
    return [
        _validate_run(run, name, idx, spec.sweep, "<sweep>")
        for name, run, idx in _runs(spec.to_dict(), spec.sweep)
    ]


def spec_hash(spec: Spec) -> str:
    """sha256 (hex) of the canonical JSON of the whole validated spec (defaults filled in,
    unset optional keys as null, keys sorted; only the later keys of ``_HASH_OMIT_UNSET`` are
    left out while unset)."""
    data = spec.model_dump(mode="json")
    for key in _HASH_OMIT_UNSET:
        if data.get(key) is None:
            data.pop(key, None)
    payload = json.dumps(
        data,
        sort_keys=True,
        separators=(",", ":"),
        ensure_ascii=True,
        allow_nan=False,
    )
    return hashlib.sha256(payload.encode("ascii")).hexdigest()


# ----------------------------------------------------------------------------
# derived quantities
# ----------------------------------------------------------------------------


def _system_of(obj: Union[Spec, EdmdScene, System]) -> System:
    if isinstance(obj, System):
        return obj
    if isinstance(obj, EdmdScene):
        return obj.system
    scene = obj.scene
    if scene is None:
        raise ValueError(f"spec '{obj.name}' has no EDMD system (model: sbm, law: {obj.sbm.law})")  # type: ignore[union-attr]
    return scene.system


def volume_fraction(spec: Union[Spec, EdmdScene, System]) -> float:
    """phi = N (4/3) pi a^3 / L^3 of the EDMD system (top level, or sbm.edmd)."""
    return _phi(_system_of(spec))


def lattice_geometry(spec: Union[Spec, EdmdScene, System]) -> LatticeGeometry:
    """fcc (used by the engine) and simple cubic lattice numbers for the system."""
    return _lattice(_system_of(spec))


def _scene_initial(obj: Union[Spec, EdmdScene]) -> Initial:
    scene = obj if isinstance(obj, EdmdScene) else obj.scene
    if scene is None:
        raise ValueError("this spec has no EDMD scene")
    return scene.initial or Initial()


def collision_time(spec: Union[Spec, EdmdScene]) -> float:
    """Initial Enskog mean time between collisions of a sphere (``theory.kinetic.collision_time``
    at the scene's T0)."""
    system = _system_of(spec)
    return float(_kinetic.collision_time(system.n_particles, system.box_length, system.radius,
                                         system.mass, _scene_initial(spec).temperature))


def speed_range(spec: Union[Spec, EdmdScene]) -> float:
    """Speed range of the viscoelastic check, v_max = 6 sqrt(3 T0 / m)."""
    return _speed_range(_system_of(spec), _scene_initial(spec))


def _short_time(spec: Spec) -> float:
    if spec.model == "sbm" and spec.sbm is not None and spec.sbm.law != "from_edmd":
        return float(spec.sbm.tau_v0)  # type: ignore[arg-type]
    return collision_time(spec)


def _n_log(spec: Spec) -> int:
    n = spec.sampling.log_samples
    return DEFAULT_LOG_SAMPLES if n is None else n


def t_min(spec: Spec) -> float:
    """First log-spaced time: sampling.t_min, else min(tau / 100, t_end * 1e-5) with tau
    the model's short time (EDMD: initial Enskog collision time; SBM: tau_v0; SBM
    from_edmd: the collision time of sbm.edmd)."""
    if spec.sampling.t_min is not None:
        return spec.sampling.t_min
    return min(T_MIN_SHORT_FRACTION * _short_time(spec), T_MIN_T_END_FRACTION * spec.sampling.t_end)


def log_times(spec: Spec) -> np.ndarray:
    """Output times for T, MSD, VACF: 0, then sampling.times if given, else log_samples
    log-spaced times from t_min(spec) to t_end (just t_end when log_samples == 1)."""
    if spec.sampling.times is not None:
        return np.concatenate([[0.0], np.asarray(spec.sampling.times, dtype=np.float64)])
    n = _n_log(spec)
    t_end = spec.sampling.t_end
    if n == 1:
        return np.array([0.0, t_end])
    grid = np.geomspace(t_min(spec), t_end, n)
    grid[-1] = t_end
    return np.concatenate([[0.0], grid])


def uniform_times(spec: Spec) -> Optional[np.ndarray]:
    """The uniform grid k * uniform_dt, k = 0 .. floor(uniform_t_max / uniform_dt) (t_max
    defaults to t_end), or None without uniform_dt."""
    s = spec.sampling
    if s.uniform_dt is None:
        return None
    t_max = s.uniform_t_max if s.uniform_t_max is not None else s.t_end
    k = int(math.floor(t_max / s.uniform_dt * (1.0 + 1e-12)))
    return s.uniform_dt * np.arange(k + 1, dtype=np.float64)


def restitution_coefficient(restitution: Restitution, v_n: Any) -> np.ndarray:
    """Reference eps(v_n) of a restitution block for impact speeds v_n >= 0
    (``theory.restitution.restitution_coefficient``; tc depends on collision history and is
    not applied here)."""
    r = restitution
    return _restitution.restitution_coefficient(v_n, r.law, value=r.value, c1=r.c1, c2=r.c2, v_star=r.v_star)
