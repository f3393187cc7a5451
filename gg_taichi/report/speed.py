"""Speed against error: study datasets and the benchmark (performance page).

Study datasets (netCDF, attribute ``study``) hold relative errors ``err_<q>`` with
their statistical floors ``floor_<q>`` against the cost ``wall_s`` (seconds), over
any grid of choices (e.g. ``(integrator, dt)``). Each is drawn generically as
error against cost, the default choice marked: a variable ``default`` (non-zero at
the default point) or an attribute ``default`` (``"dim=value, dim=value"``), and for
``sbm-speed-error`` the spec's own integrator and step. The SBM study keeps its
specific checks (the exact integrator at the floor, Euler of weak order 1).

The benchmark JSON (``make bench``, :mod:`gg_taichi.bench.cpu`) gives the engine's
collisions per second against N and replicas (threads), the cost per collision
against N, the SBM particle-steps per second, and the start-up: the wall time of a whole
tiny ``gg-taichi run``, cold and warm (a row each in the table).
"""

from pathlib import Path

import numpy as np

from .common import Check, not_applicable, scene, verdict
from .figures import new_figure, png


# ------------------------------------------------------------------ SBM study checks
def study_checks(ds) -> list[Check]:
    if ds.attrs.get("study") != "sbm-speed-error":
        return [not_applicable(f"study-{ds.attrs.get('study')}",
                               "a study without checks of its own: see its error-against-cost figure")]
    ex, eu = ds.sel(integrator="exact"), ds.sel(integrator="euler")
    out = []
    for name in ("temperature", "msd", "tamsd"):
        if f"err_{name}" not in ds:
            continue
        ratio = float((ex[f"err_{name}"] / ex[f"floor_{name}"]).max())
        out.append(Check(f"sbm-exact-{name}", verdict(ratio <= 4), expected="<= 4 floors", measured=ratio,
                         tolerance=4.0,
                         reason=f"exact integrator: |error of {name}| / statistical floor, worst over dt "
                                f"{ds.dt.values.min():.3g}..{ds.dt.values.max():.3g} (exact transitions of "
                                "the time-dependent law; 4 floors: a 4 sigma excursion)"))
    if "err_tamsd" in ds:
        dt = ds.dt.values
        err = eu.err_tamsd.values
        big = err > 4 * eu.floor_tamsd.values
        if big.sum() >= 2:
            slope = float(np.polyfit(np.log(dt[big]), np.log(err[big]), 1)[0])
            out.append(Check("sbm-euler-order", verdict(abs(slope - 1) <= 0.3), expected=1.0, measured=slope,
                             tolerance=0.3,
                             reason="Euler-Maruyama: d ln(error of <delta^2>) / d ln dt where the error is above "
                                    "4 floors (weak order 1); tolerance 0.3 for the finite-dt curvature"))
        else:
            out.append(not_applicable("sbm-euler-order", "fewer than 2 Euler steps with an error above 4 floors"))
    return out


# ------------------------------------------------------------------ generic study figures
def default_mask(ds) -> np.ndarray | None:
    """Boolean mask over the err_* grid of the default choice, or None."""
    shape = ds["wall_s"].shape
    if "default" in ds.data_vars:
        return np.broadcast_to(np.asarray(ds["default"].values) != 0, shape)
    spec = {}
    text = ds.attrs.get("default")
    dims = ds["wall_s"].dims
    if isinstance(text, str) and len(dims) == 1:
        # a 1-D study names its default point by its label (the coordinate's value)
        hit = ds[dims[0]].values.astype(str) == text.strip()
        if hit.any():
            return hit
    if isinstance(text, str) and "=" in text:
        for part in text.split(","):
            k, _, v = part.partition("=")
            spec[k.strip()] = v.strip()
    elif ds.attrs.get("study") == "sbm-speed-error" and "spec" in ds.attrs:

        sbm = scene(ds).sbm
        spec = {"integrator": sbm.integrator, "dt": str(sbm.dt if sbm.dt is not None else float("inf"))}
    if not spec:
        return None
    mask = np.ones(shape, dtype=bool)
    for k, v in spec.items():
        if k not in dims:
            return None
        vals = ds[k].values
        try:
            hit = np.isclose(vals.astype(float), float(v))
        except (TypeError, ValueError):
            hit = vals.astype(str) == v
        axis = dims.index(k)
        mask &= np.expand_dims(hit, tuple(a for a in range(len(dims)) if a != axis))
    return mask if mask.any() else None


