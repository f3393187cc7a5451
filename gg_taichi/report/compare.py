"""SBM datasets against their exact theory, and SBM against EDMD on the same scene.

The paper's single-particle model (Eq. 8) with ``sbm.law: from_edmd`` takes its
D(t) and tau_v(t) from the kinetic theory of an EDMD scene (``sbm.edmd``). Given
an EDMD dataset of that scene too, ``sbm-vs-edmd`` asks for the same ensemble
MSD <R^2(t)> (both are 6 int D; the SBM walkers run hotter by O(1/beta), which the
theory ratio Eq. 6 / exact SBM MSD accounts for), and ``sbm-vs-edmd-tamsd`` for the difference of
the time-averaged MSDs that the gas's ballistic term Xi (Eq. S3) predicts:
Xi < 0 lowers the gas's <delta^2> below the SBM's.
"""

import math

import numpy as np

from ..sbm.law import law_from_spec
from ..theory import msd, sbm_msd, sbm_tamsd, sbm_velocity_variance, tamsd
from .checks import supported_tau_v
from .common import Check, agree, finite_times, hypot3, kinetic, level_text, not_applicable, scene, with_note

SCENE_ACCURACY = 0.03  # kinetic theory of D(t) = T tau_v / m: Enskog chi and first Sonine order (haff-law)


def _student(R) -> str:
    return "Student t, R = %d" % R if R and R >= 2 else "error over walkers"


def check_sbm_theory(ds, spec) -> list[Check]:
    """An SBM dataset against its exact theory: <R^2> and <v^2> at the last time, the TAMSD."""
    law = law_from_spec(spec.sbm)
    t = ds.time.values
    out = []
    for name, values, th in (("sbm-msd", ds.msd.values, sbm_msd),
                             ("sbm-velocity-variance", ds.temperature.values * 3, sbm_velocity_variance)):
        y = values[:, -1]
        R = len(y)
        err = y.std(ddof=1) / math.sqrt(R) if R > 1 else float("nan")
        expected = float(th(t[-1], law.tau0, law.tau_v0, law.D0, alpha=law.alpha))
        if name == "sbm-velocity-variance":
            expected *= 3.0  # theory gives <v_x^2>
        v, tol, note = agree(y.mean() - expected, err, 0.0, R)
        out.append(Check(name, v, expected=expected, measured=float(y.mean()), error=err,
                         tolerance=tol, reason=with_note(f"at t = {t[-1]:.3g} against the exact SBM theory; "
                                                         f"3 sigma over replicas ({_student(R)})", note)))
    if "tamsd" in ds:
        j = int(np.argmin(np.abs(ds.lag.values - ds.length.values[-1] / 100)))
        lag, length = float(ds.lag.values[j]), float(ds.length.values[-1])
        expected = float(sbm_tamsd(lag, length, law.tau0, law.tau_v0, law.D0, alpha=law.alpha))
        m, e = float(ds.tamsd.values[-1, j]), float(ds.tamsd_sem.values[-1, j])
        R = ds.tamsd_replica.shape[0] if "tamsd_replica" in ds else None  # else the SE is over walkers
        v, tol, note = agree(m - expected, e, 0.0, R)
        out.append(Check("sbm-tamsd", v, expected=expected, measured=m, error=e, tolerance=tol,
                         reason=with_note(f"<delta^2> at Delta = {lag:.3g}, t = {length:.3g} against the exact SBM "
                                          f"value; 3 sigma ({_student(R)})", note)))
    return out


def _scene_key(system, restitution, initial):
    return (system.model_dump(), restitution.model_dump(), initial.model_dump())


def same_scene(edmd_spec, sbm_spec) -> bool:
    """The SBM spec's ``sbm.edmd`` block is the EDMD spec's system/restitution/initial."""
    if edmd_spec.model != "edmd" or sbm_spec.model != "sbm" or sbm_spec.sbm.edmd is None:
        return False
    sc = sbm_spec.sbm.edmd
    return _scene_key(sc.system, sc.restitution, sc.initial) == _scene_key(
        edmd_spec.system, edmd_spec.restitution, edmd_spec.initial)


def pairs(datasets, names):
    """(edmd index, sbm index) of every EDMD/SBM pair of the same scene among the inputs."""
    specs = [None if ds.attrs.get("study") else scene(ds) for ds in datasets]
    return [(i, j) for i, a in enumerate(specs) for j, b in enumerate(specs)
            if a is not None and b is not None and same_scene(a, b)]


def _ratio(a_rows, b_rows):
    """a/b of replica means with the error from both replica scatters (delta method)."""
    a, b = np.asarray(a_rows, float), np.asarray(b_rows, float)
    ma, mb = a.mean(), b.mean()
    ea = a.std(ddof=1) / math.sqrt(len(a)) if len(a) > 1 else 0.0
    eb = b.std(ddof=1) / math.sqrt(len(b)) if len(b) > 1 else 0.0
    r = ma / mb
    return r, abs(r) * math.hypot(ea / ma, eb / mb)


