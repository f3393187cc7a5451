"""What every study shares: the study spec, its scene, one-line errors and the dataset schema.

A study spec is a YAML file (``experiments/studies/*.yaml``) whose top-level key ``study``
names the study; ``scene`` is the experiment spec it runs (a path relative to the study
file, or the spec inline) and ``set`` overrides keys of that scene by dotted path::

    study: edmd-ensemble-error
    scene: ../fig2-constant-eps.yaml
    set: {sampling.t_end: 3.0e4, output.trajectories: false}
    n_particles: [250, 500, 1000]
    replicas: [2, 4, 8]

Every study writes one netCDF dataset over a ``point`` dimension whose coordinate is a
readable label (``"N=1000 x 4 replicas"``), with ``wall_s`` (cost), ``err_<q>`` and, where
meaningful, ``floor_<q>`` (the statistical floor of that error), and the attributes
``study``, ``spec`` (the study spec as YAML, its scene resolved inline), ``spec_hash``,
``title``, ``comment`` (what is measured, how the error is defined), ``default`` (the
label of the point the default specs use; also a variable ``default``, 1 at that point)
and provenance.
"""

from __future__ import annotations

import copy
import datetime as _dt
import difflib
import hashlib
import json
import os
import platform
from pathlib import Path
from typing import Any, ClassVar, Optional, Union

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .. import specs
from ..specs.sweep import PathError, set_path
from ..files import atomic_output

README = "experiments/studies/README.md"


class StudyError(specs.SpecError):
    """A study spec or a study run that cannot go on; ``str`` is one line (key, problem, fix)."""


class StudySpec(BaseModel):
    """Keys every study spec has."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    needs_scene: ClassVar[bool] = True  # False: the study can run without a scene

    study: str = Field(description="which study (see STUDIES)")
    name: Optional[str] = Field(None, description="dataset title name (default: the study)")
    description: Optional[str] = None
    scene: Union[str, dict, None] = Field(None, description="experiment spec: path or inline mapping")
    set: dict[str, Any] = Field(default_factory=dict, description="dotted-path overrides of the scene")

    @property
    def title_name(self) -> str:
        return self.name or self.study


# ------------------------------------------------------------------ reading
def read_yaml(path) -> dict:
    """The top-level mapping of a YAML file, or StudyError (one line)."""
    source = os.fspath(path)
    text = specs.read_spec_text(source, StudyError, "a study spec")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise StudyError(f"{source}{where}: YAML syntax error: {problem}; fix the YAML there",
                         source=source) from None
    if not isinstance(data, dict):
        raise StudyError(f"{source}: the top level must be a mapping of keys (study: ..., scene: ...)",
                         source=source)
    return data


def validate(model: type[BaseModel], data: dict, source: str):
    """``model(**data)`` with the first problem as a one-line StudyError."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()  # unknown keys first: a typo causes a missing key too
        err = sorted(errors, key=lambda e: e["type"] != "extra_forbidden")[0]
        loc = [str(p) for p in err["loc"]]
        path = ".".join(loc) or "(top level)"
        if err["type"] == "extra_forbidden":
            known = _keys_at(model, loc[:-1])
            near = difflib.get_close_matches(loc[-1], known, n=1)
            hint = f"did you mean '{near[0]}'?" if near else f"known keys: {', '.join(sorted(known))}"
            msg = f"unknown key; {hint}"
        elif err["type"] == "missing":
            msg = "required key is missing; add it"
        else:
            msg = f"{err['msg']} (got {str(err.get('input'))[:60]!r})"
        raise StudyError(f"{source}: {path}: {msg} (see {README})", path=path, source=source) from None


def _keys_at(model, loc) -> list[str]:
    cur = model
    for part in loc:
        field = getattr(cur, "model_fields", {}).get(part)
        if field is None:
            break
        ann = field.annotation
        for arg in getattr(ann, "__args__", ()) or ():
            if isinstance(arg, type) and issubclass(arg, BaseModel):
                ann = arg
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            cur = ann
    return list(getattr(cur, "model_fields", {}))


def _set_path(data: dict, path: str, value: Any, source: str) -> None:
    try:
        set_path(data, path, copy.deepcopy(value))
    except PathError as exc:
        raise StudyError(f"{source}: set.{path}: '{exc.prefix}' is not a block of the "
                         "scene; give a dotted path to a key, e.g. sampling.t_end", source=source) from None