def study_figures(ds) -> list[tuple[str, str]]:
    """One panel per err_<q>: error against wall time, a line per value of the leading dimension."""
    names = [str(v)[4:] for v in ds.data_vars if str(v).startswith("err_")]
    cost = ds["wall_s"]
    dims = cost.dims
    marked = default_mask(ds)
    fig, axes = new_figure(1, len(names), figsize=(4.2 * len(names), 3.8), squeeze=False)
    axes = axes[0]
    lead = dims[0] if len(dims) > 1 else None
    groups = list(range(ds.sizes[lead])) if lead else [None]
    inner = dims[-1]
    for ax, q in zip(axes, names):
        err = ds[f"err_{q}"].transpose(*dims).values
        c = cost.transpose(*dims).values
        if lead is None:  # 1-D: independent points (labels), no line through them
            ok = np.isfinite(c) & np.isfinite(err) & (err > 0)
            ax.plot(c[ok], err[ok], "o", ms=5, label=q)
            if f"floor_{q}" in ds:
                fl = ds[f"floor_{q}"].values
                ax.plot(c[ok], fl[ok], "_", color="k", ms=12, mew=1.5, label="statistical floor (1 SE)")
            for xi, yi, v in zip(c[ok], err[ok], ds[inner].values[ok]):
                ax.annotate(str(v), (xi, yi), fontsize=6, xytext=(3, 2), textcoords="offset points")
            groups = []
        for g in groups:
            sel = (g,) if g is not None else ()
            label = f"{lead} = {ds[lead].values[g]}" if lead else q
            x, y = c[sel], err[sel]
            ok = np.isfinite(x) & np.isfinite(y) & (y > 0)
            ax.plot(x[ok], y[ok], "o-", ms=4, label=label)
            for xi, yi, v in zip(x[ok], y[ok], ds[inner].values[ok]):
                ax.annotate(f"{v:g}" if isinstance(v, (float, np.floating)) else str(v), (xi, yi), fontsize=6)
            if f"floor_{q}" in ds:
                fl = ds[f"floor_{q}"].transpose(*dims).values[sel]
                ax.plot(x[ok], fl[ok], "k:", lw=1, label="statistical floor (1 SE)" if g in (0, None) else None)
        if marked is not None:
            mk = marked.reshape(err.shape)
            ax.plot(c[mk], err[mk], "*", color="crimson", ms=14, mfc="none", mew=1.5, label="default choice")
        ax.set(xscale="log", yscale="log", xlabel="cost: wall time $w$ [s]",
               ylabel=f"relative error of {q} [1]", title=q)
        from matplotlib.ticker import NullFormatter

        ax.xaxis.set_minor_formatter(NullFormatter())  # narrow cost ranges: minor labels would overlap
        ax.legend(fontsize=7)
    title = ds.attrs.get("title", ds.attrs.get("study"))
    cap = (f"{title}: error against cost (point labels: {inner}); the red star is the default choice. "
           "Read off the cheapest choice whose error sits at the statistical floor (dotted): below it, more "
           "accuracy buys nothing; above it, the integrator's bias dominates.")
    return [(cap, png(fig))]


