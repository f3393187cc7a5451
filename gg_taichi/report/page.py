"""The HTML page (self-contained: figures inline as PNG, no network), its JSON twin and the index.

Layout: the overall verdict; per dataset a summary (its verdict, the scene in one line, the cost, a
plain reading of each check: :mod:`.summary`), its checks (expected, measured +- error,
tolerance, verdict, why), a stability section for hard cases, the figures with
captions, and the provenance (spec, versions, git commit, arch, precision, seed,
wall time, collisions/s, SHA-256 of the file); then EDMD against SBM for every
pair of the same scene; then speed against error (study datasets) and the
performance page (benchmark JSON).
"""

import html
import json
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

from ..files import GENERATOR, check_outputs
from .common import scene
from .compare import check_sbm_vs_edmd, pairs
from .dispatch import add_hcs_figure, start_checks, start_figures
from .figures import fig_sbm_vs_edmd, with_findings
from .io import atomic_write, expand_sweeps, is_bench_json, is_study, load, load_bench, sha256, update_index
from .speed import bench_figures, bench_table
from .stability import expects_stop
from .summary import cost_line, reading, scene_line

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
.verdict-pass{color:#070}.verdict-fail{color:#b00}.verdict-inconclusive{color:#a60}.verdict-incomplete{color:#b00}
tr.inconclusive td.v{background:#fec}.summary{background:#f7f9fc;border:1px solid #ccd;padding:.2em 1em;margin:.6em 0}
.readings li.pass::marker{color:#070}.readings li.fail::marker{color:#b00}.readings li.inconclusive::marker{color:#a60}.banner{background:#fee;border:1px solid #b00;padding:.5em}
code,pre{font-size:85%}pre{background:#f8f8f8;padding:.5em;overflow-x:auto}"""


HOW_CHECKS_DECIDE = """<section id='how-checks-decide'><h2>How checks decide</h2>
<ul>
<li><b>Tolerances</b> come from the measured uncertainties: 3 standard errors, combined in quadrature with the stated accuracy of an approximate formula (kinetic theory's
3 %, an exponent's 0.1). Nothing is tuned to make a verdict pass.</li>
<li><b>Errors from replicas.</b> A standard error or jackknife estimated from R replicas is itself uncertain
(R - 1 degrees of freedom): the 3-sigma coverage is the Student-t level, 236 sigma at R = 2, 19 at R = 3,
9.2 at R = 4, 3.1 at R = 64. Errors with no replica spread behind them (one replica: over particles or
time windows) keep 3 sigma.</li>
<li><b>pass / fail</b>: the check gives the same verdict with the error at face value (3 sigma) and at the
Student-t level. A deviation beyond even the Student-t level fails at any R.</li>
<li><b>inconclusive</b>: the two levels disagree, so the verdict hinges on how well R replicas know their own
scatter; the reason names about how many replicas would decide it (errors falling as 1/sqrt(R)). A
discrimination the data cannot make at either level (two tau_v candidates closer than the error) is
inconclusive too. An inconclusive check is valid data, not a failure.</li>
<li><b>Many tests at once</b> (every interval of a deep-cooling run, every lag of a fit): the 3-sigma level is
shared over them (Bonferroni, a two-sided 0.27 % over n tests), so the largest of 18 pulls of a right curve is
held to 3.79 sigma, not 3.</li>
<li><b>Two questions in one check</b> (the TAMSD's exponent must drift, and must not fall below -1): a wider
level makes one harder and the other easier, so the check passes at the levels between two bounds. It passes if
the face value and the Student-t level both lie there, fails if no level between them does, and is inconclusive
otherwise.</li>
<li><b>What a row shows</b>: the value, window or interval the verdict turns on, with the tolerance at face value
for an inconclusive check (its reason says which way each level goes) and at the Student-t level otherwise. A fail
whose numbers alone do not show why opens its reason with "fails:", and the summary quotes it.</li>
<li><b>not applicable</b>: the scene or the outputs do not allow the check (wrong law, run too short, no
uniform grid, a gas of fewer than 100 particles, or past a breakdown of the homogeneous cooling state).</li>
<li><b>incomplete</b> (a dataset's verdict): the run stopped before t_end for a physical reason (exit 3); its
checks judged only the samples before the stop. A hard case whose spec declares the stop
(<code>expect: {stop: collapse}</code>) passes instead when the stop is detected cleanly, and fails if the run
reaches t_end.</li>
<li><b>Overall</b>: fail, then incomplete, then inconclusive, then pass. <code>--strict</code> exits 4 on fail
and on incomplete, never on inconclusive.</li>
</ul></section>"""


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


def provenance(ds, path, digest=None) -> dict:
    """The dataset's provenance attributes, its file and SHA-256 (``digest``, if already computed)."""
    out = {k: ds.attrs[k] for k in PROVENANCE if k in ds.attrs}
    out = {k: (v.item() if hasattr(v, "item") else v) for k, v in out.items()}
    out["file"] = str(path)
    out["sha256"] = digest if digest is not None else sha256(path)
    return out


def _provenance_html(prov, ds) -> str:
    rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{_fmt(v)}</td></tr>" for k, v in prov.items())
    spec = ds.attrs.get("spec", "")
    return (f"<h3>Provenance</h3><table class='provenance'>{rows}</table>"
            f"<details><summary>spec</summary><pre>{html.escape(spec)}</pre></details>")


def _dataset_section(ds, name, path):
    # the figures need no check (their captions get the checks' findings afterwards): the HCS monitor and the
    # checks run in a forked child (started first: its SciPy import overlaps this process's matplotlib import),
    # the figures in forked workers, the HCS monitor's figure joins them once measured, and this process hashes
    # the file (in a thread: hashlib releases the GIL)
    checking = start_checks(ds)
    drawing = None
    try:
        drawing = start_figures(ds)  # forks before the hashing thread starts
        hom, checks = checking.result()
        add_hcs_figure(drawing, ds, hom)
        with ThreadPoolExecutor(1) as hasher:
            digest = hasher.submit(sha256, path)
            figs = with_findings(drawing.result(), checks)
            prov = provenance(ds, path, digest.result())
    except BaseException:
        checking.cancel()
        if drawing is not None:
            drawing.cancel()
        raise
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
            f"{_summary_html(ds, checks)}<h3>Checks</h3>{_checks_table(phys) if phys else '<p>none</p>'}"
            + (f"<h3>Stability</h3>{_checks_table(stab)}{_figures_html(stab_figs)}" if stab or stab_figs else "")
            + f"<h3>Figures</h3>{_figures_html(other_figs)}{_provenance_html(prov, ds)}</section>")
    return body, checks, prov, len(figs)


def _summary_html(ds, checks) -> str:
    """The scene, the cost and a plain reading of every decided (or undecided) check, above the tables."""
    v = dataset_verdict(ds, checks)
    lines = []
    if not is_study(ds):
        lines.append(f"<p class='scene'><b>Scene.</b> {html.escape(scene_line(scene(ds), ds))}</p>")
        lines.append(f"<p class='cost'><b>Cost.</b> {html.escape(cost_line(ds))}</p>")
    decided = [c for c in checks if c.verdict != "not applicable"]
    skipped = len(checks) - len(decided)
    items = "".join(f"<li class='{c.verdict.replace(' ', '-')}'>{html.escape(reading(c))}</li>" for c in decided)
    more = f"<p class='skipped'>{skipped} more not applicable to this scene (see the table).</p>" if skipped else ""
    return (f"<div class='summary'><p class='dataset-verdict'>Verdict: <b class='verdict-{v.replace(' ', '-')}'>"
            f"{v}</b></p>{''.join(lines)}<ul class='readings'>{items}</ul>{more}</div>")


def _pair_sections(datasets, names):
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
    head, rows = bench_table(doc)
    table = ("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"
             + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
             + "</table>")
    meta = ", ".join(f"{k} = {doc[k]}" for k in ("host", "machine", "cpu_model", "cpus", "python", "date", "repeats",
                                                  "compile_cold_s", "compile_warm_s") if k in doc)
    figs = bench_figures(doc)
    return (f"<section id='performance'><h2>Performance (benchmark {html.escape(str(path))})</h2>"
            f"<p>{html.escape(meta)}; SHA-256 {sha256(path)}</p>{table}{_figures_html(figs)}</section>"), len(figs)


#: overall verdicts, worst first: a failed check, then a run that stopped short of what its spec asked,
#: then checks the statistics could not decide; "not applicable" only when nothing was checked
VERDICT_ORDER = ("fail", "incomplete", "inconclusive", "pass", "not applicable")


def worst(verdicts) -> str:
    """The overall verdict of several (check or dataset) verdicts, by :data:`VERDICT_ORDER`."""
    verdicts = set(verdicts)
    return next((v for v in VERDICT_ORDER if v in verdicts), "not applicable")


def overall(checks) -> str:
    """The verdict of a list of checks (as dicts)."""
    return worst(c["verdict"] for c in checks)


def dataset_verdict(ds, checks) -> str:
    """A dataset's verdict: its checks', except that a run stopped early is ``incomplete`` (unless a check
    failed) -- the checks judged only the samples before the stop -- when its spec did not declare the stop
    (``expect: {stop: collapse}``, the hard cases) or the stop was not detected cleanly."""
    v = worst(c.verdict for c in checks)
    if v == "fail" or is_study(ds) or str(ds.attrs.get("complete", "true")).lower() != "false":
        return v

    declared = expects_stop(scene(ds)) and any(c.name == "collapse-detected" and c.verdict == "pass"
                                               for c in checks)
    return v if declared else "incomplete"


def render(datasets, names, paths=None, benches=()) -> tuple[str, list[dict]]:
    """The page and the per-dataset summaries (``{"dataset", "checks", "provenance"}``)."""
    paths = paths or names
    physics, studies, summary = [], [], []
    n_figs = 0
    for ds, name, path in zip(datasets, names, paths):
        body, checks, prov, nf = _dataset_section(ds, name, path)
        n_figs += nf
        (studies if is_study(ds) else physics).append(body)
        summary.append(dict(dataset=name, verdict=dataset_verdict(ds, checks), checks=[asdict(c) for c in checks],
                            provenance=prov))
    pair_html, pair_results = _pair_sections(datasets, names)
    for label, checks in pair_results:
        summary.append(dict(dataset=label, verdict=overall([asdict(c) for c in checks]),
                            checks=[asdict(c) for c in checks], provenance={}))
    perf = []
    for doc, path in benches:
        body, nf = _bench_section(doc, path)
        perf.append(body)
        n_figs += nf
    verdict = worst(s["verdict"] for s in summary)
    speed = ""
    if studies or perf:
        speed = ("<h1 id='speed'>Speed against error</h1><p>Error against cost for the choices the specs make "
                 "(the default marked), and the engine's speed.</p>" + "".join(studies) + "".join(perf))
    title = ", ".join(list(names) + [str(p) for _, p in benches])
    toc = "".join(f"<li><a href='#{html.escape(n)}'>{html.escape(n)}</a></li>" for n in names)
    page = (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<meta name='generator' content='{GENERATOR} report'>"
            f"<title>gg_taichi report: {html.escape(title)}</title><style>{CSS}</style></head><body>"
            f"<h1>gg_taichi validation report</h1><p>Overall verdict: "
            f"<b class='verdict-{verdict.replace(' ', '-')}' id='overall'>{verdict}</b> "
            f"({sum(len(s['checks']) for s in summary)} checks, {n_figs + len(pair_html)} figures)</p>"
            f"<ul>{toc}<li><a href='#how-checks-decide'>how checks decide</a></li></ul>"
            f"{''.join(physics)}{''.join(pair_html)}{speed}{HOW_CHECKS_DECIDE}</body></html>")
    return page, summary


def write_report(paths, out, json_out=None, bench=None) -> tuple[Path, str]:
    """Report on the datasets (and benchmark JSONs) at ``paths`` into ``out``; update the index beside it."""
    paths = list(paths)
    out = Path(out)
    outputs = [("-o", out, "report"), ("-o", out.parent / "index.html", "index"),
               ("-o", out.parent / "index.json", "index-json")]
    if json_out:
        outputs.insert(1, ("--json", Path(json_out), "report-json"))
    # before anything is read or written: no output may destroy an input or a foreign file
    check_outputs(outputs, paths + ([bench] if bench else []))
    bench_paths = [p for p in paths if is_bench_json(p)] + ([bench] if bench else [])
    opened = {}
    data_paths = expand_sweeps([p for p in paths if not is_bench_json(p)], opened)
    check_outputs(outputs, data_paths)  # the runs of a combined sweep dataset are inputs too
    benches = [(load_bench(p), Path(p)) for p in bench_paths]
    datasets = [opened[Path(p)] if Path(p) in opened else load(p) for p in data_paths]
    names = [Path(p).stem for p in data_paths]
    page, summary = render(datasets, names, [Path(p) for p in data_paths], benches)
    atomic_write(out, page)
    verdict = worst(s["verdict"] for s in summary)
    doc = dict(generator=f"{GENERATOR} report", report=str(out), verdict=verdict, datasets=summary,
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
