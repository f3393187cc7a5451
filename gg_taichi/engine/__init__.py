"""Event-driven molecular dynamics of inelastic hard spheres (Taichi kernels).

Modules, one concept each: ``state`` (fields and their shapes), ``cells``
(cell grid and linked lists), ``prediction`` (pair and crossing times),
``scheduling`` (per-replica binary heap), ``restitution`` (collision laws and
their regularisations), ``rng`` (counter-based random numbers) and ``edmd``
(the initial state, the event-loop kernel and the Python API).
"""

from .restitution import ConstantRestitution, Regularization, ViscoelasticRestitution, restitution_law
from .edmd import EDMD, Box, Sample, CollapseError

__all__ = ["EDMD", "Box", "Sample", "CollapseError", "ConstantRestitution",
           "Regularization", "ViscoelasticRestitution", "restitution_law"]