# ------------------------------------------------------------------ benchmark (performance page)
def bench_figures(doc) -> list[tuple[str, str]]:
    out = []
    res = doc.get("results", [])
    single = [r for r in res if r.get("replicas", 1) == 1 and r.get("threads", 1) == 1 and "n_particles" in r]
    if single:
        fig, (a, b) = new_figure(1, 2, figsize=(10, 3.8))
        for eps in sorted({r.get("restitution") for r in single}):
            rs = sorted((r for r in single if r.get("restitution") == eps), key=lambda r: r["n_particles"])
            N = np.array([r["n_particles"] for r in rs], float)
            c = np.array([r["collisions_per_s"] for r in rs])
            lo = c - np.array([r.get("collisions_per_s_min", np.nan) for r in rs])
            hi = np.array([r.get("collisions_per_s_max", np.nan) for r in rs]) - c
            a.errorbar(N, c, yerr=[lo, hi], fmt="o-", capsize=3, label=f"eps = {eps:g}")
            b.plot(N, 1e9 / c, "o-", label=f"eps = {eps:g}")
        a.set(xscale="log", yscale="log", xlabel="particles $N$", ylabel="collisions per second [1/s]",
              title="speed against N (1 replica, 1 thread)")
        b.set(xscale="log", yscale="log", xlabel="particles $N$", ylabel="wall time per collision [ns]",
              title="cost per collision against N")
        a.legend(fontsize=8)
        b.legend(fontsize=8)
        out.append(("Engine speed against system size: collisions per second (median of the repetitions, bars "
                    "min-max) and wall time per collision. An O(1) event loop (cell lists, heap of log N) "
                    "should make the cost per collision nearly flat in N; its rise at large N is memory traffic.",
                    png(fig)))
    ens = [r for r in res if r.get("replicas", 1) > 1]
    if ens:
        fig, ax = new_figure(figsize=(6, 3.8))
        labels = [f"{r['case']}\n{r['replicas']} replicas, {r['threads']} thr." for r in ens]
        c = np.array([r["collisions_per_s"] for r in ens])
        base = [r for r in single if r.get("n_particles") == ens[0].get("n_particles")
                and r.get("restitution") == ens[0].get("restitution")]
        ax.bar(range(len(ens)), c, color="tab:blue")
        if base:
            ax.axhline(base[0]["collisions_per_s"], color="k", ls="--", lw=1, label="1 replica, 1 thread")
            ax.legend(fontsize=8)
        ax.set_xticks(range(len(ens)), labels, fontsize=7)
        ax.set(ylabel="collisions per second [1/s]", title="speed against replicas and threads")
        out.append(("Ensemble throughput: all replicas in one kernel, one CPU thread per replica block. With "
                    "more threads the total collisions per second should scale with the thread count.", png(fig)))
    sbm = doc.get("sbm", [])
    if sbm:
        fig, ax = new_figure(figsize=(5, 3.5))
        v = np.array([r["particle_steps_per_s"] for r in sbm])
        ax.bar(range(len(sbm)), v, yerr=[v - np.array([r.get("particle_steps_per_s_min", np.nan) for r in sbm]),
                                         np.array([r.get("particle_steps_per_s_max", np.nan) for r in sbm]) - v],
               capsize=3, color="tab:green")
        ax.set_xticks(range(len(sbm)), [f"{r['integrator']}\n{r.get('threads', 2)} thr." for r in sbm], fontsize=8)
        ax.set(ylabel="particle steps per second [1/s]", title="SBM integrators (Eq. 8)")
        out.append(("SBM integrator speed (particle-steps per second; numpy-exact: the same exact update in "
                    "vectorised NumPy on one thread, the baseline a user would write): the exact transition costs "
                    "about as much per step as Euler-Maruyama, and it needs one step per output interval.",
                    png(fig)))
    return out


def bench_table(doc) -> tuple[list[str], list[list[str]]]:
    head = ["case", "N", "eps", "replicas", "threads", "collisions/s (min-max)", "ns/collision", "compile s"]
    rows = []
    for r in doc.get("results", []):
        rows.append([str(r.get("case")), f"{r.get('n_particles', '')}", f"{r.get('restitution', '')}",
                     f"{r.get('replicas', '')}", f"{r.get('threads', '')}",
                     f"{r.get('collisions_per_s', float('nan')):.3g} ({r.get('collisions_per_s_min', float('nan')):.3g}"
                     f"-{r.get('collisions_per_s_max', float('nan')):.3g})",
                     f"{r.get('ns_per_collision', float('nan')):.4g}", f"{r.get('compile_s', float('nan')):.3g}"])
    up = doc.get("startup")
    if up:  # whole `gg-taichi run` processes of a tiny spec: wall seconds in the last column
        for name in ("cold", "warm"):
            rows.append([f"startup, {name} offline cache", f"{up.get('n_particles', '')}",
                         f"{up.get('restitution', '')}", f"{up.get('replicas', '')}", "",
                         f"{up.get('collisions', '')} collisions in the run", "",
                         f"{up.get(f'{name}_s', float('nan')):.3g} ({up.get(f'{name}_s_min', float('nan')):.3g}"
                         f"-{up.get(f'{name}_s_max', float('nan')):.3g}) wall"])
    rep = doc.get("report")
    if rep:  # whole `gg-taichi report` processes of the default experiment's dataset: wall seconds, last column
        rows.append([f"report of {Path(str(rep.get('spec', ''))).stem}'s dataset",
                     f"{rep.get('dataset_bytes', 0) / 1e3:.0f} kB", "", "", "",
                     f"{rep.get('checks', '')} checks, {rep.get('figures', '')} figures, verdict {rep.get('verdict', '')}",
                     "", f"{rep.get('wall_s', float('nan')):.3g} ({rep.get('wall_s_min', float('nan')):.3g}"
                         f"-{rep.get('wall_s_max', float('nan')):.3g}) wall"])
    card = doc.get("card_speed")
    if card:  # the card's speed, a fixed pure-Python loop: two benches compare only where it agrees
        rows.append(["card speed (pure-Python loop)", "", "", "", "1", "", "",
                     f"{card.get('start_s', float('nan')):.3g} at the start, {card.get('end_s', float('nan')):.3g} "
                     "at the end"])
    for r in doc.get("sbm", []):
        rows.append([str(r.get("case")), f"{r.get('walkers', '')} walkers", "", "", f"{r.get('threads', '')}",
                     f"{r.get('particle_steps_per_s', float('nan')):.3g} particle-steps/s", "",
                     f"{r.get('compile_s', float('nan')):.3g}"])
    return head, rows
