"""Physics checks of one EDMD dataset against the paper's theory, and the dispatcher.

Constant eps < 1 (Haff case): ``haff-law`` (Eq. 1), ``haff-local-tau0``,
``tau-v-candidate`` (Eq. 5), ``log-msd`` (Eq. 6), ``tamsd-delta-over-t`` and
``tamsd-aging`` (Eqs. 7, S9), ``tamsd-full-fit`` (Eqs. S1-S3).
Viscoelastic: ``visco-cooling`` (T ~ t^(-5/3)), ``tamsd-visco-bounds``
(between Delta^(7/6)/t and Delta/t^(5/6), Eqs. S16, S18) and
``tamsd-visco-aging`` (exponent in t from -5/6 towards -1).
Any eps: ``ergodic-control`` (eps = 1) or ``nonergodic`` (eps < 1).
Plus the HCS monitor (:mod:`.homogeneity`), the stability checks of hard cases
(:mod:`.stability`), SBM datasets against their exact theory and SBM against
EDMD on the same scene (:mod:`.compare`), and study datasets (:mod:`.speed`).
"""

import math

import numpy as np

from ..analysis import fit_haff, fit_log_law, fit_power_law, fit_tamsd_model, fit_velocity_decay, log_msd_slope
from ..analysis.resampling import mean_sem, slope_jackknife, student_t_levels
from ..theory import initial_diffusivity, msd_log_slope
from ..theory import tamsd as theory_tamsd
from .common import (
    FAILS,
    Check,
    agree,
    decide,
    finite_times,
    level_text,
    not_applicable,
    remedy_text,
    replicas_until,
    sampled_temperature,
    shown_level,
    with_note,
)

HAFF_MODEL_ACCURACY = 0.03   # Enskog chi + first Sonine order at low density (measured 1.7 % at phi = 0.065)
EXPONENT_ACCURACY = 0.1      # finite-window curvature of the local exponents (issue 4 acceptance)
TAU_V_MODEL_ACCURACY = math.hypot(HAFF_MODEL_ACCURACY, HAFF_MODEL_ACCURACY)  # beta = tau0/tau_v: two 3 % theories


def _finite(x) -> float:
    """An error bar, 0 where none could be estimated (one replica: NaN)."""
    return 0.0 if x is None or not math.isfinite(x) else float(x)


# ------------------------------------------------------------------ Haff's law
def haff_window(ds, kp, hom):
    t = ds.time.values[: finite_times(ds) + 1]
    return 2 * kp.tau_c0, hom.limit(min(float(t[-1]), 100 * kp.tau0))


def check_haff(ds, spec, kp, hom) -> Check:
    if kp is None:
        return not_applicable("haff-law", "Haff's law is for constant eps < 1")
    t_min, t_max = haff_window(ds, kp, hom)
    if t_max < 10 * kp.tau0:
        return (hom.gate("haff-law", 10 * kp.tau0, "the Haff fit (>= 10 tau0)")
                or not_applicable("haff-law", f"run too short: needs t_end >= 10 tau0 = {10 * kp.tau0:.3g}"))
    k = finite_times(ds) + 1
    fit = fit_haff(ds.time.values[:k], ds.temperature.values[:, :k], t_min=t_min, t_max=t_max)
    tau0, err = fit["tau0"], fit.error("tau0")
    R = ds.temperature.shape[0]
    v, tol, note = agree(tau0 - kp.tau0, err, HAFF_MODEL_ACCURACY * kp.tau0, R)
    return Check("haff-law", v, expected=kp.tau0, measured=tau0, error=err,
                 tolerance=tol,
                 reason=with_note(f"tau0 from OLS of T^-1/2 vs t over t in [{fit.window[0]:.3g}, {fit.window[1]:.3g}] "
                         "(2 tau_c to 100 tau0, cut at an HCS breakdown), jackknife over replicas; tolerance "
                         f"{level_text(R, v)} (+) 3 % kinetic-theory accuracy (Enskog chi, Sonine a2; measured offset "
                         "1.7 % at phi = 0.065)", note))


