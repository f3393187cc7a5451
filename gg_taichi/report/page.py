"""The HTML page (self-contained: figures inline as PNG, no network), its JSON twin and the index.

Layout: the overall verdict; per dataset its checks (expected, measured +- error,
tolerance, verdict, why), a stability section for hard cases, the figures with
captions, and the provenance (spec, versions, git commit, arch, precision, seed,
wall time, collisions/s, SHA-256 of the file); then EDMD against SBM for every
pair of the same scene; then speed against error (study datasets) and the
performance page (benchmark JSON).
"""

import html
import json
import math
from dataclasses import asdict
from pathlib import Path

from .checks import edmd_checks, run_checks
from .common import scene
from .io import atomic_write, expand_sweeps, is_bench_json, is_study, load, load_bench, sha256, update_index

STABILITY = {"run-completed", "collapse-detected", "no-overlap", "momentum-conserved", "energy-conserved",
             "pressure-carnahan-starling", "hcs-homogeneous"}

PROVENANCE = ("spec_hash", "gg_taichi_version", "git_commit", "taichi_version", "arch", "precision", "seed",
              "wall_time_s", "engine_wall_time_s", "collisions", "collisions_per_s", "particle_steps_per_s",
              "host", "history", "complete", "incomplete_reason")

CSS = """body{font-family:sans-serif;max-width:64em;margin:auto;padding:1em;color:#222}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:.2em .5em;font-size:88%;
vertical-align:top}th{background:#f4f4f4;text-align:left}
tr.pass td.v{background:#cfc}tr.fail td.v{background:#fcc}tr.not-applicable td.v{background:#eee}
figure{margin:1.2em 0}figure img{max-width:100%;border:1px solid #eee}figcaption{font-size:90%;color:#333}
.verdict-pass{color:#070}.verdict-fail{color:#b00}.banner{background:#fee;border:1px solid #b00;padding:.5em}
code,pre{font-size:85%}pre{background:#f8f8f8;padding:.5em;overflow-x:auto}"""


def _fmt(x):
    if x is None:
        return ""
    if isinstance(x, float):
        return "nan" if not math.isfinite(x) else f"{x:.4g}"
    return html.escape(str(x))


def _checks_table(checks) -> str:
    rows = "".join(
        f"<tr class='{c.verdict.replace(' ', '-')}'><td><code>{html.escape(c.name)}</code></td>"
        f"<td>{_fmt(c.expected)}</td><td>{_fmt(c.measured)}"
        f"{' &plusmn; ' + _fmt(c.error) if c.error is not None else ''}</td><td>{_fmt(c.tolerance)}</td>"
        f"<td class='v'>{c.verdict}</td><td>{html.escape(c.reason)}</td></tr>" for c in checks)
    return ("<table class='checks'><tr><th>check</th><th>expected</th><th>measured &plusmn; error</th>"
            f"<th>tolerance</th><th>verdict</th><th>why</th></tr>{rows}</table>")


def _figures_html(figs) -> str:
    return "".join(f"<figure><img alt='{html.escape(cap[:80])}' src='data:image/png;base64,{b64}'>"
                   f"<figcaption>{html.escape(cap)}</figcaption></figure>" for cap, b64 in figs)


def provenance(ds, path) -> dict:
    out = {k: ds.attrs[k] for k in PROVENANCE if k in ds.attrs}
    out = {k: (v.item() if hasattr(v, "item") else v) for k, v in out.items()}
    out["file"] = str(path)
    out["sha256"] = sha256(path)
    return out


def _provenance_html(prov, ds) -> str:
    rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{_fmt(v)}</td></tr>" for k, v in prov.items())
    spec = ds.attrs.get("spec", "")
    return (f"<h3>Provenance</h3><table class='provenance'>{rows}</table>"
            f"<details><summary>spec</summary><pre>{html.escape(spec)}</pre></details>")


def _dataset_section(ds, name, path):
    from .figures import figures
    from .homogeneity import homogeneity

    hom = None
    if is_study(ds):
        checks = run_checks(ds)
    else:
        spec = scene(ds)
        if spec.model == "edmd":
            hom = homogeneity(ds, spec)
            checks = edmd_checks(ds, spec, hom)
        else:
            checks = run_checks(ds)
    figs = figures(ds, hom)
    prov = provenance(ds, path)
    stab = [c for c in checks if c.name in STABILITY]
    phys = [c for c in checks if c.name not in STABILITY]
    banner = ""
    if str(ds.attrs.get("complete", "true")).lower() == "false":
        banner = (f"<p class='banner'>Incomplete run: {html.escape(str(ds.attrs.get('incomplete_reason', '')))}"
                  " &mdash; the checks use the samples before the stop.</p>")
    # the stability figure belongs to the stability section
    stab_figs = [f for f in figs if f[0].startswith(("Stability invariants", "HCS monitor"))]
    other_figs = [f for f in figs if f not in stab_figs]
    body = (f"<section id='{html.escape(name)}'><h2>{html.escape(name)}</h2>{banner}"
            f"<h3>Checks</h3>{_checks_table(phys) if phys else '<p>none</p>'}"
            + (f"<h3>Stability</h3>{_checks_table(stab)}{_figures_html(stab_figs)}" if stab or stab_figs else "")
            + f"<h3>Figures</h3>{_figures_html(other_figs)}{_provenance_html(prov, ds)}</section>")
    return body, checks, prov, len(figs)


