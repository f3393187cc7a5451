"""Files written whole or not at all: a temporary beside the target, then a rename."""

import contextlib
import os
from pathlib import Path


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``,
    on any failure (or interruption) it is removed, so a reader never sees half a file
    and the old file stays.  The name ``.<name>.tmp-<pid>`` is the one the harness's
    sweep of temporaries left by killed runs recognises."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write(path, text: str) -> Path:
    """Write ``text`` to ``path`` (parents created) through :func:`atomic_output`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return path


# ---------------------------------------------------------------- the output guard
# No command overwrites a file it did not create.  Every output flag of every command
# (run -o, study -o, report -o / --json and the index beside it, bench -o, bench-gpu -o)
# goes through :func:`check_outputs` before anything runs or is written: an output may
# replace only an earlier output of its own kind, never an input, a foreign file or a folder.

#: the marker that gg_taichi writes into its HTML pages and JSON documents
GENERATOR = "gg_taichi"


class OutputError(ValueError):
    """An output path that would destroy something (one line: what, and what to do)."""


def _head(path, n=4096) -> bytes:
    with open(path, "rb") as f:
        return f.read(n)


def _netcdf_attrs(path) -> dict:
    if not _head(path, 8).startswith((b"CDF", b"\x89HDF")):
        return {}
    import netCDF4

    try:
        with netCDF4.Dataset(path) as nc:
            return {k: nc.getncattr(k) for k in nc.ncattrs()}
    except OSError:
        return {}


def _json(path):
    import json

    try:
        return json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None


def _is_run_dataset(path) -> bool:
    """A dataset of ``gg-taichi run``: spec_hash (complete or not), or a sweep's combined dataset."""
    a = _netcdf_attrs(path)
    return "spec_hash" in a or ("sweep" in a and "runs" in a)


def _is_study_dataset(path) -> bool:
    return "study" in _netcdf_attrs(path)


def _is_report_html(path) -> bool:
    head = _head(path)
    return (b"<meta name='generator' content='gg_taichi report'>" in head
            or b"<title>gg_taichi report: " in head)  # pages written before the marker


def _is_report_json(path) -> bool:
    doc = _json(path)
    return isinstance(doc, dict) and {"report", "verdict", "checks"} <= set(doc)


def _is_index_html(path) -> bool:
    return b"<title>gg_taichi reports</title>" in _head(path)


def _is_index_json(path) -> bool:
    doc = _json(path)
    return isinstance(doc, dict) and all(isinstance(k, str) and isinstance(v, str) for k, v in doc.items())


def _is_bench_json(path) -> bool:
    doc = _json(path)
    return isinstance(doc, dict) and isinstance(doc.get("results"), list) and "compile_cold_s" in doc


def _is_bench_gpu_json(path) -> bool:
    doc = _json(path)
    return isinstance(doc, dict) and {"baseline", "f64", "f32", "f32_error"} <= set(doc)


#: output kind -> (what it is, in words; recogniser of an earlier output of that kind)
OUTPUT_KINDS = {
    "dataset": ("gg-taichi dataset", _is_run_dataset),
    "study": ("gg-taichi study dataset", _is_study_dataset),
    "report": ("gg-taichi HTML report", _is_report_html),
    "report-json": ("gg-taichi report JSON", _is_report_json),
    "index": ("gg-taichi report index", _is_index_html),
    "index-json": ("gg-taichi report index JSON", _is_index_json),
    "bench": ("gg-taichi bench JSON", _is_bench_json),
    "bench-gpu": ("gg-taichi bench-gpu JSON", _is_bench_gpu_json),
}


def _same(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs, inputs=()) -> None:
    """Refuse, with :class:`OutputError`, before anything is written, any output that would
    destroy a file: ``outputs`` is a list of (flag, path, kind of :data:`OUTPUT_KINDS`).

    An output may not be a folder, one of the ``inputs``, the same file as another output,
    or an existing file that is not an earlier output of its own kind.  Missing files pass.
    """
    outputs = [(flag, Path(p), kind) for flag, p, kind in outputs]
    inputs = [Path(p) for p in inputs]
    seen = []
    for flag, path, kind in outputs:
        words, recognise = OUTPUT_KINDS[kind]
        if path.is_dir():
            raise OutputError(f"{path}: is a folder; give a file path for {flag}")
        for src in inputs:
            if _same(path, src) or path.resolve() == src.resolve():
                raise OutputError(f"{path}: {flag} names an input of this command; choose another {flag} path")
        for other_flag, other in seen:
            if path.resolve() == other.resolve() or _same(path, other):
                raise OutputError(f"{path}: {other_flag} and {flag} name the same file; give them different paths")
        seen.append((flag, path))
        if path.exists() or path.is_symlink():
            try:
                ok = path.is_file() and recognise(path)
            except OSError:
                ok = False
            if not ok:
                raise OutputError(f"{path}: exists and is not a {words}; remove it or choose another {flag} "
                                  "path (gg-taichi never overwrites a file it did not write)")