def local_tau0(t, T, T0):
    """tau0 between consecutive samples from Eq. 1 inverted: dt / d(sqrt(T0/T)), per replica row."""
    y = np.sqrt(T0 / T)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.diff(t) / np.diff(y, axis=-1)


def check_haff_local(ds, spec, kp, hom) -> Check:
    """Deep cooling: tau0 of every pair of consecutive samples within 5 % of the fitted tau0."""
    name = "haff-local-tau0"
    if kp is None:
        return not_applicable(name, "Haff's law is for constant eps < 1")
    t, T = sampled_temperature(ds)
    T0 = spec.initial.temperature
    if np.nanmean(T[:, -1]) > 1e-2 * T0:
        return not_applicable(name, f"not a deep-cooling run: T(t_end)/T0 = {np.nanmean(T[:, -1]) / T0:.3g} "
                                    "> 1e-2 (the local tau0 is resolved only once T has fallen by decades)")
    # the reference: Haff's fit over its usual window (2 tau_c to 100 tau0; one OLS line over the whole of a
    # deep-cooling run, tens of decades in t, is ill-conditioned)
    fw = haff_window(ds, kp, hom)
    if fw[1] < 10 * kp.tau0:
        return not_applicable(name, f"no Haff fit to compare with: needs the HCS up to 10 tau0 = {10 * kp.tau0:.3g}")
    fit = fit_haff(t, T, t_min=fw[0], t_max=fw[1])
    if not fit["tau0"] > 0:  # e.g. N = 2: the pair stops colliding, T levels off; no cooling law to test
        return not_applicable(name, f"no Haff cooling to compare with: tau0 fitted over [{fit.window[0]:.3g}, "
                                    f"{fit.window[1]:.3g}] is {fit['tau0']:.3g} (not positive)")
    t_min, t_max = 2 * kp.tau_c0, hom.limit(float(t[-1]))
    m = (t >= t_min) & (t <= t_max)
    tt, TT = t[m], T[:, m]
    loc = local_tau0(tt, TT.mean(0), T0)
    R = TT.shape[0]
    if R >= 2:  # jackknife over replicas of every interval's tau0
        loo = np.array([local_tau0(tt, np.delete(TT, r, axis=0).mean(0), T0) for r in range(R)])
        err = np.sqrt((R - 1) / R * ((loo - loo.mean(0)) ** 2).sum(0))
    else:
        err = np.zeros_like(loc)
    dev = np.abs(loc / fit["tau0"] - 1)
    # 5 % of tau0 (the acceptance), widened by the interval's own noise: the two-sided 3-sigma level
    # (p = 0.27 %) shared out over the intervals (Bonferroni), as a Student-t quantile with R - 1 degrees
    # of freedom since sigma is a jackknife estimate from R replicas
    v, note = decide(lambda k: bool(np.all(dev <= np.hypot(0.05, k * err / fit["tau0"]))), R, n_tests=len(loc))
    # the interval shown is the one the verdict turns on: inconclusive, the worst at face value (where it
    # fails); else the worst at the Student-t level
    q = shown_level(v, R, len(loc)) if R >= 2 else 0.0
    level = "normal" if v == "inconclusive" else ("Student t" if R >= 2 else "no spread from one replica")
    tol = np.hypot(0.05, q * err / fit["tau0"])
    worst = int(np.argmax(dev - tol))
    return Check(name, v, expected=fit["tau0"], measured=float(loc[worst]),
                 error=float(err[worst]), tolerance=float(tol[worst] * fit["tau0"]),
                 reason=with_note(f"tau0 from each pair of consecutive samples (dt / d sqrt(T0/T), Eq. 1) over t in "
                         f"[{tt[0]:.3g}, {tt[-1]:.3g}] ({len(loc)} intervals, T falls to "
                         f"{TT[:, -1].mean() / T0:.2g} T0) against tau0 = {fit['tau0']:.4g} fitted over "
                         f"[{fit.window[0]:.3g}, {fit.window[1]:.3g}] (theory {kp.tau0:.4g}); shown: the worst "
                         f"interval, t = {tt[worst]:.3g}; tolerance 5 % (+) {q:.3g} sigma of that interval (jackknife over {R} replicas; 3-sigma level "
                         f"Bonferroni-shared over the intervals, {level})", note))


