"""Hypothesis over the whole spec layer: random valid specs load and round-trip; random broken
specs, texts, objects and sweeps raise only a clean one-line SpecError."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gg_taichi.specs import Spec, SpecError, expand_sweep, log_times, parse_spec, spec_hash, uniform_times
from spec_cases import EDMD, assert_clean, edit


# ---------------------------------------------------------------------------
# hypothesis: random valid specs load; random broken specs raise only SpecError
# ---------------------------------------------------------------------------

NAMES = st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.+=#-]{0,20}", fullmatch=True)


FIN = dict(allow_nan=False, allow_infinity=False, allow_subnormal=False)  # Taichi init (conftest) flushes subnormals


def _fcc_cells(n: int) -> int:
    c = 1
    while 4 * c**3 < n:
        c += 1
    return c


@st.composite
def scenes(draw):
    n = draw(st.integers(1, 3000))
    a = draw(st.floats(0.05, 5.0, **FIN))
    placement = draw(st.sampled_from(["random", "lattice"]))
    if placement == "random":
        phi = draw(st.floats(1e-6, 0.29, **FIN))
        box = max((n * 4.0 / 3.0 * math.pi * a**3 / phi) ** (1.0 / 3.0), 2.5 * a)
    else:
        box = _fcc_cells(n) * math.sqrt(2.0) * 2.0 * a * draw(st.floats(1.001, 3.0, **FIN))
    system = {"n_particles": n, "box_length": box}
    if draw(st.booleans()):
        system["radius"] = a
    elif a != 1.0:
        system["box_length"] = box / a  # radius defaults to 1: rescale lengths
    mass = draw(st.floats(0.01, 100.0, **FIN))
    system["mass"] = mass
    temp = draw(st.floats(0.01, 100.0, **FIN))
    if draw(st.booleans()):
        rest = {"law": "constant", "value": draw(st.floats(0.0, 1.0, **FIN))}
    else:
        c2 = draw(st.one_of(st.just(0.0), st.floats(1e-6, 0.5, **FIN)))
        if c2 > 0:
            c1 = draw(st.floats(0.0, 0.999 * 2.0 * math.sqrt(c2), **FIN))
        else:
            vmax = 6.0 * math.sqrt(3.0 * temp / mass)
            c1 = draw(st.floats(0.0, 0.999 * vmax ** (-0.2), **FIN))
        rest = {"law": "viscoelastic", "c1": c1, "c2": c2}
    if draw(st.booleans()):
        rest["tc"] = draw(st.floats(1e-8, 1.0, **FIN))
    if draw(st.booleans()):
        rest["v_star"] = draw(st.floats(1e-8, 1.0, **FIN))
    initial = {"temperature": temp, "placement": placement}
    return {"system": system, "restitution": rest, "initial": initial}


@st.composite
def samplings(draw):
    t_end = draw(st.floats(1e-2, 1e6, **FIN))
    s = {"t_end": t_end}
    mode = draw(st.sampled_from(["default", "log", "times"]))
    if mode == "log":
        s["log_samples"] = draw(st.integers(1, 300))
        if draw(st.booleans()):
            s["t_min"] = t_end * draw(st.floats(1e-8, 0.5, **FIN))
    elif mode == "times":
        ts = draw(st.lists(st.floats(1e-6, 1.0, **FIN), min_size=1, max_size=20, unique=True))
        s["times"] = sorted({t * t_end for t in ts})
    if draw(st.booleans()):
        dt = t_end * draw(st.floats(1e-4, 1.0, **FIN))
        s["uniform_dt"] = dt
        if draw(st.booleans()):
            s["uniform_t_max"] = min(t_end, dt * draw(st.floats(1.0, 1e4, **FIN)))
    return s


@st.composite
def common(draw, spec):
    spec["name"] = draw(NAMES)
    if draw(st.booleans()):
        spec["description"] = draw(st.text(max_size=30))
    spec["sampling"] = draw(samplings())
    if draw(st.booleans()):
        invariants = st.booleans() if spec.get("model") != "sbm" else st.just(False)
        spec["output"] = draw(st.fixed_dictionaries({}, optional={"trajectories": st.booleans(),
                                                               "invariants": invariants}))
    if draw(st.booleans()):
        spec["replicas"] = draw(st.integers(1, 64))
    spec["seed"] = draw(st.integers(0, 2**63 - 1))
    if draw(st.booleans()):
        arch = draw(st.sampled_from(["auto", "cpu", "cuda", "vulkan", "metal"]))
        prec = "f32" if arch == "metal" else draw(st.sampled_from(["f64", "f32"]))
        spec["backend"] = {"arch": arch, "precision": prec}
    return spec


@st.composite
def edmd_specs(draw):
    spec = {"model": "edmd"} if draw(st.booleans()) else {}
    spec.update(draw(scenes()))
    if draw(st.booleans()):
        eng = {}
        if draw(st.booleans()):
            eng["cell_factor"] = draw(st.floats(1.0, 4.0, **FIN))
        if draw(st.booleans()):
            eng["max_events_per_particle_per_time"] = draw(st.floats(1e-3, 1e9, **FIN))
        spec["engine"] = eng
    return draw(common(spec))


@st.composite
def sbm_specs(draw):
    law = draw(st.sampled_from(["ultraslow", "power", "from_edmd"]))
    block = {"n_particles": draw(st.integers(1, 10**6)), "law": law}
    if law == "from_edmd":
        block["edmd"] = draw(scenes())
    else:
        for k in ("D0", "tau0", "tau_v0"):
            block[k] = draw(st.floats(1e-3, 1e3, **FIN))
        if law == "power":
            block["alpha"] = draw(st.floats(1e-3, 1.999, **FIN))
    if draw(st.booleans()):
        block["integrator"] = draw(st.sampled_from(["exact", "euler"]))
    if draw(st.booleans()):
        block["dt_growth"] = draw(st.floats(1.0, 2.0, **FIN))
    spec = draw(common({"model": "sbm", "sbm": block}))
    block["dt"] = spec["sampling"]["t_end"] * draw(st.floats(1e-6, 1.0, **FIN))
    return spec


valid_specs = st.one_of(edmd_specs(), sbm_specs())


FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(valid_specs)
def test_random_valid_specs_load_and_round_trip(data):
    spec = parse_spec(data)
    assert isinstance(spec, Spec)
    via_yaml = parse_spec(yaml.safe_dump(data))
    assert via_yaml == spec
    again = parse_spec(spec.to_yaml())
    assert again == spec and spec_hash(again) == spec_hash(spec)
    lt = log_times(spec)
    assert lt[0] == 0.0 and np.all(np.diff(lt) > 0) and lt[-1] <= spec.sampling.t_end
    ut = uniform_times(spec)
    if ut is not None:
        assert ut[0] == 0.0 and ut[-1] <= spec.sampling.t_end * (1 + 1e-9) and len(ut) >= 2


JUNK = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats()
    | st.text(max_size=8)
    | st.sampled_from(["edmd", "sbm", "lattice", "viscoelastic", "power", "from_edmd", "metal", "f32", "1e5"]),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)


KEYS = st.sampled_from(
    ["name", "model", "system", "restitution", "initial", "sbm", "sampling", "output", "replicas", "seed",
     "backend", "engine", "sweep", "value", "c1", "c2", "law", "edmd", "times", "t_min", "n_particles",
     "box_length", "radius", "dt", "alpha", "restitution.value", "seed"]
) | st.text(max_size=6)


def _paths(d, prefix=()):
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out.append(prefix + (k,))
            out.extend(_paths(v, prefix + (k,)))
    return out


@st.composite
def mutated_specs(draw):
    data = copy.deepcopy(draw(valid_specs))
    for _ in range(draw(st.integers(1, 4))):
        paths = _paths(data)
        op = draw(st.sampled_from(["set", "delete", "add", "sweep"]))
        if op == "sweep":
            data["sweep"] = draw(st.dictionaries(KEYS, st.lists(JUNK, max_size=3) | JUNK, max_size=3))
            continue
        if not paths:
            data[draw(KEYS)] = draw(JUNK)
            continue
        path = draw(st.sampled_from(paths))
        cur = data
        for k in path[:-1]:
            cur = cur[k]
        if op == "set":
            cur[path[-1]] = draw(JUNK)
        elif op == "delete":
            del cur[path[-1]]
        else:
            target = cur[path[-1]] if isinstance(cur[path[-1]], dict) else cur
            target[draw(KEYS)] = draw(JUNK)
    return data


@FUZZ
@given(mutated_specs())
def test_mutated_specs_load_or_raise_spec_error(data):
    try:
        spec = parse_spec(data)
    except SpecError as err:
        assert_clean(err)
        return
    runs = expand_sweep(spec)
    assert len({r.name for r in runs}) == len(runs)
    assert parse_spec(spec.to_yaml()) == spec


@FUZZ
@given(valid_specs, st.data())
def test_mutated_yaml_text_loads_or_raises_spec_error(data, draw):
    text = yaml.safe_dump(data)
    for _ in range(draw.draw(st.integers(1, 3))):
        pos = draw.draw(st.integers(0, len(text)))
        if draw.draw(st.booleans()) and pos < len(text):
            text = text[:pos] + text[pos + 1 :]
        else:
            text = text[:pos] + draw.draw(st.sampled_from(list(":-[]{}#&*!|>'\"%@`, \n\t0x.e"))) + text[pos:]
    try:
        parse_spec(text)
    except SpecError as err:
        assert_clean(err)


@FUZZ
@given(st.text(max_size=80))
def test_random_text_loads_or_raises_spec_error(text):
    try:
        parse_spec(text)
    except SpecError as err:
        assert_clean(err)


@FUZZ
@given(JUNK)
def test_random_objects_raise_spec_error(obj):
    with pytest.raises(SpecError) as info:
        parse_spec(obj)
    assert_clean(info.value)


SWEEPABLE = [
    "restitution.value", "restitution.tc", "system.n_particles", "system.box_length", "system.radius",
    "initial.temperature", "initial.placement", "sampling.t_end", "sampling.log_samples", "seed", "replicas",
    "backend.precision", "output.trajectories", "engine.cell_factor",
]


SWEEP_VALUES = st.one_of(
    st.floats(-2.0, 1e4, **FIN), st.integers(-5, 20000), st.booleans(), st.none(),
    st.sampled_from(["random", "lattice", "f32", "f64"]),
)


@FUZZ
@given(st.dictionaries(st.sampled_from(SWEEPABLE), st.lists(SWEEP_VALUES, min_size=1, max_size=4), min_size=1,
                       max_size=3))
def test_random_sweeps_expand_or_raise_spec_error(sweep):
    try:
        spec = parse_spec(edit(EDMD, "sweep", sweep))
    except SpecError as err:
        assert_clean(err)
        return
    runs = expand_sweep(spec)
    assert len(runs) == math.prod(len(v) for v in sweep.values())
    assert len({r.name for r in runs}) == len(runs)
    assert all(r.sweep is None and r.name.startswith("base--") for r in runs)


# ---------------------------------------------------------------------------
# hypothesis: one mutation that is invalid by construction always gives a one-line SpecError
# naming the mutated key (wrong type, out of range, unknown key, dropped required key) or the
# YAML line (garbage YAML)
# ---------------------------------------------------------------------------

_CHOICE_KEYS = {"model", "law", "placement", "arch", "precision", "integrator"}


_TEXT_KEYS = {"name", "description"}


_BOOL_KEYS = {"trajectories", "invariants"}


def _leaves(d, prefix=()):
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out.extend(_leaves(v, prefix + (k,)))
        else:
            out.append(prefix + (k,))
    return out


def _blocks(d, prefix=()):
    out = [prefix]
    for k, v in d.items():
        if isinstance(v, dict):
            out.extend(_blocks(v, prefix + (k,)))
    return out


def _required(data):
    """Key paths of data that validation requires (for the law and model in use)."""
    req = [("name",), ("seed",), ("sampling",), ("sampling", "t_end")]

    def scene(pre):
        out = [pre + ("system",), pre + ("restitution",), pre + ("system", "n_particles"),
               pre + ("system", "box_length"), pre + ("restitution", "law")]
        rest = _get(data, pre + ("restitution",))
        out += [pre + ("restitution", k) for k in (("value",) if rest["law"] == "constant" else ("c1", "c2"))]
        return out

    if data.get("model", "edmd") == "edmd":
        req += scene(())
    else:
        sbm = data["sbm"]
        req += [("sbm",), ("sbm", "n_particles"), ("sbm", "law")]
        # dt is optional for the exact integrator (one step per output interval), unless dt_growth grows it
        if sbm.get("integrator", "exact") != "exact" or sbm.get("dt_growth", 1.0) != 1.0:
            req += [("sbm", "dt")]
        if sbm["law"] == "from_edmd":
            req += [("sbm", "edmd")] + scene(("sbm", "edmd"))
        else:
            req += [("sbm", k) for k in ("D0", "tau0", "tau_v0")] + ([("sbm", "alpha")] if sbm["law"] == "power" else [])
    return req


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def _wrong_type(key, value):
    if key in _TEXT_KEYS:
        return st.sampled_from([3, 2.5, True, [1], {"a": 1}])
    if key in _BOOL_KEYS:
        return st.sampled_from(["yes", "true", 1, 0, 0.5, [True], None])
    if key in _CHOICE_KEYS:
        return st.sampled_from(["zzz", "", 3, True, ["cpu"], {"a": 1}])
    if key == "times":
        return st.sampled_from(["abc", "", True, 1.0, {"a": 1.0}, [1.0, "x"], [[1.0]], [float("nan")]])
    return st.sampled_from(["abc", "", True, False, [1.0], {"a": 1.0}, float("nan"), float("inf"), "-inf"])


@st.composite
def invalid_specs(draw):
    """(mapping or YAML text, what the message must contain)."""
    data = copy.deepcopy(draw(valid_specs))
    data.pop("description", None)  # multi-line scalars would swallow inserted YAML lines
    kind = draw(st.sampled_from(["type", "range", "unknown", "drop", "yaml"]))
    if kind == "type":
        path = draw(st.sampled_from(_leaves(data)))
        parent = _get(data, path[:-1])
        parent[path[-1]] = draw(_wrong_type(path[-1], parent[path[-1]]))
        return data, ".".join(path)
    if kind == "range":
        numeric = [p for p in _leaves(data) if p[-1] not in _TEXT_KEYS | _BOOL_KEYS | _CHOICE_KEYS]
        path = draw(st.sampled_from(numeric))
        parent = _get(data, path[:-1])
        if path[-1] == "times":
            parent["times"] = draw(st.sampled_from([[-1.0], [0.0], [2.0, 1.0], [1.0, 1.0], []]))
        elif path[-1] == "value":
            parent["value"] = draw(st.sampled_from([-0.5, 1.0 + 1e-9, 2.0, -1e-300]))
        else:  # every other number of a spec must be positive (dt_growth >= 1, seed >= 0)
            parent[path[-1]] = draw(st.sampled_from([-1, -1.0, -1e300]))
        return data, ".".join(path)
    if kind == "unknown":
        block = draw(st.sampled_from(_blocks(data)))
        key = draw(st.from_regex(r"zz[a-z_]{0,8}", fullmatch=True))
        _get(data, block)[key] = draw(JUNK)
        return data, ".".join(block + (key,))
    if kind == "drop":
        path = draw(st.sampled_from(_required(data)))
        del _get(data, path[:-1])[path[-1]]
        return data, ".".join(path)
    lines = yaml.safe_dump(data).splitlines()
    at = draw(st.integers(0, len(lines)))
    junk = draw(st.sampled_from(["oops: [unclosed", "x: y: z", "- not: a mapping here", "{", "'open", "\tname: tab"]))
    return "\n".join(lines[:at] + [junk] + lines[at:]) + "\n", "line"


@FUZZ
@given(invalid_specs())
def test_invalid_mutations_always_raise_one_line_spec_error(case):
    data, needle = case
    try:
        parse_spec(data, source="fuzz.yaml")
    except SpecError as err:
        text = assert_clean(err)
    except Exception as exc:  # noqa: BLE001 - the property: nothing but SpecError
        raise AssertionError(f"{type(exc).__name__} escaped: {exc}") from exc
    else:
        raise AssertionError(f"accepted an invalid spec (expected an error naming {needle!r})")
    assert needle in text, (needle, text)
