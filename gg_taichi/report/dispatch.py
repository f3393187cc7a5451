"""Which checks and which figures a dataset gets: the dispatchers over the check modules
(:mod:`.checks`, :mod:`.stability`, :mod:`.homogeneity`, :mod:`.compare`, :mod:`.speed`) and the figure
modules (:mod:`.figures`, :mod:`.speed`). The modules they dispatch to never import this one."""

from functools import partial as call

from .checks import (
    check_ergodicity,
    check_haff,
    check_haff_local,
    check_log_msd,
    check_tamsd_delta_over_t,
    check_tamsd_full,
    check_tau_v,
    check_visco_bounds,
    check_visco_cooling,
)
from .common import Check, is_elastic, is_viscoelastic, kinetic, not_applicable, scene, visco
from .compare import check_sbm_theory
from .figures import (
    fig2_bottom,
    fig2_top,
    fig3_bottom,
    fig3_top,
    fig_eb,
    fig_hcs,
    fig_msd_elastic,
    fig_s1,
    fig_sbm,
    fig_stability,
    fig_temperature,
    fig_velocity,
    with_findings,
)
from .forked import Forked, load_in_memory, may_fork
from .homogeneity import check_hcs, homogeneity
from .io import is_study
from .plotting import Drawing, start
from .speed import study_checks, study_figures
from .stability import stability_checks

#: fewer particles than this are not a gas that kinetic theory describes (tiny hard cases)
MIN_GAS_PARTICLES = 100


def edmd_checks(ds, spec, hom=None) -> list[Check]:
    """Every check of an EDMD dataset; ``hom`` the HCS monitor if already computed."""
    kp, vp = kinetic(spec), visco(spec)
    hom = hom if hom is not None else homogeneity(ds, spec)
    checks = stability_checks(ds, spec)
    checks.append(check_hcs(hom, spec))
    if is_viscoelastic(spec):
        checks.append(check_visco_cooling(ds, spec, vp, hom))
        checks += check_visco_bounds(ds, spec, vp, hom)
    elif not is_elastic(spec):  # the elastic control asks only for ergodicity (and its invariants)
        checks += [check_haff(ds, spec, kp, hom), check_haff_local(ds, spec, kp, hom),
                   check_tau_v(ds, spec, kp, hom), check_log_msd(ds, spec, kp, hom)]
        checks += check_tamsd_delta_over_t(ds, spec, kp, hom)
        checks.append(check_tamsd_full(ds, spec, kp, hom))
    checks.append(check_ergodicity(ds, spec, hom))
    N = spec.system.n_particles
    if N < MIN_GAS_PARTICLES:  # Haff, the MSD laws and the HCS are a gas's: 1 or 2 spheres only collide
        n_stab = len(stability_checks(ds, spec))
        checks[n_stab:] = [not_applicable(c.name, f"kinetic theory is for a gas of many particles (N = {N} < "
                                                  f"{MIN_GAS_PARTICLES}); only the invariants are checked")
                           for c in checks[n_stab:]]
    return checks


def hcs_and_checks(ds) -> tuple:
    """(the HCS monitor, None where the dataset is not an EDMD run; every check of the dataset)."""
    spec = None if is_study(ds) else scene(ds)
    if spec is not None and spec.model == "edmd":
        hom = homogeneity(ds, spec)
        return hom, edmd_checks(ds, spec, hom)
    return None, run_checks(ds)


def start_checks(ds) -> Forked:
    """:func:`hcs_and_checks` of one dataset in a forked child (where that is safe), started before the figures
    are (:func:`start_figures` imports matplotlib, which the child need not wait for)."""
    fork = may_fork()
    if fork:
        load_in_memory(ds)  # the child must not read the parent's open netCDF file
    return Forked(call(hcs_and_checks, ds), fork)


def run_checks(ds) -> list[Check]:
    """Every check of one dataset (a study dataset gets the study checks)."""
    if is_study(ds):
        return study_checks(ds)
    spec = scene(ds)
    if spec.model == "sbm":
        return check_sbm_theory(ds, spec)
    return edmd_checks(ds, spec)


def figures(ds, hom=None, checks=None) -> list[tuple[str, str]]:
    """(caption, base64 PNG) pairs of one dataset; ``checks`` (the dataset's, if computed) let the captions
    say what was measured instead of what should be seen."""
    drawing = start_figures(ds)
    add_hcs_figure(drawing, ds, hom)
    return with_findings(drawing.result(), checks)


def start_figures(ds) -> Drawing:
    """Start drawing the figures of one dataset (in forked workers where that is safe), so that the HCS
    monitor and the checks run meanwhile; :func:`add_hcs_figure` adds the monitor's figure once it is
    measured, and ``with_findings(drawing.result(), checks)`` gives the captioned figures."""
    return start(figure_plan(ds), ds)


def add_hcs_figure(drawing: Drawing, ds, hom) -> None:
    """The HCS monitor's figure (``hom``, measured after the workers forked), before the stability invariants'
    (the plan's last call) where :func:`figure_plan` left its place."""
    if hom is not None and hom.measured and not is_study(ds):
        drawing.add(len(drawing) - 1, fig_hcs, hom)


def figure_plan(ds) -> list:
    """The figures of one dataset as calls still to make (each returns (caption, base64 PNG) or a
    :func:`.figures.cite` triple), but the HCS monitor's (:func:`add_hcs_figure`); none needs the checks."""
    if is_study(ds):
        return [lambda: study_figures(ds)]  # one call, several figures
    spec = scene(ds)
    if spec.model == "sbm":
        return [call(fig_sbm, ds, spec)]
    kp, vp = kinetic(spec), visco(spec)
    out = [call(fig_temperature, ds, spec, kp, vp)]
    has_tamsd = "tamsd" in ds
    if kp is not None:
        out.append(call(fig2_top, ds, spec, kp))
        if has_tamsd:
            out += [call(fig2_bottom, ds, spec, kp), call(fig_s1, ds, spec, kp, None)]
    elif vp is not None:
        out.append(call(fig3_top, ds, spec, vp))
        if has_tamsd:
            out += [call(fig3_bottom, ds, spec, vp), call(fig_s1, ds, spec, None, vp)]
    else:
        out.append(call(fig_msd_elastic, ds, spec))
    if "velocity" in ds:
        out.append(call(fig_velocity, ds, spec, kp, vp))
    if has_tamsd and "tamsd_eb" in ds:
        out.append(call(fig_eb, ds))
    out.append(call(fig_stability, ds, spec))  # None when the dataset has no invariants; last: add_hcs_figure
    return out
