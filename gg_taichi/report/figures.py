"""Figures of one dataset (or of an EDMD/SBM pair), each with its theory and a caption.

Every figure returns ``(caption, base64 PNG)``, or, through :func:`cite`, also the names of the checks
whose measured values end its caption (:func:`with_findings`): the caption says what the reader should see
and, from the check, what was measured. Error bars are one standard error over replicas (the analysis
module's convention); axes carry the symbols and the simulation units of the
spec (lengths in box units, energy with k_B = 1, time = length sqrt(mass/energy)).

Figures: T(t) with Haff's law (Eq. 1) or T ~ (1+t/tau0)^(-5/3), residuals below;
Fig. 2 top/bottom (constant eps) or Fig. 3 top/bottom with the inset
(viscoelastic); Fig. S1 (<delta^2>/Delta with Eqs. S1-S3 or S10-S11); velocity
correlations against Eq. 5; EB(Delta); the HCS monitor; the stability
invariants of hard cases; SBM datasets against their exact theory; EDMD against
SBM on the same scene.
"""

import math

import numpy as np

from .. import theory
from ..analysis import velocity_correlation
from ..analysis.resampling import mean_sem
from ..sbm.law import law_from_spec
from ..theory import (
    carnahan_starling_z,
    collision_time,
    sbm_msd,
    sbm_tamsd,
    sbm_velocity_variance,
    tamsd,
    volume_fraction,
)
from .checks import visco_crossover_lag
from .common import finite_times, is_elastic, scene
from .homogeneity import THRESHOLD
from .plotting import errorbar, new_figure, png
from .summary import reading


# ------------------------------------------------------------------ captions from the checks
def _check_sentence(checks, name) -> str:
    """What the check behind a figure found, in its own numbers (empty if the check did not run)."""
    c = (checks or {}).get(name)
    if c is None:
        return ""

    return f" The {name} check: {reading(c)}"


def cite(caption: str, b64: str, *names: str) -> tuple:
    """A figure whose caption ends with what the checks ``names`` measured: :func:`with_findings` adds it once
    the checks have run (the figure is drawn while they run, so it cannot wait for them)."""
    return caption, b64, names


def with_findings(figs, checks=None) -> list[tuple[str, str]]:
    """(caption, base64 PNG) pairs of figures (pairs, or :func:`cite` triples), each cited check's reading
    appended to its caption; ``checks`` a list of :class:`.Check` (None: the checks did not run)."""
    by_name = {c.name: c for c in checks} if checks else {}
    return [(f[0] + "".join(_check_sentence(by_name, n) for n in (f[2] if len(f) > 2 else ())), f[1]) for f in figs]


# ------------------------------------------------------------------ temperature


def _residual_text(t, rel, err, law_name) -> str:
    """The measured relative residuals, in words: their largest excursion and whether the error bars cover it."""
    ok = np.isfinite(rel)
    if not ok.any():
        return ""
    i = int(np.nanargmax(np.where(ok, np.abs(rel), -1)))
    covered = np.abs(rel[ok]) <= 3 * np.nan_to_num(err[ok]) + 1e-12
    if covered.all():
        return (f" The data follow {law_name} within 3 error bars at every sample (largest residual "
                f"{100 * rel[i]:+.2g} % at t = {t[i]:.3g}).")
    return (f" The residuals reach {100 * rel[i]:+.2g} % at t = {t[i]:.3g}: beyond the error bars at "
            f"{int((~covered).sum())} of {int(ok.sum())} samples.")


