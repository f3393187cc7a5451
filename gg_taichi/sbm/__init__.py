"""The paper's single-particle model: underdamped scaled Brownian motion (Eq. 8).

:mod:`.model` (the law, the integrators ``exact``/``midpoint``/``euler``, the walkers' kernels and
the ``SBM`` API), :mod:`.normals` (the kernel's normal draws: a ziggurat on Philox4x32-7).
"""

from .model import (INTEGRATORS, NEEDS_DT, NORMAL_DRAWS, SBM, SbmLaw, kernel_constants, law_from_spec,
                    step_constants, step_schedule)

__all__ = ["INTEGRATORS", "NEEDS_DT", "NORMAL_DRAWS", "SBM", "SbmLaw", "kernel_constants", "law_from_spec",
           "step_constants", "step_schedule"]
