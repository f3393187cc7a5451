"""The top-level spec model :class:`Spec`: blocks by model, cross-block checks, canonical
data and the spec hash.

``Spec`` assembles the blocks of :mod:`.blocks`; its checks across blocks need the
sampling grid (:mod:`.grids`) and Haff's law (:mod:`.derived`, for the f32 guard).
:func:`spec_hash` is the identity of a validated spec: datasets are cached under it.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal, Optional

import numpy as np
import yaml
from pydantic import BaseModel, BeforeValidator, Field, field_validator, model_validator

from .blocks import Backend, EdmdScene, Engine, Expect, Initial, Output, Restitution, Sampling, Sbm, System, _check_scene
from .derived import _haff_ratio, _haff_tau0
from .errors import _fail, _g
from .fields import _Block, _check_name, _choice, _number, _text
from .grids import _n_log, log_times, t_min
from .sweep import _normalize_sweep, sweepable_paths

#: f32 guard: precision f32 is refused for constant eps < 1 when Haff's estimate
#: T(t_end)/T0 = (1 + t_end/tau0)^-2 falls below this.  The predictor squares
#: b = dr.dv ~ sigma v_th, so b^2 ~ sigma^2 T/m leaves the f32 normals (min 1.2e-38)
#: near T/T0 ~ 1e-38 (a = m = T0 = 1); 1e-30 keeps 8 decades of margin for the
#: spread of speeds and impact parameters.  The engine may tune it: the check reads it
#: here (gg_taichi.specs.spec), not from the package's re-export.
F32_MIN_TEMPERATURE_RATIO = 1e-30
#: seeds are non-negative and below this (64-bit keys)
SEED_LIMIT = 2**63

_SCENE_KEYS = ("system", "restitution", "initial")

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
        return _normalize_sweep(v, _SWEEP_PATHS)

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


#: every key path a sweep may vary (for its typo suggestions too)
_SWEEP_PATHS: frozenset[str] = sweepable_paths(Spec)


def _check_f32(spec: "Spec") -> None:
    """precision: f32 is refused where Haff's law cools the gas below F32_MIN_TEMPERATURE_RATIO."""
    tau0 = _haff_tau0(spec)
    if tau0 is None:
        return
    ratio = _haff_ratio(spec.sampling.t_end, tau0)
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