def fig_temperature(ds, spec, kp, vp):
    k = finite_times(ds) + 1
    t = ds.time.values[1:k]
    T = ds.temperature.values[:, 1:k]
    T0 = spec.initial.temperature
    fig, (a, b) = new_figure(2, 1, figsize=(6.4, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
    Tm, Te = errorbar(a, t, T, label="EDMD (bars: 1 SE over replicas)")
    law = None
    if kp is not None:
        law = theory.haff_temperature(t, T0, kp.tau0)
        a.plot(t, law, "r-", label=rf"Haff, Eq. 1 ($\tau_0$ = {kp.tau0:.3g}, kinetic theory)")
        tl = t[t >= kp.tau0]  # long-time laws: drawn for t >= tau0
        a.plot(tl, theory.viscoelastic_temperature_long_time(tl, T0, kp.tau0), "c:", lw=1,
               label=r"$t^{-5/3}$ (viscoelastic law, reference)")
        what = "Haff's law"
    elif vp is not None:
        law = theory.viscoelastic_temperature(t, T0, vp.tau0)
        a.plot(t, law, "r-", label=rf"$T_0(1+t/\tau_0)^{{-5/3}}$ ($\tau_0$ = {vp.tau0:.3g}, leading order in $c_1$)")
        tl = t[t >= vp.tau0]
        a.plot(tl, theory.haff_temperature_long_time(tl, T0, vp.tau0), "c:", lw=1,
               label=r"$t^{-2}$ (Haff's long-time law, reference)")
        what = "the viscoelastic t^(-5/3) law"
    else:
        a.axhline(T0, color="r", label=r"$T_0$ (elastic: constant)")
        law = np.full_like(t, T0)
        what = "a constant temperature (elastic)"
    a.set(xscale="log", yscale="log", ylabel=r"granular temperature $T(t)$ [energy]")
    a.legend(fontsize=8)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel, rel_err = Tm / law - 1, Te / law
        b.errorbar(t, rel, np.nan_to_num(rel_err), fmt="o", ms=3)
    b.axhline(0, color="r")
    b.set(xscale="log", xlabel=r"time $t$ [time]", ylabel=r"$T/T_{\rm theory}-1$ [1]")
    expectation = {"Haff's law": " Kinetic theory's tau0 is accurate to ~3 % (Enskog chi, Sonine a2).",
                   "the viscoelastic t^(-5/3) law": " The law is leading order in c1: the data may leave it by "
                                                    "the next order, which the visco-cooling check allows for.",
                   }.get(what, "")
    check = "haff-law" if kp is not None else ("visco-cooling" if vp is not None else "energy-conserved")
    return cite(f"Granular temperature against {what} (red line), relative residuals below; the dotted line is "
                f"the other cooling law, for contrast.{_residual_text(t, rel, rel_err, what)}{expectation}",
                png(fig), check)


# ------------------------------------------------------------------ Fig. 2 / Fig. 3 top
def _msd_axes(ax, ds, k):
    t = ds.time.values[1:k]
    errorbar(ax, t, ds.msd.values[:, 1:k], fmt="o", color="tab:blue", label=r"$\langle R^2(t)\rangle$ EDMD")
    if "tamsd" in ds:
        lags, t_len = ds.lag.values, float(ds.length.values[-1])
        y, e = ds.tamsd.values[-1], ds.tamsd_sem.values[-1]
        ok = np.isfinite(y)
        ax.errorbar(lags[ok], y[ok], np.nan_to_num(e[ok]), fmt="s", ms=3, color="k",
                    label=rf"$\langle\overline{{\delta^2(\Delta)}}\rangle$, $t$ = {t_len:.3g}")
    return t


def fig2_top(ds, spec, kp):
    fig, ax = new_figure(figsize=(6.6, 4.8))
    k = finite_times(ds) + 1
    t = _msd_axes(ax, ds, k)
    v0sq = 3 * spec.initial.temperature / spec.system.mass
    ax.plot(t[t < 10 * kp.tau_c0], v0sq * t[t < 10 * kp.tau_c0] ** 2, "g--", lw=1,
            label=r"ballistic $3(T_0/m)\,t^2$")
    for name, tv in kp.tau_v_candidates.items():
        D0 = spec.initial.temperature * tv / spec.system.mass
        ax.plot(t, theory.msd(t, kp.tau0, tv, D0), lw=1, label=rf"Eq. 6, $\tau_v$ {name}")
    tl = t[t > 3 * kp.tau0]
    ax.plot(tl, theory.msd_long_time(tl, kp.tau0, kp.D0), "r:", lw=1.5, label=r"log law $6D_0\tau_0\ln(t/\tau_0)$")
    if "tamsd" in ds:
        lags, t_len = ds.lag.values, float(ds.length.values[-1])
        ax.plot(lags, theory.tamsd(lags, t_len, kp.tau0, kp.tau_v0, kp.D0), "k--", lw=1, label="Eqs. S1-S3")
        ll = lags[(lags > kp.tau0) & (lags < t_len / 3)]
        ax.plot(ll, theory.tamsd_asymptote(ll, t_len, kp.tau0, kp.tau_v0, kp.D0), "m:", lw=1.5,
                label=r"$\Delta/t$: $6D_0\tau_0C(\beta)\Delta/t$ (S9)")
    ax.set(xscale="log", yscale="log", xlabel=r"time $t$, lag $\Delta$ [time]", ylabel=r"MSD [length$^2$]")
    ax.legend(fontsize=7, ncol=2)
    return ("Fig. 2 top: the ensemble MSD is ballistic (t^2, green) then logarithmic (red dotted, Eq. 6); the "
            "time-averaged MSD at the longest trajectory is ballistic at short lags, then grows like Delta/t "
            "(magenta, S9) and stays far below <R^2>: nonergodicity. Lines: the paper's theory with the "
            "kinetic-theory tau0, tau_v and D0 (one curve per tau_v candidate).", png(fig))


def fig3_top(ds, spec, vp):
    fig, ax = new_figure(figsize=(6.6, 4.8))
    k = finite_times(ds) + 1
    t = _msd_axes(ax, ds, k)
    tl = t[t > 3 * vp.tau0]
    tv = t[t >= vp.tau0]  # the t^(1/6) clock is the long-time form: drawn for t >= tau0
    ax.plot(tv, theory.viscoelastic_msd(tv, vp.tau0, vp.tau_v0, vp.D0), "b-", lw=1,
            label=r"$6D_0[\tau-\tau_v(1-e^{-\tau/\tau_v})]$, $\tau=6\tau_0^{5/6}t^{1/6}$")
    ax.plot(tl, theory.viscoelastic_msd_long_time(tl, vp.tau0, vp.D0), "r:", lw=1.5,
            label=r"$t^{1/6}$: $36D_0\tau_0^{5/6}t^{1/6}$")
    if "tamsd" in ds:

        lags, t_len = ds.lag.values, float(ds.length.values[-1])
        y = ds.tamsd.values[-1]
        dc = visco_crossover_lag(vp, t_len)
        ll = lags[(lags > vp.tau_v0) & (lags < t_len / 3)]
        ax.plot(ll, theory.viscoelastic_tamsd_sbm_asymptote(ll, t_len, vp.tau0, vp.D0), "m--", lw=1,
                label=r"bound $\Delta/t^{5/6}$ (S18, amplitude $36D_0\tau_0^{5/6}$)")
        j = int(np.argmin(np.abs(lags - dc)))
        if np.isfinite(y[j]):  # S16's amplitude is left open by the paper: drawn through the data at Delta_c
            amp = y[j] * t_len / lags[j] ** (7.0 / 6.0)
            ax.plot(ll, theory.viscoelastic_bound_ballistic(ll, t_len, amp), "g--", lw=1,
                    label=r"bound $\Delta^{7/6}/t$ (S16, through the data at $\Delta_c$)")
        ax.axvline(dc, color="0.6", lw=0.8, ls=":")
    ax.set(xscale="log", yscale="log", xlabel=r"time $t$, lag $\Delta$ [time]", ylabel=r"MSD [length$^2$]")
    ax.legend(fontsize=7)
    return ("Fig. 3 top (viscoelastic): <R^2(t)> approaches t^(1/6) for t >> tau0 (red dotted); the "
            "time-averaged MSD lies between the dashed bounds Delta^(7/6)/t and Delta/t^(5/6) past the crossover "
            "lag Delta_c = tau_v(0) (t/tau0)^(5/6) (grey line), without one universal slope.", png(fig))


def fig_msd_elastic(ds, spec):
    """eps = 1 (ergodic control): ballistic t^2, then diffusive 6 D t; <delta^2> on top of <R^2>."""
    fig, ax = new_figure(figsize=(6.6, 4.8))
    k = finite_times(ds) + 1
    t = _msd_axes(ax, ds, k)
    s, T0 = spec.system, spec.initial.temperature
    tau_v = theory.velocity_time(float(collision_time(s.n_particles, s.box_length, s.radius, s.mass, T0)))
    ax.plot(t, theory.elastic_msd(t, tau_v, theory.initial_diffusivity(T0, tau_v, s.mass)), "r-", lw=1,
            label=r"$6D[t-\tau_v(1-e^{-t/\tau_v})]$, Enskog $D=T_0\tau_v/m$")
    ax.set(xscale="log", yscale="log", xlabel=r"time $t$, lag $\Delta$ [time]", ylabel=r"MSD [length$^2$]")
    ax.legend(fontsize=7)
    return ("Elastic control: the ensemble MSD is ballistic, then diffusive (6 D t, Enskog D); the "
            "time-averaged MSD lies on top of it (ergodic), unlike the cooling gas.", png(fig))


# ------------------------------------------------------------------ Fig. 2 / Fig. 3 bottom
def _aging_lines(ax, ds):
    lags, lengths = ds.lag.values, ds.length.values
    picks = np.unique(np.linspace(0, len(lags) - 1, 6).astype(int))[1:-1]
    for j in picks:
        y = ds.tamsd.values[:, j]
        ok = np.isfinite(y)
        ax.errorbar(lengths[ok], y[ok], np.nan_to_num(ds.tamsd_sem.values[ok, j]), fmt="o-", ms=3,
                    label=rf"$\Delta$ = {lags[j]:.3g}")
    return picks


def fig2_bottom(ds, spec, kp):
    fig, ax = new_figure(figsize=(6.6, 4.6))
    picks = _aging_lines(ax, ds)
    lengths, lags = ds.length.values, ds.lag.values
    for n, j in enumerate(picks):
        tt = lengths[lengths >= 10 * lags[j]]
        if len(tt):
            ax.plot(tt, theory.tamsd_asymptote(lags[j], tt, kp.tau0, kp.tau_v0, kp.D0), "k:", lw=1,
                    label=r"slope $-1$: $6D_0\tau_0C(\beta)\Delta/t$ (S9)" if n == 0 else None)
    ax.set(xscale="log", yscale="log", xlabel=r"trajectory length $t$ [time]",
           ylabel=r"$\langle\overline{\delta^2(\Delta)}\rangle$ [length$^2$]")
    ax.legend(fontsize=7)
    return ("Fig. 2 bottom: aging. At fixed lag the time-averaged MSD falls like 1/t once t >> Delta "
            "(dotted lines of slope -1, S9 with kinetic theory): the longer the gas has cooled, the slower its "
            "particles.", png(fig))


def fig3_bottom(ds, spec, vp):
    fig, ax = new_figure(figsize=(6.6, 4.6))
    picks = _aging_lines(ax, ds)
    lengths, lags = ds.length.values, ds.lag.values
    y_ref = np.nanmax(ds.tamsd.values[-1, picks[0]])
    tt = lengths[lengths >= 10 * lags[picks[0]]]
    if len(tt):
        ax.plot(tt, y_ref * (tt / tt[-1]) ** (-5.0 / 6.0) * 3, "m--", lw=1, label=r"slope $-5/6$")
        ax.plot(tt, y_ref * (tt / tt[-1]) ** -1.0 / 3, "g--", lw=1, label=r"slope $-1$")
    ax.set(xscale="log", yscale="log", xlabel=r"trajectory length $t$ [time]",
           ylabel=r"$\langle\overline{\delta^2(\Delta)}\rangle$ [length$^2$]")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    inset = ax.inset_axes([0.1, 0.08, 0.36, 0.32])  # lower left: empty in log-log (short t, small values)
    j = int(np.argmin(np.abs(lags - vp.tau0)))
    per = ds.tamsd_replica.values[:, :, j] if "tamsd_replica" in ds else ds.tamsd.values[None, :, j]
    m = (lengths >= 3 * lags[j]) & np.all(np.isfinite(per), axis=0)
    if m.sum() >= 3:
        lx = np.log(lengths[m])
        slopes = np.array([np.gradient(np.log(r[m]), lx) for r in per])
        mean, sem = mean_sem(slopes)
        inset.errorbar(lengths[m], mean, np.nan_to_num(sem), fmt="o-", ms=2)
    inset.axhline(-5.0 / 6.0, color="m", ls="--", lw=1)
    inset.axhline(-1.0, color="g", ls="--", lw=1)
    inset.set_xscale("log")
    inset.set_title(rf"local slope in $t$, $\Delta$ = {lags[j]:.3g}", fontsize=7)
    inset.tick_params(labelsize=6)
    return ("Fig. 3 bottom (viscoelastic): the time-averaged MSD against the trajectory length at fixed lags; "
            "the inset shows the local slope d ln<delta^2>/d ln t at Delta ~ tau0 moving from -5/6 (magenta) "
            "towards -1 (green) as t grows.", png(fig))


# ------------------------------------------------------------------ Fig. S1
def fig_s1(ds, spec, kp, vp):
    fig, ax = new_figure(figsize=(6.6, 4.6))
    lags, lengths = ds.lag.values, ds.length.values
    from matplotlib import rcParams

    colors = rcParams["axes.prop_cycle"].by_key()["color"]
    for n, i in enumerate(sorted({len(lengths) - 1, len(lengths) // 2, (3 * len(lengths)) // 4})):
        t_len = float(lengths[i])
        y, e = ds.tamsd.values[i], ds.tamsd_sem.values[i]
        ok = np.isfinite(y) & (lags <= t_len)
        if ok.sum() < 2:
            continue
        c = colors[n % len(colors)]
        ax.errorbar(lags[ok], y[ok] / lags[ok], np.nan_to_num(e[ok]) / lags[ok], fmt="o-", ms=3, lw=0.6, color=c,
                    label=rf"EDMD, $t$ = {t_len:.3g}")
        d = lags[ok]
        if kp is not None:
            th = theory.tamsd(d, t_len, kp.tau0, kp.tau_v0, kp.D0)
            ax.plot(d, th / d, "-", color=c, lw=1.2, label="Eqs. S1-S3 (kinetic theory)" if n == 0 else None)
        else:
            th = theory.viscoelastic_tamsd(d, t_len, vp.tau0, vp.tau_v0, vp.D0)
            ax.plot(d, th / d, "-", color=c, lw=1.2, label="Eqs. S10-S11 (kinetic theory)" if n == 0 else None)
            th2 = theory.viscoelastic_tamsd(d, t_len, 25.0, 2.0, 2.0)
            ax.plot(d, th2 / d, "--", color=c, lw=1, label=r"S10-S11, paper's $\tau_0$=25, $\tau_v$=2, $D_0$=2"
                    if n == 0 else None)
            dd = d[d > vp.tau_v0 * (t_len / vp.tau0) ** (5 / 6)]
            if len(dd):
                ax.plot(dd, theory.viscoelastic_tamsd_sbm_asymptote(dd, t_len, vp.tau0, vp.D0) / dd, ":",
                        color=c, lw=1, label=r"$\Delta/t^{5/6}$ asymptote (S18)" if n == 0 else None)
    ax.set(xscale="log", yscale="log", xlabel=r"lag $\Delta$ [time]",
           ylabel=r"$\langle\overline{\delta^2(\Delta)}\rangle/\Delta$ [length$^2$/time]")
    ax.legend(fontsize=7)
    full = "S1-S3" if kp is not None else "S10-S11"
    return (f"Fig. S1: the time-averaged MSD divided by the lag, with the full expression (Eqs. {full}). A plateau "
            "is the Delta/t law (constant eps); a slow rise like Delta^(1/6) is the viscoelastic transient. The "
            "solid lines use kinetic theory, not a fit.", png(fig))


# ------------------------------------------------------------------ velocity correlations
def fig_velocity(ds, spec, kp, vp):
    k = finite_times(ds) + 1
    t = ds.time.values[:k]
    est = velocity_correlation(ds.velocity.values[:, :k], 0, normalize=True)
    fig, ax = new_figure(figsize=(6.4, 4.4))
    ok = (t > 0) & (est.mean > 0)
    ax.errorbar(t[ok], est.mean[ok], np.nan_to_num(est.sem[ok]), fmt="o", ms=3, label="EDMD")
    tt = t[t > 0]
    if kp is not None:
        for name, tv in kp.tau_v_candidates.items():
            c = theory.velocity_correlation(0.0, tt, kp.tau0, tv,
                                            theory.initial_diffusivity(spec.initial.temperature, tv, spec.system.mass))
            ax.plot(tt, c / (spec.initial.temperature / spec.system.mass), lw=1, label=rf"Eq. 5, $\tau_v$ {name}")
        law = "Eq. 5, C(0,t)/C(0,0) = (1 + t/tau0)^(-beta-1)"
    elif vp is not None:
        ax.plot(tt, theory.viscoelastic_velocity_correlation(tt, vp.tau0, vp.tau_v0), "r-", lw=1,
                label=r"$\sqrt{T/T_0}\,e^{-\tau(t)/\tau_v}$, $\tau = 6\tau_0[(1+t/\tau_0)^{1/6}-1]$")
        law = "the rescaled-time exponential of the viscoelastic clock (Eq. 5's analogue)"
    else:
        law = "exp(-t/tau_v) for the elastic gas"
    ax.set(xscale="log", yscale="log", ylim=(max(1e-4, np.nanmin(est.mean[ok]) / 2) if ok.any() else 1e-4, 1.5),
           xlabel=r"time $t$ [time]", ylabel=r"$\langle v(0)\cdot v(t)\rangle/\langle v^2(0)\rangle$ [1]")
    ax.legend(fontsize=7)
    if kp is not None:
        return cite(f"Velocity autocorrelation from t1 = 0 against {law}. The candidate curves differ by kinetic "
                    "theory's uncertainty of tau_v(0).", png(fig), "tau-v-candidate")
    return (f"Velocity autocorrelation from t1 = 0 against {law}. No check tests this figure; it shows the decay "
            "for comparison.", png(fig))


# ------------------------------------------------------------------ EB
def fig_eb(ds):
    fig, ax = new_figure(figsize=(6.4, 4.2))
    lags, lengths = ds.lag.values, ds.length.values
    for i in sorted({len(lengths) - 1, len(lengths) // 2, (3 * len(lengths)) // 4}):
        eb = ds.tamsd_eb.values[i]
        ok = np.isfinite(eb) & (eb > 0)
        ax.plot(lags[ok], eb[ok], "o-", ms=3, label=rf"$t$ = {lengths[i]:.3g}")
    ax.set(xscale="log", yscale="log", xlabel=r"lag $\Delta$ [time]",
           ylabel=r"EB $=\langle(\overline{\delta^2})^2\rangle/\langle\overline{\delta^2}\rangle^2-1$ [1]")
    ax.legend(fontsize=7)
    return ("Ergodicity-breaking parameter of the single-particle time-averaged MSDs against the lag. For an "
            "ergodic process EB -> 0 as Delta/t -> 0 (like Delta/t for Brownian motion); a granular gas keeps "
            "a finite scatter of the amplitudes. (Points over particles and replicas; no error bars.)", png(fig))


# ------------------------------------------------------------------ HCS monitor
def fig_hcs(hom):
    fig, ax = new_figure(figsize=(6.4, 4.0))
    t = hom.time
    ok = t > 0
    for x, name, c in ((hom.energy_ratio, "long-wavelength energy ratio $E_k/E_k^{th}$", "tab:red"),
                       (hom.structure_factor, r"density $S(k_{\min})$", "tab:blue")):
        mean = x.mean(0)
        ax.plot(t[ok], mean[ok], "-", color=c, label=name + " (replica mean)")
        ax.fill_between(t[ok], x.min(0)[ok], x.max(0)[ok], color=c, alpha=0.2, lw=0)
    ax.axhline(THRESHOLD, color="k", ls="--", lw=1, label=f"breakdown threshold {THRESHOLD:g}")
    if math.isfinite(hom.t_breakdown):
        ax.axvline(hom.t_breakdown, color="k", lw=1.5, label=f"HCS breakdown t = {hom.t_breakdown:.3g}")
    ax.set(xscale="log", yscale="log", xlabel=r"time $t$ [time]", ylabel="indicator [1]")
    ax.legend(fontsize=7)
    return ("HCS monitor: both indicators stay near 1 (bands: min-max over replicas) while the gas cools "
            "homogeneously; a shear or cluster instability at k = 2 pi/L lifts them above the threshold, and "
            "checks whose windows reach past that time are not applicable.", png(fig))


# ------------------------------------------------------------------ stability invariants
def fig_stability(ds, spec):
    # a variable without one finite value (min_gap of N = 1) has nothing to draw on a log axis
    panels = [v for v in ("min_gap", "momentum", "compressibility") if v in ds and np.isfinite(ds[v].values).any()]
    if not panels:
        return None
    fig, axes = new_figure(1, len(panels), figsize=(4.2 * len(panels), 3.6), squeeze=False)
    t = ds.time.values
    for ax, v in zip(axes[0], panels):
        y = ds[v].values
        if v == "momentum":
            y = y / np.sqrt(ds.temperature.values / spec.system.mass)
        for r in range(y.shape[0]):
            ax.plot(t[t > 0], y[r][t > 0], lw=0.8)
        if v == "min_gap":
            ax.axhline(0, color="k", lw=1)
            ax.set(ylabel=r"min $|r_{ij}|-2a$ [length]", xscale="log")
            ax.set_yscale("symlog", linthresh=1e-12)
        elif v == "momentum":
            ax.set(ylabel=r"$|\sum_i v_i|/(N\sqrt{T/m})$ [1]", xscale="log", yscale="log")
        else:

            s = spec.system
            phi = float(volume_fraction(s.n_particles, s.box_length, s.radius))
            if is_elastic(spec):  # an equilibrium equation of state: no reference for a cooling gas
                ax.axhline(carnahan_starling_z(phi), color="r", ls="--",
                           label=f"Carnahan-Starling, phi = {phi:.3f}")
                ax.legend(fontsize=7)
            ax.set(ylabel=r"$Z=PV/(NT)$ [1]", xscale="log")
        ax.set_xlabel(r"time $t$ [time]")
    return ("Stability invariants per replica: the smallest gap between spheres (never below 0 beyond rounding), "
            "the total momentum against the thermal speed (rounding level), and the compressibility factor from "
            "the collision virial against Carnahan-Starling (elastic fluid).", png(fig))


# ------------------------------------------------------------------ SBM datasets
def fig_sbm(ds, spec):
    law = law_from_spec(spec.sbm)
    t = ds.time.values[1:]
    fig, ((a, b), (ra, rb)) = new_figure(2, 2, figsize=(11, 6), sharex="col",
                                         gridspec_kw={"height_ratios": [3, 1.2]})
    pts = dict(mfc="none", alpha=0.7)  # hollow markers: the theory line stays visible under them
    v_th = sbm_velocity_variance(t, law.tau0, law.tau_v0, law.D0, alpha=law.alpha)
    vm, ve = errorbar(a, t, ds.temperature.values[:, 1:], label="SBM walkers", **pts)
    a.plot(t, v_th, "r-", lw=1.5, label="exact theory")
    a.set(xscale="log", yscale="log", ylabel=r"$\langle v_x^2\rangle$ [length$^2$/time$^2$]")
    a.legend(fontsize=7)
    r_th = sbm_msd(t, law.tau0, law.tau_v0, law.D0, alpha=law.alpha)
    rm, re_ = errorbar(b, t, ds.msd.values[:, 1:], label=r"$\langle R^2\rangle$ SBM", **pts)
    b.plot(t, r_th, "r-", lw=1.5, label="exact theory")
    if "tamsd" in ds:
        lags, t_len = ds.lag.values, float(ds.length.values[-1])
        b.errorbar(lags, ds.tamsd.values[-1], np.nan_to_num(ds.tamsd_sem.values[-1]), fmt="s", ms=3, color="k",
                   label=rf"$\langle\overline{{\delta^2}}\rangle$, $t$ = {t_len:.3g}", **pts)
        b.plot(lags, sbm_tamsd(lags, t_len, law.tau0, law.tau_v0, law.D0, alpha=law.alpha), "k--", lw=1.5,
               label="exact TAMSD")
    b.set(xscale="log", yscale="log", ylabel=r"MSD [length$^2$]")
    b.legend(fontsize=7)
    with np.errstate(invalid="ignore", divide="ignore"):
        for ax, m, e, th in ((ra, vm, ve, v_th), (rb, rm, re_, r_th)):
            ok = np.isfinite(m) & (th > 0)
            ax.errorbar(t[ok], m[ok] / th[ok] - 1, np.nan_to_num(e[ok] / th[ok]), fmt="o", ms=3, **pts)
            ax.axhline(0, color="r")
            ax.set(xscale="log", xlabel=r"time $t$ [time]", ylabel="data/theory - 1 [1]")
        rel_r, rel_re = rm / r_th - 1, re_ / r_th
    return cite(f"SBM (Eq. 8, alpha = {law.alpha:.3g}, D0 = {law.D0:.3g}, tau0 = {law.tau0:.3g}, tau_v0 = "
            f"{law.tau_v0:.3g}): velocity variance, MSD and time-averaged MSD against the exact theory (lines "
            "drawn above the points), relative residuals below." + _residual_text(t, rel_r, rel_re, "the exact MSD"),
                png(fig), "sbm-msd", "sbm-velocity-variance", "sbm-tamsd")


# ------------------------------------------------------------------ EDMD against SBM
def fig_sbm_vs_edmd(edmd, sbm_ds, names):
    law = law_from_spec(scene(sbm_ds).sbm)
    fig, ax = new_figure(figsize=(6.8, 4.8))
    k = finite_times(edmd) + 1
    errorbar(ax, edmd.time.values[1:k], edmd.msd.values[:, 1:k], fmt="o", color="tab:blue",
              label=rf"$\langle R^2\rangle$ EDMD ({names[0]})")
    errorbar(ax, sbm_ds.time.values[1:], sbm_ds.msd.values[:, 1:], fmt="x", color="tab:orange",
              label=rf"$\langle R^2\rangle$ SBM ({names[1]})")
    for ds, fmt, c, who in ((edmd, "s", "k", "EDMD"), (sbm_ds, "^", "tab:red", "SBM")):
        if "tamsd" in ds:
            ax.errorbar(ds.lag.values, ds.tamsd.values[-1], np.nan_to_num(ds.tamsd_sem.values[-1]), fmt=fmt, ms=3,
                        color=c, label=rf"$\langle\overline{{\delta^2}}\rangle$ {who}, $t$ = {ds.length.values[-1]:.3g}")
    if "tamsd" in edmd and scene(edmd).restitution.law == "constant" and law.alpha == 0.0:
        lags, t_len = edmd.lag.values, float(edmd.length.values[-1])
        ax.plot(lags, tamsd(lags, t_len, law.tau0, law.tau_v0, law.D0), "k--", lw=1, label="gas: S4 + Xi (S1-S3)")
        ax.plot(lags, sbm_tamsd(lags, t_len, law.tau0, law.tau_v0, law.D0), "r:", lw=1.2, label="SBM exact TAMSD")
    ax.set(xscale="log", yscale="log", xlabel=r"$t$, $\Delta$ [time]", ylabel=r"MSD [length$^2$]")
    ax.legend(fontsize=7)
    return ("EDMD against SBM on the same scene (the SBM's D(t), tau_v(t) from the scene's kinetic theory): the "
            "ensemble MSDs should coincide; the time-averaged MSDs differ by the gas's ballistic term Xi < 0 "
            "(dashed against dotted).", png(fig))
