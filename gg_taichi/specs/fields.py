"""Field coercers and validators of the spec: strict numbers, choices, booleans, text, names.

Each builder returns a pydantic ``BeforeValidator`` that accepts what YAML gives (numeric
text such as ``'1e5'`` counts as a number, booleans never do) and raises a one-line
``_fail`` naming the problem and the remedy (``hint``). :class:`_Block` is the base of
every block: unknown keys are refused, validated blocks are frozen.
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from typing import Annotated, Any, Optional, Union

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict
from pydantic_core import PydanticCustomError

from .errors import _fail, _g, _kind, _show

#: longest run name (sweep runs append '--key=value' parts)
MAX_NAME_LENGTH = 200
#: most entries of sampling.times
MAX_TIMES = 100_000

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=#-]*$")


def _pow(x: float, p: float) -> float:
    """x**p, inf where a float overflows (messages and ratios must not raise)."""
    try:
        return float(x) ** p
    except OverflowError:
        return math.inf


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


#: output.trajectories: what a dataset keeps beyond T, MSD, TAMSD and the counters
TRAJECTORY_LEVELS = ("none", "log", "uniform")


def _trajectory_level(v: Any) -> str:
    """none | log (positions and velocities on the log grid) | uniform (also the uniform-grid positions);
    the booleans of earlier specs keep their meaning: true = uniform, false = none."""
    if isinstance(v, (bool, np.bool_)):
        return "uniform" if v else "none"
    if isinstance(v, str) and v in TRAJECTORY_LEVELS:
        return v
    listed = " | ".join(TRAJECTORY_LEVELS)
    close = difflib.get_close_matches(v.strip().lower(), TRAJECTORY_LEVELS, n=1, cutoff=0.5) if isinstance(v, str) else []
    tail = f"did you mean '{close[0]}'?" if close else f"use one of {listed}"
    raise _fail(f"{_show(v)} is not one of {listed} (true = uniform, false = none); {tail}")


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


def _check_times(v: Any) -> Any:
    """sampling.times: strictly increasing positive finite times (a tuple), or None."""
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


# ----------------------------------------------------------------------------
# annotated field types
# ----------------------------------------------------------------------------

_Eps = Annotated[
    float,
    _number(ge=0, le=1, hint="use a value between 0 (perfectly inelastic) and 1 (elastic)"),
]


class _Block(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
