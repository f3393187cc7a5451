"""``make bench``'s report case: the wall time of a whole ``gg-taichi report`` of the default experiment's dataset.

The dataset is written afresh by this code (``gg-taichi run`` of :data:`REPORT_SPEC`, the spec of ``make
experiment``, into a temporary folder), so the figure is of what this version writes and reads. One untimed
report first (the file and the package's modules in the page cache), then ``repeats`` timed ones, each a
fresh process with its own output folder: wall and CPU seconds (the process and its forked children),
medians with min-max. Every report of the one dataset must give the same page bytes and the same JSON (but its
own path), so a report that differs run to run cannot give a figure.
"""

import hashlib
import json
import os
import statistics
import tempfile
from pathlib import Path

from .machine import cpu_model, timed_cli

#: the case's name in ``--cases`` and in the JSON
REPORT_CASE = "report"

#: the dataset the case reports on: the default experiment's (``make experiment``), in the repository that holds
#: this package (the project installs editable, from its clone)
REPORT_SPEC = Path(__file__).resolve().parents[2] / "experiments" / "fig2-constant-eps.yaml"

def _report(dataset: Path, folder: Path) -> dict:
    """One timed ``gg-taichi report`` of ``dataset`` into ``folder`` (its page, JSON and index there)."""
    folder.mkdir()
    wall, cpu = timed_cli(["report", dataset, "-o", folder / "report.html", "--json", folder / "report.json"],
                          REPORT_CASE, "gg-taichi report")
    doc = json.loads((folder / "report.json").read_text())
    doc.pop("report", None)  # the page's own path
    page = (folder / "report.html").read_bytes()
    doc["page_sha256"] = hashlib.sha256(page).hexdigest()  # the page is the same bytes wherever it is written
    doc["figures"] = page.count(b"data:image/png;base64,")
    return dict(wall_s=wall, cpu_s=cpu, doc=doc)


def measure_report(repeats: int, spec: Path = REPORT_SPEC) -> dict:
    """The report case: ``gg-taichi run`` of ``spec`` into a temporary folder, one untimed report of the dataset,
    then ``repeats`` timed ones. Medians (min-max) of wall and CPU seconds, the dataset's size, the verdict and
    the number of checks and figures, the CPU model and the load average."""
    spec = Path(spec)
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    with tempfile.TemporaryDirectory(prefix="gg-taichi-report-bench-") as tmp:
        tmp = Path(tmp)
        dataset = tmp / f"{spec.stem}.nc"
        run_s, _ = timed_cli(["run", spec, "-o", dataset, "--no-progress"], REPORT_CASE, f"gg-taichi run {spec}")
        size = dataset.stat().st_size
        warm_up = _report(dataset, tmp / "warm-up")
        runs = [_report(dataset, tmp / f"report-{k}") for k in range(repeats)]
    docs = {json.dumps(r.pop("doc"), sort_keys=True) for r in [warm_up, *runs]}
    if len(docs) != 1:
        raise RuntimeError(f"bench case {REPORT_CASE}: {repeats + 1} reports of one dataset gave {len(docs)} "
                           "different pages or JSON documents")
    doc = json.loads(docs.pop())
    walls, cpus = [r["wall_s"] for r in runs], [r["cpu_s"] for r in runs]
    return dict(case=REPORT_CASE, spec=str(spec), dataset_bytes=size, dataset_run_s=run_s,
                verdict=doc.get("verdict"), checks=len(doc.get("checks", [])),
                figures=doc["figures"], repeats=repeats,
                wall_s=statistics.median(walls), wall_s_min=min(walls), wall_s_max=max(walls),
                cpu_s=statistics.median(cpus), cpu_model=cpu_model(),
                load_average=os.getloadavg()[0] if hasattr(os, "getloadavg") else None, runs=runs)


def _size(n_bytes: int) -> str:
    return f"{n_bytes / 1e6:.1f} MB" if n_bytes >= 1e5 else f"{n_bytes / 1e3:.0f} kB"


def table_line(rep: dict) -> str:
    """The case in one line of ``make bench``'s table."""
    return (f"report: gg-taichi report of {Path(rep['spec']).stem}'s dataset ({_size(rep['dataset_bytes'])}, "
            f"{rep['checks']} checks, {rep['figures']} figures, verdict {rep['verdict']}), whole process, medians "
            f"of {rep['repeats']}: {rep['wall_s']:.2f} s ({rep['wall_s_min']:.2f}-{rep['wall_s_max']:.2f}), "
            f"CPU {rep['cpu_s']:.2f} s" + (f"; load average {rep['load_average']:.2f}"
                                          if rep.get("load_average") is not None else ""))