def scene_with(base: dict, overrides: dict, source: str, where: str = "scene") -> specs.Spec:
    """``base`` (a spec mapping) with dotted-path ``overrides``, validated as an experiment spec."""
    data = copy.deepcopy(base)
    for key, value in overrides.items():
        _set_path(data, str(key), value, source)
    try:
        return specs.parse_spec(data, source=f"{source} {where}")
    except specs.SpecError as exc:
        raise StudyError(f"{source}: {where}: {exc.message if hasattr(exc, 'message') else exc}",
                         path=getattr(exc, "path", None), source=source) from None


def resolve_scene(study: StudySpec, base_dir: Path, source: str) -> specs.Spec:
    """The study's scene (a file relative to the study file, or inline) with ``set`` applied."""
    if study.scene is None:
        raise StudyError(f"{source}: scene: required key is missing; give the experiment spec this "
                         f"study runs (a path such as ../fig2-constant-eps.yaml, or the spec inline)",
                         path="scene", source=source)
    if isinstance(study.scene, str):
        path = Path(study.scene)
        if not path.is_absolute():
            path = base_dir / path
        try:
            base = specs.load_spec(path).to_dict()
        except specs.SpecError as exc:
            raise StudyError(f"{source}: scene: {exc}", path="scene", source=source) from None
    else:
        base = dict(study.scene)
    return scene_with(base, study.set, source)


def canonical(study: StudySpec, scene: Optional[specs.Spec], **extra) -> tuple[str, str]:
    """(YAML, sha256) of the study with its scene resolved inline (``set`` applied, dropped).

    Re-running the YAML gives the same study and the same hash, whether the scene came from
    a file or inline.
    """
    doc = study.model_dump(mode="json", exclude_none=True)
    doc.pop("set", None)
    if scene is not None:
        doc["scene"] = scene.to_dict()
    doc.update(extra)
    blob = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)
    return yaml.safe_dump(doc, sort_keys=False), hashlib.sha256(blob.encode()).hexdigest()


# ------------------------------------------------------------------ dataset
def write_dataset(out, *, study: str, spec_yaml: str, spec_hash: str, title: str, comment: str,
                  default: str, labels: list[str], coords: dict, data: dict,
                  attrs: Optional[dict] = None) -> Path:
    """The study dataset over ``point`` (atomically: temporary file, then rename).

    ``coords`` and ``data``: name -> (values over the points, units, long_name).
    """
    import xarray as xr

    from .. import __version__, backend
    from ..harness.dataset import git_commit

    if default not in labels:
        default_note = f"{default} (not among the points)"
    else:
        default_note = default
    ds = xr.Dataset(coords={"point": ("point", np.asarray(labels, dtype=object))})
    ds["point"].attrs.update(long_name="study point", units="1")
    for name, (values, units, long_name) in coords.items():
        ds = ds.assign_coords({name: ("point", np.asarray(values))})
        ds[name].attrs.update(units=units, long_name=long_name)
    for name, (values, units, long_name) in data.items():
        arr = np.asarray(values)
        ds[name] = ("point", arr.astype(float) if arr.dtype.kind in "biuf" else arr.astype(object))
        ds[name].attrs.update(units=units, long_name=long_name)
    ds["default"] = ("point", np.array([lab == default for lab in labels], dtype=np.int8))
    ds["default"].attrs.update(units="1", long_name="1 at the point the default specs use")
    info = backend.current()
    ds.attrs.update({
        "study": study, "title": title, "comment": comment, "default": default_note,
        "spec": spec_yaml, "spec_hash": spec_hash, "Conventions": "CF-1.10",
        "source": f"gg_taichi {__version__}", "git_commit": git_commit(),
        "taichi_version": info.taichi_version if info is not None else "",
        "host": platform.node(),
        "history": f"{_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')} gg-taichi study",
        **(attrs or {})})
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(out) as tmp:
        ds.to_netcdf(tmp)
    return out


def units_of(name: str) -> str:
    return "s" if name.endswith("_s") else "1"


def check_output(out, inputs=()) -> None:
    """Refuse (one line) a dataset path that cannot be written, before a study runs: a folder,
    one of the ``inputs`` (the study spec), or an existing file that is not an earlier study
    dataset (:func:`gg_taichi.files.check_outputs`)."""
    from ..files import OutputError, check_outputs

    out = Path(out)
    if out.is_dir():
        raise StudyError(f"{out}: is a folder; give a dataset file path, e.g. -o {out / 'study.nc'}")
    try:
        check_outputs([("-o", out, "study")], inputs)
    except OutputError as exc:
        raise StudyError(str(exc)) from None
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StudyError(f"{out}: cannot create the folder {out.parent} ({exc.strerror}); "
                         "choose another -o path") from None
    if not os.access(out.parent, os.W_OK):
        raise StudyError(f"{out}: the folder {out.parent} is not writable; choose another -o path")
