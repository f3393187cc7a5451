"""Event-driven molecular dynamics of inelastic hard spheres (Taichi kernels).

Modules, one concept each: ``state`` (fields and their shapes, free flight),
``cells`` (cell grid, linked lists, crossings), ``prediction`` (pair and crossing
times, the cell scan, stale predictions), ``scheduling`` (per-replica binary heap),
``collision`` (the restitution applied at contact, TC and v* rules),
``restitution`` (collision laws, their named parameter slots and regularisations),
``placement`` (the initial state), ``sampling`` (snapshots, the momentum drift),
``tamsd_stream`` (the time-averaged MSD accumulated while a run samples),
``rng`` (counter-based random numbers) and ``edmd`` (the Python API and the
kernels' orchestration).
"""

from .restitution import ConstantRestitution, Regularization, ViscoelasticRestitution, restitution_law
from .edmd import EDMD, Box, Sample, CollapseError

__all__ = ["EDMD", "Box", "Sample", "CollapseError", "ConstantRestitution",
           "Regularization", "ViscoelasticRestitution", "restitution_law"]