# ------------------------------------------------------------------ velocity correlations, log MSD
def supported_tau_v(ds, kp):
    """(candidate name, beta fit) that the velocity correlations (Eq. 5) support, or (None, None)."""
    if kp is None or "velocity" not in ds:
        return None, None
    k = finite_times(ds) + 1
    try:
        fit = fit_velocity_decay(ds.time.values[:k], ds.velocity.values[:, :k], 0, kp.tau0)
    except ValueError:  # the correlator falls below its noise at once: nothing to fit
        return None, None
    betas = {n: kp.tau0 / v for n, v in kp.tau_v_candidates.items()}
    return min(betas, key=lambda n: abs(betas[n] - fit["beta"])), fit


def check_tau_v(ds, spec, kp, hom) -> Check:
    name, fit = supported_tau_v(ds, kp)
    if name is None:
        return not_applicable("tau-v-candidate", "needs constant eps < 1 and velocities on the log grid "
                                                 "(output.trajectories: log)")
    gate = hom.gate("tau-v-candidate", fit.window[1], "the velocity-correlation fit")
    if gate:
        return gate
    betas = {k: kp.tau0 / v for k, v in kp.tau_v_candidates.items()}
    nearest = sorted((abs(b - fit["beta"]), k) for k, b in betas.items() if k != name)[0]
    beta, err, R = fit["beta"], _finite(fit.error("beta")), ds.velocity.shape[0]
    model = TAU_V_MODEL_ACCURACY * betas[name]
    # first the physics: the measured beta must agree with some candidate (else the correlations are wrong);
    # then the power: the data must tell that candidate from the next one, else the check cannot decide
    v, note = decide(lambda k: abs(beta - betas[name]) <= math.hypot(k * err, model), R)
    if v == "pass":
        v, note = decide(lambda k: nearest[0] > k * err, R)
        if v == "fail":
            need = replicas_until(lambda kf, kt: nearest[0] > kt * err, R)
            v, note = "inconclusive", (f"inconclusive: the data do not tell '{name}' ({betas[name]:.3g}) from "
                                       f"'{nearest[1]}' ({betas[nearest[1]]:.3g}) at {level_text(R)}; "
                                       f"{remedy_text(need)}")
        elif v == "inconclusive":  # beta agrees with the candidate; what is undecided is the next one
            note = (f"inconclusive: telling '{name}' ({betas[name]:.3g}) from '{nearest[1]}' "
                    f"({betas[nearest[1]]:.3g}): {note.removeprefix('inconclusive: ')}")
    elif v == "fail":
        note = (f"{FAILS}beta is {100 * abs(beta / betas[name] - 1):.3g} % from the nearest candidate '{name}': "
                f"more than its {100 * TAU_V_MODEL_ACCURACY:.2g} % accuracy (+) {level_text(R)} of its error")
    return Check("tau-v-candidate", v, expected=betas[name], measured=beta, error=fit.error("beta"),
                 tolerance=f"within {level_text(R)} (+) {100 * TAU_V_MODEL_ACCURACY:.2g} % of a candidate, "
                           f"the next > {level_text(R)} away",
                 reason=with_note(f"beta = tau0/tau_v(0) from the decay of <v(0).v(t2)> (Eq. 5) over t2 in "
                                  f"[{fit.window[0]:.3g}, {fit.window[1]:.3g}] with tau0 from kinetic theory; "
                                  "candidates: " + ", ".join(f"{k} {b:.3g}" for k, b in betas.items()) +
                                  f"; supported: {name}; agreement within {100 * TAU_V_MODEL_ACCURACY:.2g} % "
                                  "(kinetic-theory accuracy of tau0 and of tau_v, 3 % each, in quadrature)", note))


