"""Speed against error: one study per module, each writing one netCDF study dataset.

``gg-taichi study SPEC -o OUT.nc`` (``make studies``) runs the study that the spec's
top-level ``study`` key names (see :mod:`.common` for the spec and the dataset schema):

==========================  ============================================================
``sbm-speed-error``         SBM integrators over step sizes against the exact theory
                            (:mod:`.sbm`; a plain SBM spec without ``study`` means this)
``edmd-ensemble-error``     N x replicas against the error of tau0 and the TAMSD exponent
                            (:mod:`.ensemble`)
``edmd-precision``          f32 against f64: overlaps, energy and momentum drift, tau0
                            (:mod:`.precision`; each precision in its own process)
``tamsd-grid``              uniform-grid spacing of the TAMSD analysis against its error
                            (:mod:`.tamsd_grid`)
==========================  ============================================================
"""

from __future__ import annotations

from pathlib import Path

from .. import specs
from .common import StudyError, StudySpec, check_output, read_yaml, resolve_scene, validate
from .sbm import sbm_speed_error

__all__ = ["STUDIES", "StudyError", "StudySpec", "check_output", "load_study", "run_study_file", "sbm_speed_error"]


#: study name -> module of this package defining ``Spec`` (the study spec model) and ``run``
_MODULES = {"sbm-speed-error": "sbm", "edmd-ensemble-error": "ensemble",
            "edmd-precision": "precision", "tamsd-grid": "tamsd_grid"}


def _module(name: str):
    import importlib

    return importlib.import_module(f".{_MODULES[name]}", __name__)


STUDIES = tuple(_MODULES)


def load_study(path):
    """(study spec, scene or None, run function) of a study file; StudyError (one line) if bad.

    A file without a top-level ``study`` key must be an SBM experiment spec: it is the
    ``sbm-speed-error`` study of that spec.
    """
    source = str(path)
    data = read_yaml(path)
    if "study" not in data:
        try:
            spec = specs.load_spec(path)
        except specs.SpecError as exc:
            raise StudyError(f"{exc}; (a study spec needs a top-level key study: one of "
                             f"{', '.join(STUDIES)})", source=source) from None
        if spec.model != "sbm":
            raise StudyError(f"{source}: study: missing; give the top-level key study: one of "
                             f"{', '.join(STUDIES)} (a plain experiment spec is a study only for model: sbm)",
                             path="study", source=source)
        mod = _module("sbm-speed-error")
        return mod.Spec(study="sbm-speed-error"), spec, mod.run
    name = data["study"]
    if name not in _MODULES:
        import difflib

        near = difflib.get_close_matches(str(name), list(_MODULES), n=1)
        hint = f"did you mean '{near[0]}'?" if near else f"use one of {', '.join(STUDIES)}"
        raise StudyError(f"{source}: study: unknown study {name!r}; {hint}", path="study", source=source)
    mod = _module(name)
    study = validate(mod.Spec, data, source)
    scene = None
    if study.scene is not None or getattr(mod.Spec, "needs_scene", True):
        scene = resolve_scene(study, Path(source).parent, source)
    return study, scene, mod.run


def run_study_file(path, out, log=print, **options) -> Path:
    """Load the study spec at ``path``, run it, write the dataset ``out``."""
    study, scene, fn = load_study(path)
    check_output(out, [path])
    return fn(study, scene, out, log=log, source=str(path), **options)
