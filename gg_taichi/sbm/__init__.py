"""The paper's single-particle model: underdamped scaled Brownian motion (Eq. 8).

:mod:`.law` (D(t), tau_v(t) from a spec; pure NumPy), :mod:`.model` (the integrators
``exact``/``midpoint``/``euler``, the walkers' Taichi kernels and the ``SBM`` API), :mod:`.normals`
(the kernel's normal draws: a ziggurat on Philox4x32-7). Names load on first use, so that reading
the law (the report does) imports no Taichi.
"""

import importlib

_HOME = {"SbmLaw": "law", "law_from_spec": "law"}
_HOME.update({name: "model" for name in ("INTEGRATORS", "NEEDS_DT", "NORMAL_DRAWS", "SBM", "kernel_constants",
                                         "step_constants", "step_schedule")})

__all__ = sorted(_HOME)


def __getattr__(name):
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_HOME))
