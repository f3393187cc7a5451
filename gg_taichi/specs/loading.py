"""Loading specs: YAML text (duplicate keys refused), mappings and files become validated
:class:`~.spec.Spec` objects, and a sweep's runs are validated one by one.

Public entry points: :func:`parse_spec`, :func:`load_spec`, :func:`read_spec_text`,
:func:`expand_sweep`. Every problem is a one-line :class:`~.errors.SpecError`.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from typing import Any, Union

import yaml
from pydantic import ValidationError
from pydantic_core import PydanticCustomError

from .errors import _README, SpecError, _kind, _one_line, _show, _to_spec_error
from .spec import _SWEEP_PATHS, Spec
from .sweep import _MISSING, _get_path, _normalize_sweep, _rewrite_for_sweep, _runs, _set_path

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
    except ValueError as exc:  # PyYAML's scanner: an escape out of Unicode's range ("\U00110000"), say
        raise SpecError(f"{source}: YAML error: {_one_line(exc)}; fix the escape in the YAML", source=source) from None


# ----------------------------------------------------------------------------
# validation
# ----------------------------------------------------------------------------


def _validate(data: Any, source: str) -> Spec:
    try:
        return Spec.model_validate(data)
    except ValidationError as exc:
        raise _to_spec_error(exc, source, Spec) from None
    except RecursionError:
        raise SpecError(f"{source}: spec nesting is too deep", source=source) from None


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
        sweep = _normalize_sweep(data["sweep"], _SWEEP_PATHS)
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
