"""The paper's single-particle model: underdamped scaled Brownian motion (Eq. 8).

:mod:`.law` (D(t), tau_v(t) from a spec; pure NumPy), :mod:`.schedule` (the steps between outputs), :mod:`.model` (the integrators
``exact``/``midpoint``/``euler``, the walkers' Taichi kernels and the ``SBM`` API), :mod:`.normals`
(the kernel's normal draws: a ziggurat on Philox4x32-7). Names load on first use, so that reading
the law (the report does) imports no Taichi.
"""

from ..lazy import exports

_HOME = {"SbmLaw": "law", "law_from_spec": "law", "step_schedule": "schedule"}
_HOME.update({name: "model" for name in ("INTEGRATORS", "NEEDS_DT", "NORMAL_DRAWS", "SBM", "kernel_constants",
                                         "step_constants")})

__getattr__, __dir__, __all__ = exports(__name__, _HOME)
