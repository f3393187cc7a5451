"""Quantities derived from a validated spec: volume fraction, lattice, collision time, speed
range, eps(v_n), Haff's temperature ratio.

Thin wrappers that read the spec and call :mod:`gg_taichi.theory`, where every formula
lives (``geometry``, ``kinetic``, ``restitution``, ``constant``). ``theory.constant`` loads
SciPy, so it is imported only inside :func:`_haff_ratio`: importing or validating a spec
otherwise needs NumPy alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional, Union

import numpy as np

from ..theory import kinetic as _kinetic
from ..theory import restitution as _restitution
from ..theory.geometry import LatticeGeometry
from .blocks import EdmdScene, Initial, Restitution, System, _lattice, _phi, _speed_range

if TYPE_CHECKING:  # annotations only: spec.py imports this module
    from .spec import Spec


def _system_of(obj: Union[Spec, EdmdScene, System]) -> System:
    if isinstance(obj, System):
        return obj
    if isinstance(obj, EdmdScene):
        return obj.system
    scene = obj.scene
    if scene is None:
        raise ValueError(f"spec '{obj.name}' has no EDMD system (model: sbm, law: {obj.sbm.law})")  # type: ignore[union-attr]
    return scene.system


def _scene_initial(obj: Union[Spec, EdmdScene]) -> Initial:
    scene = obj if isinstance(obj, EdmdScene) else obj.scene
    if scene is None:
        raise ValueError("this spec has no EDMD scene")
    return scene.initial or Initial()


def volume_fraction(spec: Union[Spec, EdmdScene, System]) -> float:
    """phi = N (4/3) pi a^3 / L^3 of the EDMD system (top level, or sbm.edmd)."""
    return _phi(_system_of(spec))


def lattice_geometry(spec: Union[Spec, EdmdScene, System]) -> LatticeGeometry:
    """fcc (used by the engine) and simple cubic lattice numbers for the system."""
    return _lattice(_system_of(spec))


def collision_time(spec: Union[Spec, EdmdScene]) -> float:
    """Initial Enskog mean time between collisions of a sphere (``theory.kinetic.collision_time``
    at the scene's T0)."""
    system = _system_of(spec)
    return float(_kinetic.collision_time(system.n_particles, system.box_length, system.radius,
                                         system.mass, _scene_initial(spec).temperature))


def speed_range(spec: Union[Spec, EdmdScene]) -> float:
    """Speed range of the viscoelastic check, v_max = 6 sqrt(3 T0 / m)."""
    return _speed_range(_system_of(spec), _scene_initial(spec))


def restitution_coefficient(restitution: Restitution, v_n: Any) -> np.ndarray:
    """Reference eps(v_n) of a restitution block for impact speeds v_n >= 0
    (``theory.restitution.restitution_coefficient``; tc depends on collision history and is
    not applied here)."""
    r = restitution
    return _restitution.restitution_coefficient(v_n, r.law, value=r.value, c1=r.c1, c2=r.c2, v_star=r.v_star)


def _haff_tau0(spec: Spec) -> Optional[float]:
    """Haff time tau0 of an EDMD spec with constant eps < 1 (kinetic theory, with the
    Sonine a2 correction, from the initial Enskog collision time); None otherwise."""
    rest = spec.restitution
    if spec.model != "edmd" or rest is None or rest.law != "constant" or not rest.value < 1.0:
        return None
    return float(_kinetic.haff_time(collision_time(spec), float(rest.value)))  # type: ignore[arg-type]


def _haff_ratio(t: float, tau0: float) -> float:
    """Haff's law, Eq. (1), as T(t)/T0 = (1 + t/tau0)^-2 (``theory.constant.haff_temperature``)."""
    from ..theory.constant import haff_temperature  # loads SciPy: only when a ratio is needed

    with np.errstate(over="ignore"):  # (1 + t/tau0)^2 = inf for t >> tau0: the ratio is then 0
        return float(haff_temperature(t, 1.0, tau0))


def haff_temperature_ratio(spec: Spec) -> Optional[float]:
    """Haff's estimate T(t_end)/T0 = (1 + t_end/tau0)^-2 of an EDMD spec with constant
    eps < 1; None for other specs (elastic, viscoelastic, SBM)."""
    tau0 = _haff_tau0(spec)
    return None if tau0 is None else _haff_ratio(spec.sampling.t_end, tau0)