def check_sbm_vs_edmd(edmd, sbm_ds) -> list[Check]:
    e_spec, s_spec = scene(edmd), scene(sbm_ds)
    law = law_from_spec(s_spec.sbm)
    kp = kinetic(e_spec)
    supported, _ = supported_tau_v(edmd, kp) if kp is not None else (None, None)
    tv_note = ""
    if kp is not None:
        tv_note = (f"; the SBM uses tau_v(0) = {law.tau_v0:.4g}, the gas's velocity correlations support "
                   f"'{supported}'" + (f" ({kp.tau_v_candidates[supported]:.4g})" if supported else ""))
    out = []
    # same <R^2>: at the last time both have (the log grids may differ: interpolate in ln t)
    k = finite_times(edmd) + 1
    te, ts = edmd.time.values[:k], sbm_ds.time.values
    t_c = float(min(te[-1], ts[-1]))
    R2e = np.array([np.interp(np.log(t_c), np.log(te[1:]), r[1:k]) for r in edmd.msd.values])
    R2s = np.array([np.interp(np.log(t_c), np.log(ts[1:]), r[1:]) for r in sbm_ds.msd.values])
    r, err = _ratio(R2e, R2s)
    # same D(t), same <R^2> up to the SBM walkers' velocity variance, which relaxes to beta/(beta-1) T/m
    # (theory.sbm): the ratio Eq. 6 / exact SBM MSD, both at the SBM's tau0, tau_v(0), D0
    if e_spec.restitution.law == "constant" and law.alpha == 0.0:
        predicted = float(msd(t_c, law.tau0, law.tau_v0, law.D0)
                          / sbm_msd(t_c, law.tau0, law.tau_v0, law.D0, alpha=0.0))
        how = "Eq. 6 / exact SBM MSD at the SBM's tau0, tau_v(0), D0 (equal to O(1/beta))"
    else:
        predicted, how = 1.0, "the same D(t) gives the same long-time MSD"
    R = min(len(R2e), len(R2s))
    v, tol, note = agree(r - predicted, err, SCENE_ACCURACY * predicted, R)
    out.append(Check("sbm-vs-edmd", v, expected=predicted, measured=r,
                     error=err, tolerance=tol,
                     reason=with_note(f"<R^2>_EDMD / <R^2>_SBM at t = {t_c:.3g} against {how}; tolerance {level_text(R, v)} "
                             f"over replicas (+) 3 % kinetic-theory accuracy of the SBM's D(t){tv_note}", note)))
    name = "sbm-vs-edmd-tamsd"
    if "tamsd" not in edmd or "tamsd" not in sbm_ds:
        out.append(not_applicable(name, "needs the time-averaged MSD in both datasets"))
        return out
    if e_spec.restitution.law != "constant" or law.alpha != 0.0:
        out.append(not_applicable(name, "Xi (Eq. S3) is the constant-eps ballistic term"))
        return out
    t_len = float(min(edmd.length.values[-1], sbm_ds.length.values[-1]))
    ie = int(np.argmin(np.abs(edmd.length.values - t_len)))
    isb = int(np.argmin(np.abs(sbm_ds.length.values - t_len)))
    lag_e = edmd.lag.values
    j = int(np.argmin(np.abs(lag_e - t_len / 100)))
    lag = float(lag_e[j])
    js = int(np.argmin(np.abs(sbm_ds.lag.values - lag)))
    if not np.isclose(sbm_ds.lag.values[js], lag) or not np.isclose(sbm_ds.length.values[isb], t_len):
        out.append(not_applicable(name, "the two datasets share no (lag, length) point"))
        return out
    # both at the SBM's parameters: the gas's S1-S3 (with Xi) over the underdamped SBM's exact TAMSD
    predicted = float(tamsd(lag, t_len, law.tau0, law.tau_v0, law.D0)
                      / sbm_tamsd(lag, t_len, law.tau0, law.tau_v0, law.D0, alpha=0.0))
    if "tamsd_replica" in edmd and "tamsd_replica" in sbm_ds:
        r, err = _ratio(edmd.tamsd_replica.values[:, ie, j], sbm_ds.tamsd_replica.values[:, isb, js])
    else:
        a, ea = float(edmd.tamsd.values[ie, j]), float(edmd.tamsd_sem.values[ie, j])
        b, eb = float(sbm_ds.tamsd.values[isb, js]), float(sbm_ds.tamsd_sem.values[isb, js])
        r, err = a / b, abs(a / b) * math.hypot(ea / a, eb / b)
    tol = hypot3(err, SCENE_ACCURACY * predicted, R)
    if abs(predicted - 1) <= tol:
        out.append(not_applicable(name, f"Xi predicts a ratio {predicted:.4g}, within the tolerance {tol:.2g} "
                                        "of 1: the difference is not resolved"))
        return out
    v, tol, note = agree(r - predicted, err, SCENE_ACCURACY * predicted, R)
    out.append(Check(name, v, expected=predicted, measured=r, error=err,
                     tolerance=tol,
                     reason=with_note(f"<delta^2>_EDMD / <delta^2>_SBM at Delta = {lag:.3g}, t = {t_len:.3g} against "
                             "(S4 + Xi) / SBM exact TAMSD with the SBM's tau0, tau_v(0), D0 (Xi < 0: the gas's "
                             f"ballistic correlations lower its time-averaged MSD); tolerance {level_text(R, v)} (+) 3 % "
                             f"kinetic-theory accuracy{tv_note}", note)))
    return out
