"""Sweeps: the ``sweep:`` block's normalisation, its runs (Cartesian product, names) and
dotted key paths into plain spec data.

``sweep: {restitution.value: [0.5, 0.9], seed: [1, 2]}`` expands to one run per point of
the product (last key fastest), named ``<name>--<key>=<value>...``. This module works on
plain data; :mod:`.loading` validates each run as a :class:`~.spec.Spec`.
"""

from __future__ import annotations

import copy
import difflib
import itertools
import math
import numbers
from collections.abc import Mapping
from typing import Any, Optional

import numpy as np
from pydantic import BaseModel

from .errors import SpecError, _fail, _kind, _paths_of, _show

#: most values of one swept key
MAX_SWEEP_VALUES = 1000
#: most runs of one sweep (the product of the value counts)
MAX_SWEEP_RUNS = 10_000

#: what _get_path returns for a key path the data leaves out (or sets to null)
_MISSING = object()


def sweepable_paths(root: type[BaseModel]) -> frozenset[str]:
    """The key paths of ``root`` a sweep may vary: all but ``name`` and ``sweep`` itself."""
    return frozenset(
        p for p in _paths_of(root) if p not in ("name", "sweep") and not p.startswith("sweep.")
    )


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


def _normalize_sweep(raw: Any, paths: frozenset[str]) -> Optional[dict[str, list[Any]]]:
    """The sweep block as ``{key path: [plain values]}``, or a one-line ``_fail``; ``paths``
    are the sweepable key paths of the schema (:func:`sweepable_paths`)."""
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
        if key not in paths:
            close = difflib.get_close_matches(key, sorted(paths), n=1, cutoff=0.6)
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
# dotted key paths into plain data
# ----------------------------------------------------------------------------


class PathError(ValueError):
    """A dotted key path runs through a value that is not a block (a mapping).

    ``path`` is the whole dotted path, ``prefix`` the leading part whose value is not a
    mapping (e.g. ``sampling`` in ``sampling.t_end`` when ``sampling: 5``).
    """

    def __init__(self, path: str, prefix: str) -> None:
        super().__init__(f"{path}: '{prefix}' is not a block")
        self.path = path
        self.prefix = prefix


def _get_path(data: Any, path: str) -> Any:
    cur = data
    for part in path.split("."):
        if not isinstance(cur, Mapping) or part not in cur or cur[part] is None:
            return _MISSING
        cur = cur[part]
    return cur


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """``data[a][b][c] = value`` for the dotted ``path`` ``a.b.c``, creating blocks that are
    missing or null. The blocks on the way are replaced by copies (``dict``), so a mapping
    that ``data`` shares with other data is never changed; ``value`` is stored as given.
    Raises :class:`PathError` naming the first prefix whose value is not a mapping."""
    parts = path.split(".")
    cur = data
    for i, part in enumerate(parts[:-1]):
        nxt = cur.get(part)
        if nxt is None:
            nxt = {}
        elif not isinstance(nxt, Mapping):
            raise PathError(path, ".".join(parts[: i + 1]))
        nxt = dict(nxt)
        cur[part] = nxt
        cur = nxt
    cur[parts[-1]] = value


def _set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """:func:`set_path`, leaving ``data`` as it is where a prefix is not a block: the
    spec's own validation then reports the broken block."""
    try:
        set_path(data, path, value)
    except PathError:
        pass


# ----------------------------------------------------------------------------
# runs
# ----------------------------------------------------------------------------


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