def _pair_sections(datasets, names):
    from .compare import check_sbm_vs_edmd, pairs
    from .figures import fig_sbm_vs_edmd

    out, results = [], []
    for i, j in pairs(datasets, names):
        checks = check_sbm_vs_edmd(datasets[i], datasets[j])
        fig = fig_sbm_vs_edmd(datasets[i], datasets[j], (names[i], names[j]))
        label = f"{names[i]} vs {names[j]}"
        out.append(f"<section id='pair-{html.escape(label)}'><h2>EDMD against SBM: {html.escape(label)}</h2>"
                   f"{_checks_table(checks)}{_figures_html([fig])}</section>")
        results.append((label, checks))
    return out, results


def _bench_section(doc, path):
    from .speed import bench_figures, bench_table

    head, rows = bench_table(doc)
    table = ("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"
             + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
             + "</table>")
    meta = ", ".join(f"{k} = {doc[k]}" for k in ("host", "machine", "cpus", "python", "date", "repeats",
                                                  "compile_cold_s", "compile_warm_s") if k in doc)
    figs = bench_figures(doc)
    return (f"<section id='performance'><h2>Performance (benchmark {html.escape(str(path))})</h2>"
            f"<p>{html.escape(meta)}; SHA-256 {sha256(path)}</p>{table}{_figures_html(figs)}</section>"), len(figs)


def overall(checks) -> str:
    verdicts = [c["verdict"] for c in checks]
    return "fail" if "fail" in verdicts else ("pass" if "pass" in verdicts else "not applicable")


def render(datasets, names, paths=None, benches=()) -> tuple[str, list[dict]]:
    """The page and the per-dataset summaries (``{"dataset", "checks", "provenance"}``)."""
    paths = paths or names
    physics, studies, summary = [], [], []
    n_figs = 0
    for ds, name, path in zip(datasets, names, paths):
        body, checks, prov, nf = _dataset_section(ds, name, path)
        n_figs += nf
        (studies if is_study(ds) else physics).append(body)
        summary.append(dict(dataset=name, checks=[asdict(c) for c in checks], provenance=prov))
    pair_html, pair_results = _pair_sections(datasets, names)
    for label, checks in pair_results:
        summary.append(dict(dataset=label, checks=[asdict(c) for c in checks], provenance={}))
    perf = []
    for doc, path in benches:
        body, nf = _bench_section(doc, path)
        perf.append(body)
        n_figs += nf
    verdict = overall([c for s in summary for c in s["checks"]])
    speed = ""
    if studies or perf:
        speed = ("<h1 id='speed'>Speed against error</h1><p>Error against cost for the choices the specs make "
                 "(the default marked), and the engine's speed.</p>" + "".join(studies) + "".join(perf))
    title = ", ".join(list(names) + [str(p) for _, p in benches])
    toc = "".join(f"<li><a href='#{html.escape(n)}'>{html.escape(n)}</a></li>" for n in names)
    page = (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>gg_taichi report: {html.escape(title)}</title><style>{CSS}</style></head><body>"
            f"<h1>gg_taichi validation report</h1><p>Overall verdict: "
            f"<b class='verdict-{verdict.replace(' ', '-')}' id='overall'>{verdict}</b> "
            f"({sum(len(s['checks']) for s in summary)} checks, {n_figs + len(pair_html)} figures)</p>"
            f"<ul>{toc}</ul>{''.join(physics)}{''.join(pair_html)}{speed}</body></html>")
    return page, summary


def write_report(paths, out, json_out=None, bench=None) -> tuple[Path, str]:
    """Report on the datasets (and benchmark JSONs) at ``paths`` into ``out``; update the index beside it."""
    paths = list(paths)
    bench_paths = [p for p in paths if is_bench_json(p)] + ([bench] if bench else [])
    data_paths = expand_sweeps([p for p in paths if not is_bench_json(p)])
    benches = [(load_bench(p), Path(p)) for p in bench_paths]
    datasets = [load(p) for p in data_paths]
    names = [Path(p).stem for p in data_paths]
    page, summary = render(datasets, names, [Path(p) for p in data_paths], benches)
    out = Path(out)
    atomic_write(out, page)
    verdict = overall([c for s in summary for c in s["checks"]])
    doc = dict(report=str(out), verdict=verdict, datasets=summary,
               checks=[dict(c, dataset=s["dataset"]) for s in summary for c in s["checks"]],
               bench=[str(p) for _, p in benches])
    if json_out:
        atomic_write(Path(json_out), json.dumps(doc, indent=2, default=_json_default))
    update_index(out.parent, out.name, verdict)
    return out, verdict


def _json_default(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)
