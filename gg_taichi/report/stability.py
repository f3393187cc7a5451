"""Stability of hard cases: invariants of the event-driven run, the equation of state, early stops.

EDMD datasets whose spec sets ``output.invariants: true`` carry per (replica, time):

* ``min_gap``  [length]: min over pairs of |r_ij| - 2a at the sample (negative: overlap),
* ``momentum`` [velocity]: |sum_i v_i| / N,
* ``compressibility`` [1]: Z = P V / (N T) from the collision virial over the interval
  ending at the sample (NaN at the first sample).

Checks: ``no-overlap``, ``momentum-conserved``, ``energy-conserved`` (eps = 1),
``pressure-carnahan-starling`` (eps = 1, fluid branch) and, from the attributes,
``run-completed`` or ``collapse-detected`` (a run stopped early keeps
``complete = "false"`` and its ``incomplete_reason``).  Tolerances follow from
the floating-point precision of the run (``precision`` attribute) and, for the
pressure, from the replica scatter and the known accuracy of Carnahan-Starling.
"""

import math

import numpy as np

from ..theory import volume_fraction
from ..theory.kinetic import carnahan_starling_z
from .common import Check, agree, finite_times, is_elastic, level_text, not_applicable, verdict, with_note

PHI_FREEZING = 0.494  # hard-sphere fluid branch ends (freezing); above: coexistence, crystal, glass
ULPS_OVERLAP = 16     # a gap computed from positions of magnitude ~L is exact to a few ulp(L)


def machine_epsilon(ds) -> float:
    return float(np.finfo(np.float32 if ds.attrs.get("precision") == "f32" else np.float64).eps)


def _dtype(ds):
    return np.float32 if ds.attrs.get("precision") == "f32" else np.float64


def carnahan_starling_accuracy(phi) -> float:
    """Relative accuracy of Z_CS against simulations of the hard-sphere fluid.

    CS is within ~0.1 % of MD up to phi ~ 0.3 and underestimates Z by ~1-2 % near freezing
    (phi ~ 0.49-0.5); taken as 0.5 % below phi = 0.3 rising linearly to 2 % at phi = 0.494.
    """
    return 0.005 + 0.015 * max(0.0, phi - 0.3) / (PHI_FREEZING - 0.3)


def check_overlap(ds, spec) -> Check:
    name = "no-overlap"
    if "min_gap" not in ds:
        return not_applicable(name, "dataset has no min_gap (spec output.invariants: true)")
    L = spec.system.box_length
    tol = float(ULPS_OVERLAP * np.spacing(_dtype(ds)(L)))
    gap = ds.min_gap.values
    finite = gap[np.isfinite(gap)]
    if finite.size == 0:
        return not_applicable(name, "min_gap has no finite sample")
    r, k = np.unravel_index(int(np.nanargmin(gap)), gap.shape)
    worst = float(gap[r, k])
    return Check(name, verdict(worst >= -tol), expected=">= 0", measured=worst, tolerance=tol,
                 reason=(f"smallest |r_ij| - 2a over all samples and replicas (replica {r}, t = "
                         f"{float(ds.time.values[k]):.4g}); tolerance {ULPS_OVERLAP} ulp of the box length "
                         f"L = {L:g} in {ds.attrs.get('precision', 'f64')} (positions of magnitude L are exact "
                         "to their rounding; a larger overlap is an engine error)"))