def check_log_msd(ds, spec, kp, hom) -> Check:
    if kp is None:
        return not_applicable("log-msd", "the logarithmic MSD is for constant eps < 1")
    k = finite_times(ds) + 1
    t, R2 = ds.time.values[:k], ds.msd.values[:, :k]
    t_min = 30 * kp.tau0
    if t[-1] < 10 * t_min:
        return not_applicable("log-msd", f"run too short: needs t_end >= {10 * t_min:.3g} (300 tau0)")
    gate = hom.gate("log-msd", float(t[-1]), "the logarithmic law up to t_end")
    if gate:
        return gate
    s = log_msd_slope(t, R2, t_min=t_min)
    cands = {n: msd_log_slope(kp.tau0, initial_diffusivity(spec.initial.temperature, v, spec.system.mass))
             for n, v in kp.tau_v_candidates.items()}
    supported, _ = supported_tau_v(ds, kp)
    # the candidate the velocity correlations support; without velocities the nearest one
    best = supported or min(cands, key=lambda n: abs(cands[n] - s["slope"]))
    mean, sem = mean_sem(R2)
    if R2.shape[0] < 2:
        sem = np.abs(mean) * 1e-3  # one replica: equal relative weights for both fits
    w = t >= t_min
    # identical replicas (sem 0) would give infinite weights: floor the errors at 1e-9 relative
    sem_w = np.maximum(np.nan_to_num(sem[w]), 1e-9 * np.abs(mean[w]))
    log_fit = fit_log_law(t[w], mean[w], sem_w)
    pow_fit = fit_power_law(t[w], mean[w], sem_w)
    log_better = log_fit.chi2_red < pow_fit.chi2_red
    v, tol, note = agree(s["slope"] - cands[best], s.error("slope"), 0.10 * cands[best], R2.shape[0])
    if not log_better:  # a fail whatever the slope: the row's tolerance at the Student-t level, as for any fail
        tol = math.hypot(shown_level("fail", R2.shape[0]) * _finite(s.error("slope")), 0.10 * cands[best])
        v, note = "fail", (f"{FAILS}not logarithmic: a power law fits <R^2> better (chi2/dof {pow_fit.chi2_red:.3g} "
                           f"against {log_fit.chi2_red:.3g} for the log law)")
    return Check("log-msd", v, expected=cands[best], measured=s["slope"], error=s.error("slope"),
                 tolerance=tol,
                 reason=with_note(f"slope of <R^2> vs ln t for t >= 30 tau0 against 6 D0 tau0 with tau_v '{best}' "
                         f"({'the nearest to the beta of the velocity correlations' if supported else 'the nearest to the slope'}) "
                         "(candidates: " + ", ".join(f"{n} {v:.4g}" for n, v in cands.items()) + "); "
                         f"chi2/dof log law {log_fit.chi2_red:.3g} vs power law {pow_fit.chi2_red:.3g} "
                         f"({'log law better' if log_better else 'a power law fits better: not logarithmic'}); "
                         f"tolerance {level_text(R2.shape[0], v)} (+) 10 % (issue 4 acceptance)", note))


# ------------------------------------------------------------------ time-averaged MSD, constant eps
def check_tamsd_delta_over_t(ds, spec, kp, hom) -> list[Check]:
    if kp is None:
        return [not_applicable("tamsd-delta-over-t", "Delta/t scaling is for constant eps < 1"),
                not_applicable("tamsd-aging", "1/t aging is for constant eps < 1")]
    if "tamsd_replica" not in ds:
        return [not_applicable(n, "dataset has no uniform grid (TAMSD)") for n in ("tamsd-delta-over-t",
                                                                                   "tamsd-aging")]
    lengths, lags = ds.length.values, ds.lag.values
    gate = [hom.gate(n, float(lengths[-1]), "the time-averaged MSD") for n in ("tamsd-delta-over-t",
                                                                               "tamsd-aging")]
    if gate[0]:
        return gate
    per = ds.tamsd_replica.values  # (R, length, lag)
    t = lengths[-1]
    m = (lags >= 10 * kp.tau0) & (lags <= t / 10)
    out = []
    if m.sum() < 3:
        out.append(not_applicable("tamsd-delta-over-t",
                                  f"needs >= 3 lags in [10 tau0, t/10] = [{10 * kp.tau0:.3g}, {t / 10:.3g}]"))
    else:
        e, err = slope_jackknife(lags, per[:, -1, :], m)
        v, tol, note = agree(e - 1, err, EXPONENT_ACCURACY, per.shape[0])
        out.append(Check("tamsd-delta-over-t", v, expected=1.0, measured=e, error=err,
                         tolerance=tol,
                         reason=with_note(f"d ln<delta^2>/d ln Delta at t = {t:.3g} over Delta in [10 tau0, t/10]; "
                                 f"jackknife over replicas; tolerance {level_text(per.shape[0], v)} (+) 0.1 (issue 4 "
                                 "acceptance)", note)))
    # aging: exponent in t at a fixed lag tau0 << Delta
    j = int(np.argmin(np.abs(lags - 10 * kp.tau0)))
    mt = lengths >= 10 * lags[j]
    if mt.sum() < 3:
        out.append(not_applicable("tamsd-aging", "needs >= 3 lengths t >= 10 Delta"))
    else:
        e, err = slope_jackknife(lengths, per[:, :, j], mt)
        v, tol, note = agree(e + 1, err, EXPONENT_ACCURACY, per.shape[0])
        out.append(Check("tamsd-aging", v, expected=-1.0, measured=e, error=err,
                         tolerance=tol,
                         reason=with_note(f"d ln<delta^2>/d ln t at Delta = {lags[j]:.3g} over t >= 10 Delta; "
                                 f"jackknife over replicas; tolerance {level_text(per.shape[0], v)} (+) 0.1", note)))
    return out


