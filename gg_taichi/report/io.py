"""Reading the inputs (datasets, study datasets, benchmark JSON) and writing pages atomically.

Inputs of ``gg-taichi report``:

* a gg_taichi dataset (netCDF with a ``spec`` attribute and ``temperature``),
* a study dataset (netCDF with a ``study`` attribute, variables ``err_*`` /
  ``floor_*`` against a cost ``wall_s``; see :mod:`gg_taichi.studies`),
* a sweep's combined dataset (attributes ``sweep`` and ``runs``): its runs are reported,
* a benchmark JSON written by ``make bench`` (:mod:`gg_taichi.bench.cpu`: keys
  ``results`` (EDMD cases) and ``sbm``), which adds the performance page.

Anything else is a :class:`ReportError` (one line, exit code 2).
"""

import hashlib
import html
import json
from pathlib import Path

from ..files import atomic_write
from .common import ReportError, scene
from .netcdf import open_run


def sha256(path) -> str:
    """SHA-256 of a file's bytes (the dataset hash of the provenance table)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def is_study(ds) -> bool:
    return bool(ds.attrs.get("study"))


def load(path):
    """Open a gg_taichi dataset or study dataset; ReportError (one line) for anything else. A run's dataset is
    read through netCDF4 (:func:`.netcdf.open_run`: xarray's numbers without its ~0.8 s of imports); any other
    file through xarray."""
    p = Path(path)
    if not p.exists():
        raise ReportError(f"{p}: no such file")
    if p.is_dir():
        raise ReportError(f"{p}: is a folder; give a dataset file written by gg-taichi run")
    ds = open_run(p)
    if ds is None:
        import xarray as xr  # on first use: a report of a run's dataset or of a bench JSON needs no xarray

        try:
            ds = xr.open_dataset(p)
        except Exception as exc:  # noqa: BLE001 - any reader failure means "not a dataset"
            raise ReportError(f"{p}: not a netCDF dataset ({type(exc).__name__}); "
                              "give a file written by gg-taichi run") from None
    if "spec" not in ds.attrs and ds.attrs.get("sweep") and ds.attrs.get("runs"):
        runs = [r.strip() for r in str(ds.attrs["runs"]).split(",") if r.strip()]
        raise SweepDataset(p, runs)
    if is_study(ds):
        if "wall_s" not in ds or not any(str(v).startswith("err_") for v in ds.data_vars):
            raise ReportError(f"{p}: study dataset without err_* variables or a wall_s cost; "
                              "give a file written by gg-taichi study")
        return ds
    if "spec" not in ds.attrs or "temperature" not in ds:
        raise ReportError(f"{p}: not a gg_taichi dataset (no spec attribute); give a file written by gg-taichi run")

    try:
        scene(ds)
    except Exception as exc:  # noqa: BLE001 - a spec this version cannot read
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ReportError(f"{p}: its spec attribute does not parse ({first}); "
                          "rerun it with this gg_taichi version") from None
    return ds


class SweepDataset(ReportError):
    """A sweep's combined dataset (``harness.combine``): :func:`expand_sweeps` reports its runs instead."""

    def __init__(self, path, runs):
        super().__init__(f"{path}: a combined sweep dataset; report its runs: {', '.join(map(str, runs))}")
        self.path, self.runs = Path(path), [Path(r) for r in runs]


def expand_sweeps(paths, loaded=None) -> list[Path]:
    """``paths`` with every combined sweep dataset replaced by its per-run datasets (attribute ``runs``);
    ``loaded``, a dict, receives each path's opened dataset, so that callers open every file once."""
    out = []
    for p in paths:
        try:
            ds = load(p)
            if loaded is not None:
                loaded[Path(p)] = ds
            out.append(Path(p))
        except SweepDataset as sw:
            missing = [r for r in sw.runs if not r.exists()]
            if missing:
                raise ReportError(f"{sw.path}: a combined sweep dataset whose run {missing[0]} is missing; "
                                  "rerun the sweep or report the runs' datasets") from None
            out += sw.runs
    return out


def is_bench_json(path) -> bool:
    return Path(path).suffix.lower() == ".json"


def load_bench(path) -> dict:
    """A ``make bench`` JSON document (``results``: EDMD cases, ``sbm``: SBM cases)."""
    p = Path(path)
    if not p.exists():
        raise ReportError(f"{p}: no such file")
    try:
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReportError(f"{p}: not a JSON file ({type(exc).__name__}); give bench-results/bench.json "
                          "written by make bench") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("results"), list) or not all(
            isinstance(r, dict) and "case" in r for r in doc["results"]):
        raise ReportError(f"{p}: not a benchmark JSON (no results list of cases); give "
                          "bench-results/bench.json written by make bench")
    return doc


def update_index(folder: Path, name: str, verdict: str):
    """``index.json`` (page -> verdict) and ``index.html`` linking every report in ``folder``."""
    folder = Path(folder)
    idx_json = folder / "index.json"
    try:
        entries = json.loads(idx_json.read_text()) if idx_json.exists() else {}
    except json.JSONDecodeError:
        entries = {}  # a damaged index is rebuilt from the reports written from now on
    entries[name] = verdict
    atomic_write(idx_json, json.dumps(entries, indent=2, sort_keys=True))
    rows = "".join(f"<tr class='{html.escape(v.replace(' ', '-'))}'><td><a href='{html.escape(k)}'>"
                   f"{html.escape(k)}</a></td><td>{html.escape(v)}</td></tr>"
                   for k, v in sorted(entries.items()))
    atomic_write(folder / "index.html",
                 "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>gg_taichi reports</title>"
                 "<style>body{font-family:sans-serif;max-width:50em;margin:auto;padding:1em}"
                 "td{border:1px solid #ccc;padding:.2em .6em}tr.pass td:last-child{background:#cfc}"
                 "tr.fail td:last-child{background:#fcc}tr.incomplete td:last-child{background:#fcc}"
                 "tr.inconclusive td:last-child{background:#fec}</style></head><body><h1>gg_taichi reports</h1>"
                 f"<table><tr><th>report</th><th>verdict</th></tr>{rows}</table></body></html>")
