"""The output guard (gg_taichi.files.check_outputs) on every output flag of every command.

No command may overwrite a file it did not write: each output may replace an earlier output of
its own kind, never an input, a foreign file, another command's output or a folder.  Each
refusal is one line, exit 2, before anything runs, and the file is left byte for byte.
"""

import json
import subprocess
import sys
from pathlib import Path

import netCDF4
import pytest

from cli_spec import GOOD
from gg_taichi.files import OUTPUT_KINDS, OutputError, check_outputs

sys.path.insert(0, str(Path(__file__).parent / "report"))  # the synthetic datasets of the report tests
from report_synthetic import haff_dataset  # noqa: E402


def cli(*args, cwd=None, module="gg_taichi.cli"):
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300, stdin=subprocess.DEVNULL)


def refused(proc, *needles):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [l for l in proc.stderr.splitlines() if l.strip() and not l.startswith("[Taichi]")]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def netcdf(path, **attrs):
    with netCDF4.Dataset(path, "w") as nc:
        nc.createDimension("x", 1)
        nc.setncatts(attrs)
    return path


# one sample of every kind of output, as its writer leaves it
def _samples(d: Path) -> dict:
    ds, _ = haff_dataset(R=4)
    data = d / "data.nc"
    ds.to_netcdf(data)
    from gg_taichi import report

    report.write_report([data], d / "rep" / "r.html", d / "rep" / "r.json")
    return {
        "dataset": netcdf(d / "run.nc", spec_hash="abc", complete="true"),
        "study": netcdf(d / "study.nc", study="sbm-speed-error"),
        "report": d / "rep" / "r.html",
        "report-json": d / "rep" / "r.json",
        "index": d / "rep" / "index.html",
        "index-json": d / "rep" / "index.json",
        "bench": _write(d / "bench.json", json.dumps({"results": [], "compile_cold_s": 1.0, "sbm": []})),
        "bench-gpu": _write(d / "gpu.json", json.dumps({"baseline": {}, "f64": {}, "f32": {}, "f32_error": {}})),
    }


def _write(path, text):
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    return _samples(tmp_path_factory.mktemp("kinds"))


@pytest.mark.parametrize("kind", sorted(OUTPUT_KINDS))
def test_each_kind_may_replace_only_its_own_earlier_output(samples, kind, tmp_path):
    check_outputs([("-o", samples[kind], kind)])  # its own kind: fine
    check_outputs([("-o", tmp_path / "new", kind)])  # a new file: fine
    for other, path in samples.items():
        if other != kind:  # another kind's output is as foreign as any file
            with pytest.raises(OutputError, match="exists and is not a"):
                check_outputs([("-o", path, kind)])


def test_foreign_files_folders_inputs_and_twins_are_refused(tmp_path):
    spec = _write(tmp_path / "spec.yaml", GOOD)
    for kind in OUTPUT_KINDS:
        with pytest.raises(OutputError, match="exists and is not a"):
            check_outputs([("-o", spec, kind)])
        with pytest.raises(OutputError, match="is a folder"):
            check_outputs([("-o", tmp_path, kind)])
    new = tmp_path / "new.html"
    with pytest.raises(OutputError, match="names an input"):
        check_outputs([("-o", spec, "report")], inputs=[spec])
    with pytest.raises(OutputError, match="-o and --json name the same file"):
        check_outputs([("-o", new, "report"), ("--json", new, "report-json")])
    link = tmp_path / "link.nc"
    link.symlink_to(spec)
    with pytest.raises(OutputError, match="names an input"):
        check_outputs([("-o", link, "dataset")], inputs=[spec])


# ------------------------------------------------------------------ every command, every output flag
@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmd")
    ds, _ = haff_dataset(R=4)
    ds.to_netcdf(d / "my.nc")
    ds.to_netcdf(d / "other.nc")
    _write(d / "my.yaml", GOOD)
    _write(d / "study.yaml", "study: tamsd-grid\nscene: my.yaml\nfactors: [1, 2]\nlags: [1]\n")
    return d


def _bytes(d):
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}


@pytest.mark.parametrize("args,needles", [
    # the cases: a spec and a second dataset given as outputs
    (["report", "my.nc", "-o", "my.yaml", "--json", "other.nc"], ["my.yaml", "not a gg-taichi HTML report"]),
    (["report", "my.nc", "-o", "out.html", "--json", "other.nc"], ["other.nc", "not a gg-taichi report JSON"]),
    (["report", "my.nc", "-o", "copy.nc"], ["copy.nc", "not a gg-taichi HTML report"]),
    (["report", "my.nc", "-o", "my.nc"], ["my.nc", "-o names an input"]),
    (["report", "my.nc", "-o", "out.html", "--json", "my.nc"], ["--json names an input"]),
    (["report", "my.nc", "-o", "out.html", "--json", "out.html"], ["-o and --json name the same file"]),
    (["report", "my.nc", "-o", "."], ["is a folder"]),
    (["run", "my.yaml", "-o", "my.yaml"], ["my.yaml", "not a gg-taichi dataset"]),
    (["run", "my.yaml", "-o", "my.nc"], ["my.nc", "not a gg-taichi dataset"]),
    (["study", "study.yaml", "-o", "study.yaml"], ["names an input"]),
    (["study", "study.yaml", "-o", "my.nc"], ["my.nc", "not a gg-taichi study dataset"]),
    (["bench", "--cases", "elastic-1e3", "-o", "my.yaml"], ["my.yaml", "not a gg-taichi bench JSON"]),
])
def test_cli_refuses_and_leaves_every_file(files, args, needles):
    if "copy.nc" in args:
        (files / "copy.nc").write_bytes((files / "my.nc").read_bytes())
    before = _bytes(files)
    refused(cli(*args, cwd=files), *needles)
    assert _bytes(files) == before


def test_bench_gpu_refuses_a_foreign_output(files):
    before = _bytes(files)
    refused(cli("-o", "my.yaml", "--arch", "cpu", cwd=files, module="gg_taichi.bench.gpu"),
            "my.yaml", "not a gg-taichi bench-gpu JSON")
    assert _bytes(files) == before


def test_report_refuses_a_foreign_index_beside_its_page(files, tmp_path):
    (tmp_path / "index.html").write_text("<html>my own page</html>")
    refused(cli("report", files / "my.nc", "-o", tmp_path / "r.html", cwd=files),
            "index.html", "not a gg-taichi report index")
    assert (tmp_path / "index.html").read_text() == "<html>my own page</html>"
    assert not (tmp_path / "r.html").exists()


@pytest.mark.slow
def test_report_replaces_its_own_earlier_report(files, tmp_path):
    for _ in range(2):  # the second run overwrites the first's page, JSON and index
        proc = cli("report", files / "my.nc", "-o", tmp_path / "r.html", "--json", tmp_path / "r.json")
        assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "r.json").read_text())["generator"] == "gg_taichi report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html", "index.json", "r.html", "r.json"]