def check_tamsd_full(ds, spec, kp, hom) -> Check:
    if kp is None or "tamsd" not in ds:
        return not_applicable("tamsd-full-fit", "needs constant eps < 1 and a TAMSD")
    lags, t_len = ds.lag.values, float(ds.length.values[-1])
    gate = hom.gate("tamsd-full-fit", t_len, "the time-averaged MSD")
    if gate:
        return gate
    y, e = ds.tamsd.values[-1], ds.tamsd_sem.values[-1]
    try:
        fit = fit_tamsd_model(theory_tamsd, lags, t_len, y, e, p0=(kp.tau0, kp.tau_v0, kp.D0),
                              bounds=([1e-3, 1e-3, 1e-3], [1e6, 1e6, 1e6]))
    except (RuntimeError, ValueError) as exc:  # no S1-S3 curve comes near the data: that is the finding
        return Check("tamsd-full-fit", "fail", expected="an S1-S3 curve", tolerance=3.0,
                     reason=(f"no curve of Eqs. S1-S3 fits <delta^2(Delta)> at t = {t_len:.3g}: the least-squares "
                             f"fit from kinetic theory's tau0, tau_v, D0 did not converge ({str(exc).splitlines()[0]})"))
    ok_pts = np.isfinite(y) & np.isfinite(e) & (e > 0)
    pull = np.abs(y[ok_pts] - theory_tamsd(lags[ok_pts], t_len, *fit.values)) / e[ok_pts]
    p = fit.params
    # the pulls' errors are the TAMSD's SE: over replicas when R >= 2 (Student t), else over particles
    R = ds.tamsd_replica.shape[0] if "tamsd_replica" in ds else None
    # the 3-sigma level shared over the lags (Bonferroni), as haff-local-tau0 shares it over its intervals: the
    # largest of ~20-50 pulls of a right curve passes 3 in 5-13 % of runs
    v, note = decide(lambda k: pull.max() <= k, R, n_tests=pull.size)
    k = shown_level(v, R, pull.size)  # the level the verdict turns on
    return Check("tamsd-full-fit", v, expected=f"max |pull| <= {k:.3g}",
                 measured=float(pull.max()), tolerance=k,
                 reason=with_note(f"best fit of Eqs. S1-S3 to <delta^2(Delta)> at t = {t_len:.3g} (as Fig. S1): "
                         f"tau0 = {p['tau0']:.4g} +- {fit.error('tau0'):.2g}, tau_v = {p['tau_v0']:.4g} +- "
                         f"{fit.error('tau_v0'):.2g}, D0 = {p['D0']:.4g} +- {fit.error('D0'):.2g}, "
                         f"chi2/dof {fit.chi2_red:.3g}; kinetic theory tau0 = {kp.tau0:.4g}; the largest pull of "
                         f"{pull.size} lags against the 3-sigma level shared over them ({k:.3g} sigma"
                         + (", Student t" if v != "inconclusive" and R is not None and R >= 2 else "") + ")", note))


