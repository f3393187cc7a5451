"""Shared spec cases of tests/specs/: the README example, base specs of each model, and
helpers that edit a spec by dotted path and check that an error is one clean line."""

from __future__ import annotations

import copy

import pytest

from gg_taichi.specs import SpecError, parse_spec

EXAMPLE_YAML = """\
name: fig2-constant-eps
model: edmd                # edmd | sbm
system:
  n_particles: 1000
  box_length: 40.0
  radius: 1.0
  mass: 1.0
restitution:
  law: constant            # constant | viscoelastic
  value: 0.8               # constant law
initial:
  temperature: 1.0         # T0 = m<v^2>/3
  placement: random        # random | lattice
sampling:
  t_end: 1.0e5
  log_samples: 150         # log-spaced output times (plus t = 0) for T, MSD, VACF
  uniform_dt: 1.0          # uniform grid for the time-averaged MSD; omit to skip it
  uniform_t_max: 1.0e4
output:
  trajectories: true       # keep positions/velocities in the dataset
replicas: 4
seed: 2015
backend:
  arch: auto               # auto | cpu | cuda | vulkan | metal
  precision: f64           # f64 | f32
"""


SBM_YAML = """\
name: sbm-ultraslow
model: sbm
sbm: {n_particles: 100000, law: ultraslow, D0: 2.0, tau0: 25.0, tau_v0: 2.0, integrator: exact, dt: 0.05}
sampling:
  t_end: 1.0e4
  log_samples: 100
seed: 7
"""


EDMD = {
    "name": "base",
    "model": "edmd",
    "system": {"n_particles": 1000, "box_length": 40.0, "radius": 1.0, "mass": 1.0},
    "restitution": {"law": "constant", "value": 0.8},
    "initial": {"temperature": 1.0, "placement": "random"},
    "sampling": {"t_end": 1.0e5, "log_samples": 150, "uniform_dt": 1.0, "uniform_t_max": 1.0e4},
    "output": {"trajectories": True},
    "replicas": 4,
    "seed": 2015,
    "backend": {"arch": "auto", "precision": "f64"},
}

VISCO = copy.deepcopy(EDMD)
VISCO["restitution"] = {"law": "viscoelastic", "c1": 0.2, "c2": 0.024}

SBM = {
    "name": "sbm-base",
    "model": "sbm",
    "sbm": {
        "n_particles": 100000,
        "law": "ultraslow",
        "D0": 2.0,
        "tau0": 25.0,
        "tau_v0": 2.0,
        "integrator": "exact",
        "dt": 0.05,
    },
    "sampling": {"t_end": 1.0e4, "log_samples": 100},
    "seed": 7,
}


SCENE = {
    "system": {"n_particles": 500, "box_length": 30.0},
    "restitution": {"law": "constant", "value": 0.9},
}
SBM_FROM_EDMD = copy.deepcopy(SBM)
SBM_FROM_EDMD["sbm"] = {
    "n_particles": 1000,
    "law": "from_edmd",
    "dt": 0.05,
    "edmd": copy.deepcopy(SCENE),
}

BASES = {"edmd": EDMD, "visco": VISCO, "sbm": SBM, "from_edmd": SBM_FROM_EDMD}

class _Delete:
    """The value that deletes a key in :func:`edit`; its repr is fixed, so that test ids are the same in every
    process (pytest-xdist's workers must collect the same ids)."""

    def __repr__(self) -> str:
        return "<delete>"


_DELETE = _Delete()

NAN, INF = float("nan"), float("inf")


def edit(base: dict, path: str, value=_DELETE) -> dict:
    """A deep copy of base with the dotted path set to value (or deleted)."""
    d = copy.deepcopy(base)
    *parents, last = path.split(".")
    cur = d
    for p in parents:
        if not isinstance(cur.get(p), dict):
            cur[p] = {}
        cur = cur[p]
    if value is _DELETE:
        cur.pop(last, None)
    else:
        cur[last] = value
    return d


def assert_clean(err: SpecError) -> str:
    text = str(err)
    assert isinstance(err, ValueError)
    assert "\n" not in text
    assert text.strip() == text and text
    low = text.lower()
    assert "pydantic" not in low
    assert "validation error" not in low
    assert "input_value" not in low
    assert err.problems and err.problems[0] == text
    return text


def expect_error(data, path: str, *fragments: str) -> str:
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    text = assert_clean(info.value)
    assert text.startswith(f"{path}: "), text
    for frag in fragments:
        assert frag in text, text
    return text