def check_momentum(ds, spec) -> Check:
    name = "momentum-conserved"
    if "momentum" not in ds:
        return not_applicable(name, "dataset has no momentum (spec output.invariants: true)")
    N, m = spec.system.n_particles, spec.system.mass
    k = finite_times(ds) + 1
    P = ds.momentum.values[:, :k]
    T = ds.temperature.values[:, :k]
    K = ds.n_collisions.values[:, :k].astype(float) if "n_collisions" in ds else np.zeros_like(T)
    v_th = np.sqrt(T / m)
    eps = machine_epsilon(ds)
    with np.errstate(divide="ignore", invalid="ignore"):
        # |P|/N against the thermal speed: an engine starts from P = 0 and may remove a round-off drift later
        # (a Galilean shift); a start with P != 0 (N = 1: the momentum is the particle's velocity) is judged by
        # the change of |P|/N since t = 0 instead (a lower bound of |P(t) - P(0)|/N)
        rel = np.minimum(P, np.abs(P - P[:, :1])) / v_th
        # each collision adds equal and opposite impulses: rounding of the pair's velocity updates, a random
        # walk of eps |v| over K collisions (plus the initial zeroing over N particles), made at the early,
        # faster speeds and judged against today's thermal speed: eps sqrt(K + N) / N sqrt(T0/T); x 100.
        # Kept within [1e4, 1e6] ulp: an engine may remove a drift above 1e4 ulp by a Galilean shift (deep
        # cooling), and beyond 1e6 ulp (f64 ~2e-10) the drift is no longer small against the thermal motion.
        tol = np.clip(100 * eps * np.sqrt(K + N) / N * np.sqrt(T[:, :1] / T), 1e4 * eps, 1e6 * eps)
    ok = np.isfinite(rel)
    if not ok.any():
        return not_applicable(name, "no finite momentum sample")
    excess = np.where(ok, rel - tol, -np.inf)
    r, j = np.unravel_index(int(np.argmax(excess)), rel.shape)
    return Check(name, verdict(bool(np.all(rel[ok] <= tol[ok]))), expected=0.0, measured=float(rel[r, j]),
                 tolerance=float(tol[r, j]),
                 reason=(f"|sum_i v_i| / N (or its change since t = 0, for a start with P != 0 such as N = 1) over "
                         f"the thermal speed sqrt(T/m) at every sample; worst: replica {r}, "
                         f"t = {float(ds.time.values[j]):.4g} after {int(K[r, j])} collisions; tolerance "
                         f"100 eps sqrt(K + N)/N sqrt(T0/T) within [1e4, 1e6] eps, eps = {eps:.2g} "
                         f"({ds.attrs.get('precision', 'f64')}): rounding of the impulses as a random walk, "
                         "relative to the cooled thermal speed; at least the 1e4 ulp an engine may leave before "
                         "removing a drift, at most 1e6 ulp"))


def check_energy(ds, spec) -> Check:
    name = "energy-conserved"
    if not is_elastic(spec):
        return not_applicable(name, "energy is conserved only for eps = 1")
    N = spec.system.n_particles
    k = finite_times(ds) + 1
    T = ds.temperature.values[:, :k]
    K = ds.n_collisions.values[:, :k].astype(float) if "n_collisions" in ds else np.zeros_like(T)
    eps = machine_epsilon(ds)
    dev = np.abs(T / T[:, :1] - 1)
    # every collision conserves the pair's energy to rounding; a biased rounding adds up linearly:
    # eps (K + N) / N relative, x 10
    tol = 10 * eps * (K + N) / N
    r, j = np.unravel_index(int(np.argmax(dev - tol)), dev.shape)
    return Check(name, verdict(bool(np.all(dev <= tol))), expected=0.0, measured=float(dev[r, j]),
                 tolerance=float(tol[r, j]),
                 reason=(f"|T(t)/T(0) - 1| at every sample (eps = 1: kinetic energy is conserved); worst: "
                         f"replica {r}, t = {float(ds.time.values[j]):.4g} after {int(K[r, j])} collisions; "
                         f"tolerance 10 eps (K + N)/N with eps = {eps:.2g}: per-collision rounding, accumulated "
                         "linearly (worst case)"))