# ------------------------------------------------------------------ viscoelastic
def check_visco_cooling(ds, spec, vp, hom) -> Check:
    """T ~ t^(-5/3) for t >> tau0 (main text; Brilliantov-Poeschel, leading order in c1)."""
    name = "visco-cooling"
    if vp is None:
        return not_applicable(name, "the t^(-5/3) law is for viscoelastic restitution")
    t, T = sampled_temperature(ds)
    t_lo, t_hi = 30 * vp.tau0, hom.limit(float(t[-1]))
    m = (t >= t_lo) & (t <= t_hi)
    if m.sum() < 5:
        return (hom.gate(name, 100 * vp.tau0, "the late-time cooling law")
                or not_applicable(name, f"needs >= 5 samples in [30 tau0, t_end] (tau0 = {vp.tau0:.3g})"))
    e, err = slope_jackknife(t, T, m)
    # the exponent of T0 (1 + t/tau0)^(-5/3) over the same window (-> -5/3 for t >> tau0)
    expected = float(np.polyfit(np.log(t[m]), np.log1p(t[m] / vp.tau0) * (-5.0 / 3.0), 1)[0])
    T_lo = float(np.nanmean(T[:, m][:, 0]))
    # the law is leading order in c1: next-order terms are O(c1 (T/m)^(1/10)) relative, at the window's start
    model = 5.0 / 3.0 * spec.restitution.c1 * (T_lo / spec.system.mass) ** 0.1
    v, tol, note = agree(e - expected, err, model, T.shape[0])
    return Check(name, v, expected=expected, measured=e, error=err, tolerance=tol,
                 reason=with_note(f"d ln T / d ln t over t in [{t[m][0]:.3g}, {t[m][-1]:.3g}] (>= 30 tau0, tau0 = "
                         f"{vp.tau0:.3g} leading order in c1) against (1 + t/tau0)^(-5/3) over the same window; "
                         f"jackknife over replicas; tolerance {level_text(T.shape[0], v)} (+) 5/3 c1 (T/m)^(1/10) (next order "
                         "in c1)", note))


def visco_crossover_lag(vp, t):
    """Delta_c = tau_v(0) (t/tau0)^(5/6): below it the Delta^(7/6)/t bound (S13: k2 range), above it the
    SBM bound Delta/t^(5/6) (S18); ballistic lags end near it too (tau_v grows as t^(5/6))."""
    return vp.tau_v0 * (t / vp.tau0) ** (5.0 / 6.0)


def visco_aging_verdict(early, late, replicas) -> tuple[str, str]:
    """(verdict, note) of ``tamsd-visco-aging`` from the (slope, error) of the early and late halves: the exponent
    must fall (late < early, by more than k errors of the difference), not below -1 (late >= -1 within k errors),
    from above -1.

    The two tests have opposite senses: the drift is resolved for k < k1, the floor kept for k >= k2, so the check
    passes at the levels k in [k2, k1). It passes when both the face level and the Student-t level lie there, fails
    when no level between them does, and is inconclusive otherwise (:func:`decide` asks one question that a wider
    level makes easier).  With R replicas the levels are 3 and the Student-t quantile."""
    if not early[0] > -1.0:
        return "fail", f"{FAILS}the early exponent {early[0]:.3f} is already below -1"
    drift, fall, floor_err = math.hypot(_finite(early[1]), _finite(late[1])), early[0] - late[0], _finite(late[1])
    k1 = fall / drift if drift > 0 else (math.inf if fall > 0 else -math.inf)
    k2 = (-1.0 - late[0]) / floor_err if floor_err > 0 else (-math.inf if late[0] >= -1.0 else math.inf)

    def passes(k):
        return k2 <= k < k1

    def decided(kf, kt):  # both levels pass, or no level between them does
        return (passes(kf) and passes(kt)) or not max(k2, kf) < min(k1, kt)

    k_face, k_t = student_t_levels(replicas, 3.0, 1)
    resolved = f"the drift is resolved up to {k1:.3g} sigma and the floor at -1 kept from {k2:.3g} sigma"
    if decided(k_face, k_t):  # both levels pass, or none between them does
        return ("pass", "") if passes(k_face) else (
            "fail", f"{FAILS}no level from {k_face:.3g} to {k_t:.3g} sigma passes both: {resolved}")
    return "inconclusive", (f"inconclusive: {remedy_text(replicas_until(decided, replicas))}; {replicas} give a "
                            f"{k_t:.3g}-sigma Student-t level, and {resolved}")


