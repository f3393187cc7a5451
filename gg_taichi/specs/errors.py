"""The spec's error type and its one-line messages.

Every problem with a spec is a :class:`SpecError` whose ``str`` is ONE line,
``<key path>: <what is wrong>; <what to do>``. Validators raise :func:`_fail` (a pydantic
custom error carrying that text); :func:`_to_spec_error` turns pydantic's
``ValidationError`` into a SpecError, suggesting the closest key for an unknown one. The
messages walk the schema through a root model passed in (the :class:`~.spec.Spec`), so
this module imports no other module of the package.
"""

from __future__ import annotations

import difflib
import functools
import numbers
import re
from collections.abc import Mapping
from typing import Any, Optional, get_args

from pydantic import BaseModel, ValidationError
from pydantic_core import PydanticCustomError

#: where every key is documented (named in the messages)
_README = "experiments/README.md"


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
# values in messages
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


# ----------------------------------------------------------------------------
# key paths of the schema (for typo suggestions and sweeps)
# ----------------------------------------------------------------------------


def _submodel(annotation: Any) -> Optional[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _submodel(arg)
        if found is not None:
            return found
    return None


def _all_paths(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Every dotted key path of ``model`` (blocks and their keys), in field order."""
    out = []
    for key, info in model.model_fields.items():
        path = prefix + key
        out.append(path)
        sub = _submodel(info.annotation)
        if sub is not None:
            out.extend(_all_paths(sub, path + "."))
    return out


@functools.lru_cache(maxsize=None)
def _paths_of(root: type[BaseModel]) -> tuple[str, ...]:
    return tuple(_all_paths(root))


def _model_at(parts: list[Any], root: type[BaseModel]) -> Optional[type[BaseModel]]:
    model: Optional[type[BaseModel]] = root
    for part in parts:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return None
        model = _submodel(model.model_fields[part].annotation)
    return model


def _field_at(parts: list[Any], root: type[BaseModel]) -> Any:
    parent = _model_at(parts[:-1], root) if parts else None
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


def _unknown_key_message(parts: list[Any], root: type[BaseModel]) -> str:
    all_paths = _paths_of(root)
    key = str(parts[-1])
    parent_parts = parts[:-1]
    parent = _model_at(parent_parts, root)
    names = list(parent.model_fields) if parent is not None else []
    close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
    if close:
        return f"unknown key; did you mean '{close[0]}'?"
    # a key of another block?
    parent_path = _fmt_path(parent_parts)
    in_sbm_scene = parent_path.startswith("sbm.edmd")
    leaves = [p for p in all_paths if p.rsplit(".", 1)[-1] == key and p != _fmt_path(parts)]
    if not leaves:
        leaf_names = sorted({p.rsplit(".", 1)[-1] for p in all_paths})
        near = difflib.get_close_matches(key, leaf_names, n=1, cutoff=0.75)
        if near:
            leaves = [p for p in all_paths if p.rsplit(".", 1)[-1] == near[0]]
    leaves = [p for p in leaves if p.startswith("sbm.edmd") == in_sbm_scene] or leaves
    leaves = [p for p in leaves if not p.startswith("sweep")]
    if leaves:
        shown = " or ".join(f"'{p}'" for p in leaves[:3])
        return f"unknown key here; did you mean {shown}? (see {_README})"
    valid = ", ".join(names) if names else "see " + _README
    return f"unknown key; valid keys here: {valid}"


def _error_line(err: Mapping[str, Any], root: type[BaseModel]) -> tuple[str, str]:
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
        msg = _unknown_key_message(parts, root)
    elif typ == "invalid_key":
        shown = _fmt_path(parts[:-1], quote=True)
        msg = f"key {_show(inp)} is not a key name; use text keys (see {_README})"
    elif typ == "missing":
        info = _field_at(parts, root)
        what = f" ({info.description})" if info is not None and info.description else ""
        kind = "block" if info is not None and _submodel(info.annotation) else "key"
        msg = f"required {kind} is missing; add it{what}"
    elif typ in ("model_type", "model_attributes_type", "dict_type", "mapping_type") and inp is None:
        info = _field_at(parts, root)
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


def _to_spec_error(exc: ValidationError, source: str, root: type[BaseModel]) -> SpecError:
    """``exc`` (raised validating ``root``) as one SpecError: unknown keys first (a typo
    usually causes a missing key too), every problem kept in ``problems``."""
    errs = exc.errors(include_url=False)
    order = sorted(range(len(errs)), key=lambda i: (errs[i].get("type") != "extra_forbidden", i))
    lines = [_error_line(errs[i], root) for i in order]
    if not lines:  # pragma: no cover - pydantic always reports something
        return SpecError(f"{source}: invalid spec", source=source)
    return SpecError(lines[0][1], path=lines[0][0] or None, source=source, problems=[l for _, l in lines])