def check_pressure(ds, spec) -> Check:
    name = "pressure-carnahan-starling"
    if "compressibility" not in ds:
        return not_applicable(name, "dataset has no compressibility (spec output.invariants: true)")
    if not is_elastic(spec):
        return not_applicable(name, "the equilibrium equation of state is for eps = 1 (a cooling gas has no "
                                    "stationary pressure)")
    s = spec.system
    phi = float(volume_fraction(s.n_particles, s.box_length, s.radius))
    if s.n_particles < 100:
        return not_applicable(name, f"N = {s.n_particles}: an equation of state is for a bulk fluid (N >= 100)")
    if spec.replicas < 3:
        return not_applicable(name, f"{spec.replicas} replicas: the error of Z needs >= 3 (with 2 the 3-sigma "
                                    "level of Student t is 235 standard errors: no test)")
    if phi >= PHI_FREEZING:
        return not_applicable(name, f"phi = {phi:.3f} >= {PHI_FREEZING}: past freezing (coexistence, crystal or "
                                    "glass); Carnahan-Starling describes the fluid branch only")
    t = ds.time.values
    Z = ds.compressibility.values
    k = finite_times(ds) + 1
    # intervals (t_{i-1}, t_i] in the second half of the run, weighted by their length: the virial
    # time average over [t_end/2, t_end] (the log grid's intervals differ in length)
    dt = np.diff(t[:k])
    start = t[:k - 1]
    sel = start >= t[k - 1] / 2
    if not sel.any():
        sel[-1:] = True
    w = dt[sel]
    Zi = Z[:, 1:k][:, sel]
    good = np.all(np.isfinite(Zi), axis=1)
    if not good.any():
        return not_applicable(name, "no finite compressibility in the second half of the run")
    per = (Zi[good] * w).sum(1) / w.sum()
    mean = float(per.mean())
    err = float(per.std(ddof=1) / math.sqrt(len(per))) if len(per) > 1 else float("nan")
    z_cs = float(carnahan_starling_z(phi))
    acc = carnahan_starling_accuracy(phi)
    v, tol, decision = agree(mean - z_cs, err, acc * z_cs, len(per))
    note = "" if len(per) > 1 else " (one replica: no statistical error, CS accuracy only)"
    return Check(name, v, expected=z_cs, measured=mean, error=err, tolerance=tol,
                 reason=with_note(f"Z = PV/(N T) from the collision virial, time average over t in [{start[sel][0]:.3g}, "
                         f"{t[k - 1]:.3g}] (second half), mean over {len(per)} replicas, against Carnahan-Starling "
                         f"(1 + phi + phi^2 - phi^3)/(1 - phi)^3 at phi = {phi:.4f}; tolerance {level_text(len(per), v)} over "
                         "replicas"
                         f" (+) {100 * acc:.2g} % (CS against hard-sphere MD: ~0.5 % up to phi 0.3, 1-2 % near "
                         f"freezing){note}", decision))


def expects_stop(spec) -> bool:
    """The spec declares that its run should stop for a physical reason (``expect: {stop: collapse}``)."""
    return spec.expect is not None and spec.expect.stop == "collapse"


def check_completed(ds, spec) -> Check:
    complete = str(ds.attrs.get("complete", "true")).lower() == "true"
    why = str(ds.attrs.get("incomplete_reason", "")).strip()
    k = finite_times(ds)
    t_stop = float(ds.time.values[k]) if k >= 0 else float("nan")
    t_end = float(ds.time.values[-1])
    if complete:
        if expects_stop(spec):
            return Check("collapse-detected", "fail", expected="a physical stop (expect: {stop: collapse})",
                         measured=t_end, reason=(f"the spec expects the run to stop for a physical reason, but it "
                                                 f"reached t_end = {t_end:.4g}: the collapse was not detected"))
        return Check("run-completed", "pass", expected="complete", measured=t_end,
                     reason=f"the run reached t_end = {t_end:.4g} (attribute complete = true)")
    collapse = "collapse" in why.lower() or "event rate" in why.lower() or "stalled" in why.lower()
    if not collapse:
        return Check("run-completed", "fail", expected=f"t_end = {t_end:.4g}", measured=t_stop,
                     reason=(f"the run stopped early at t = {t_stop:.4g} (last finite sample): "
                             f"{why or 'no reason recorded'}; checks use the samples before the stop only"))
    # a detected collapse is the engine doing its job (exit 3, dataset kept): it passes if the stop is
    # clean -- every sample up to the stop finite, none after it
    T = ds.temperature.values
    clean = k >= 0 and bool(np.all(np.isfinite(T[:, :k + 1]))) and not np.any(np.isfinite(T[:, k + 1:]))
    return Check("collapse-detected", verdict(clean), expected="a clean stop, samples kept up to it",
                 measured=t_stop,
                 reason=(f"the run stopped early at t = {t_stop:.4g} (last finite sample) for a physical reason: "
                         f"{why}; "
                         + ("samples up to the stop kept, none after it" if clean else
                            "samples after the stop or gaps before it: not a clean stop")
                         + "; the other checks use the samples before the stop only"))


def stability_checks(ds, spec) -> list[Check]:
    checks = [check_completed(ds, spec)]
    if is_elastic(spec):
        checks.append(check_energy(ds, spec))
    for fn, var in ((check_overlap, "min_gap"), (check_momentum, "momentum"), (check_pressure, "compressibility")):
        if var in ds:  # a scene gets the checks it asks for (output.invariants)
            checks.append(fn(ds, spec))
    return checks