def check_visco_bounds(ds, spec, vp, hom) -> list[Check]:
    names = ("tamsd-visco-bounds", "tamsd-visco-aging")
    if vp is None:
        return [not_applicable(n, "the Delta^(7/6)/t and Delta/t^(5/6) bounds are for viscoelastic restitution")
                for n in names]
    if "tamsd_replica" not in ds:
        return [not_applicable(n, "dataset has no uniform grid (TAMSD)") for n in names]
    lengths, lags = ds.length.values, ds.lag.values
    gate = [hom.gate(n, float(lengths[-1]), "the time-averaged MSD") for n in names]
    if gate[0]:
        return gate
    per = ds.tamsd_replica.values
    t = float(lengths[-1])
    out = []
    lo = visco_crossover_lag(vp, t)
    m = (lags >= lo) & (lags <= t / 10)
    if m.sum() < 3:
        out.append(not_applicable(names[0], f"needs >= 3 lags in [Delta_c, t/10] = [{lo:.3g}, {t / 10:.3g}]"))
    else:
        e, err = slope_jackknife(lags, per[:, -1, :], m)
        idx = np.nonzero(m)[0]
        half = len(idx) // 2
        parts = [slope_jackknife(lags, per[:, -1, :], np.isin(np.arange(len(lags)), p))
                 for p in (idx[:half + 1], idx[half:])]
        R = per.shape[0]

        def within_bounds(k):
            return all(1.0 - k * _finite(pe) <= pv <= 7.0 / 6.0 + k * _finite(pe) for pv, pe in [(e, err), *parts])

        v, note = decide(within_bounds, R)
        # the row shows the window the verdict turns on: on a pass the whole one; else the one furthest outside
        # the bounds at the level that decides (face value for an inconclusive check, else Student t)
        k = shown_level(v, R)
        windows = [("the whole window", e, err), ("the early half", *parts[0]), ("the late half", *parts[1])]

        def outside(w):  # how far a window's exponent lies beyond the bounds at level k; NaN: furthest
            x = max(1.0 - k * _finite(w[2]) - w[1], w[1] - 7.0 / 6.0 - k * _finite(w[2]))
            return x if math.isfinite(x) else math.inf

        shown, e_shown, err_shown = windows[0] if v == "pass" else max(windows, key=outside)
        if v == "inconclusive" and shown != windows[0][0]:  # the summary quotes the note: say which window
            note += f"; shown: {shown}"
        if v == "fail":
            note = (f"{FAILS}{shown}'s exponent {e_shown:.3f} +- {err_shown:.2g} lies outside [1, 7/6] by more than "
                    f"{k:.3g} sigma")
        out.append(Check(names[0], v, expected="1 <= exponent <= 7/6", measured=e_shown, error=err_shown,
                         tolerance=k * _finite(err_shown),
                         reason=with_note(f"shown: {shown}; "
                                 f"d ln<delta^2>/d ln Delta at t = {t:.3g} over Delta in [Delta_c, t/10] = "
                                 f"[{lo:.3g}, {t / 10:.3g}], Delta_c = tau_v(0) (t/tau0)^(5/6) (S13): lying "
                                 "between the bounds Delta^(7/6)/t (S16) and Delta/t^(5/6) (S18) means an "
                                 "exponent between 7/6 and 1; halves of the window: "
                                 + ", ".join(f"{pv:.3f} +- {pe:.2g}" for pv, pe in parts)
                                 + f"; jackknife over replicas; tolerance {level_text(R, v)} (the bounds are the paper's)",
                                 note)))
    # exponent in t at a fixed lag: from -5/6 (SBM regime, Delta >> Delta_c(t)) towards -1 (t large)
    j = int(np.argmin(np.abs(lags - vp.tau0)))
    mt = (lengths >= max(10 * lags[j], 10 * vp.tau0)) & np.all(np.isfinite(per[:, :, j]), axis=0)
    idx = np.nonzero(mt)[0]
    if len(idx) < 5:
        out.append(not_applicable(names[1], f"needs >= 5 lengths t >= max(10 Delta, 10 tau0) at Delta = "
                                            f"{lags[j]:.3g}"))
        return out
    half = len(idx) // 2
    early = slope_jackknife(lengths, per[:, :, j], np.isin(np.arange(len(lengths)), idx[:half + 1]))
    late = slope_jackknife(lengths, per[:, :, j], np.isin(np.arange(len(lengths)), idx[half:]))
    R = per.shape[0]
    v, note = visco_aging_verdict(early, late, R)
    out.append(Check(names[1], v, expected=f"-1 <= late < early ({early[0]:.3f})", measured=late[0],
                     error=late[1],
                     tolerance=shown_level(v, R) * _finite(late[1]),
                     reason=with_note(f"d ln<delta^2>/d ln t at Delta = {lags[j]:.3g} (~ tau0): early half of t in "
                             f"[{lengths[idx[0]]:.3g}, {lengths[idx[half]]:.3g}] {early[0]:.3f} +- {early[1]:.2g}, "
                             f"late half [{lengths[idx[half]]:.3g}, {lengths[idx[-1]]:.3g}] {late[0]:.3f} +- "
                             f"{late[1]:.2g}: the exponent must fall by > {level_text(R)} (from -5/6 towards -1, Fig. 3 "
                             "inset) and not below -1; a constant-eps 1/t law has no drift; jackknife over replicas",
                             note)))
    return out


# ------------------------------------------------------------------ ergodicity
def check_ergodicity(ds, spec, hom) -> Check:
    """eps = 1: <delta^2(Delta)> = <R^2(Delta)>; eps < 1: they differ."""
    if spec.model != "edmd":
        return not_applicable("ergodic-control", "the SBM model is checked against its own theory")
    elastic = spec.restitution.law == "constant" and spec.restitution.value == 1.0
    name = "ergodic-control" if elastic else "nonergodic"
    if "tamsd" not in ds:
        return not_applicable(name, "dataset has no TAMSD (no uniform grid)")
    lags, t_len = ds.lag.values, float(ds.length.values[-1])
    gate = hom.gate(name, t_len, "the time-averaged MSD")
    if gate:
        return gate
    j = int(np.argmin(np.abs(lags - t_len / 100)))
    lag = lags[j]
    d2, d2e = float(ds.tamsd.values[-1, j]), float(ds.tamsd_sem.values[-1, j])
    time = ds.time.values
    R2 = np.array([np.interp(lag, time, r) for r in ds.msd.values])
    r2, r2e = R2.mean(), (R2.std(ddof=1) / math.sqrt(len(R2)) if len(R2) > 1 else 0.0)
    diff, err = d2 - r2, math.hypot(d2e, r2e)

    def shown(v):  # the tolerance at the level a row shows
        return shown_level(v, len(R2)) * err + 0.02 * r2  # 2 %: <R^2> interpolated on the log grid

    if elastic:
        v, note = decide(lambda k: abs(diff) <= k * err + 0.02 * r2, len(R2))
        return Check(name, v, expected=r2, measured=d2, error=err, tolerance=shown(v),
                     reason=with_note(f"eps = 1: <delta^2> at Delta = {lag:.3g}, t = {t_len:.3g} equals <R^2(Delta)>; "
                                      f"tolerance {level_text(len(R2), v)} + 2 % (interpolation of <R^2> on the log grid)",
                                      note))
    v, note = decide(lambda k: abs(diff) > k * err + 0.02 * r2, len(R2))
    return Check(name, v, expected=f"!= {r2:.4g}", measured=d2, error=err, tolerance=shown(v),
                 reason=with_note(f"eps < 1: <delta^2> at Delta = {lag:.3g}, t = {t_len:.3g} differs from <R^2(Delta)> "
                                  f"by more than {level_text(len(R2), v)} + 2 % (interpolation of <R^2> on the log grid)",
                                  note))
