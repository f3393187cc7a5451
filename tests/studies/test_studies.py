"""The SBM speed-against-error study: dataset, exact at the floor, Euler first order."""

from pathlib import Path

import pytest
import xarray as xr

from scenes import sbm_ultraslow

from gg_taichi import report, specs, studies

SPEC = sbm_ultraslow("study-small", 4000, 60.0, 8, 0.8, replicas=2, seed=11)


def sbm_study(folder: str) -> str:
    """A job (a child process beside the other tests: tests/background.py): the SBM study of SPEC; its dataset."""
    return str(studies.sbm_speed_error(specs.parse_spec(SPEC), [0.1, 0.2, 0.4, 0.8], Path(folder) / "s.nc",
                                       log=lambda m: None))


def study_file(doc: dict, folder: str) -> str:
    """A job: the study ``doc`` from its file, as ``gg-taichi study`` runs it; its dataset."""
    path = write_study(Path(folder), doc)
    return str(studies.run_study_file(path, Path(folder) / "out.nc", log=lambda m: None))


def _job(name, *args):
    return background.call(f"test_studies:{name}", *args, job_path=background.paths_of(__file__))


def _dataset(tmp_path_factory, name):
    """The dataset of job ``name`` of JOBS, opened."""
    return xr.open_dataset(background.value(name, JOBS, tmp_path_factory))


@pytest.mark.slow
@pytest.mark.background("study-sbm")
def test_study_dataset_and_checks(tmp_path_factory):
    ds = _dataset(tmp_path_factory, "study-sbm")
    out = ds.encoding["source"]
    # exact, midpoint, euler over the 4 caps, and the exact integrator without a cap (dt = inf)
    assert dict(ds.sizes) == {"integrator": 3, "dt": 5} and list(ds.integrator.values) == ["exact", "midpoint", "euler"]
    assert np.isinf(ds.dt.values[-1])
    for v in ("wall_s", "err_temperature", "err_msd", "err_tamsd", "floor_tamsd", "particle_steps_per_s",
              "msd_pull_max"):
        assert v in ds and "units" in ds[v].attrs
    assert np.isnan(ds.sel(integrator="euler").wall_s.values[-1])  # needs a cap: not run
    euler = ds.sel(integrator="euler").err_tamsd.values
    assert euler[-2] > 4 * euler[0]  # grows with dt
    ex = ds.sel(integrator="exact")
    assert float(ex.err_tamsd.max()) < 4 * float(ds.floor_tamsd.max())
    assert float(ex.msd_pull_max.max()) < 4  # at the floor at every log time, up to one step per interval
    # one step per output interval costs less than the smallest cap: the integrator's own time (the run's wall
    # time also holds the compile and the streaming TAMSD, the same work at every dt)
    assert float(ex.particle_steps_per_s.isel(dt=-1)) > 0
    assert float(ex.integration_s.isel(dt=-1)) < float(ex.integration_s.isel(dt=0))
    verdicts = {c.name: c.verdict for c in report.run_checks(report.load(out))}
    assert verdicts["sbm-exact-tamsd"] == "pass" and verdicts["sbm-euler-order"] == "pass"


# ---------------------------------------------------------------- the EDMD and TAMSD studies
import subprocess  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402

import background  # noqa: E402

from gg_taichi.studies import common  # noqa: E402

PAPER = {"name": "paper-small", "model": "edmd",
         "system": {"n_particles": 1000, "box_length": 40.0, "radius": 1.0, "mass": 1.0},
         "restitution": {"law": "constant", "value": 0.8},
         "initial": {"temperature": 1.0, "placement": "random"},
         "sampling": {"t_end": 6400.0, "log_samples": 100, "uniform_dt": 32.0, "uniform_t_max": 6400.0},
         "output": {"trajectories": False}, "replicas": 4, "seed": 2015, "backend": {"arch": "cpu"}}


def write_study(tmp_path, doc, name="study.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


def run_file(tmp_path, doc):
    path = write_study(tmp_path, doc)
    out = studies.run_study_file(path, tmp_path / "out.nc", log=lambda m: None)
    return path, xr.open_dataset(out)


#: the studies of the slow tests below (jobs: JOBS)
ENSEMBLE = {"study": "edmd-ensemble-error", "scene": PAPER, "points": [[125, 4], [125, 16], [500, 16]], "n_lags": 5}
PRECISION = {"study": "edmd-precision", "threads": 1,
             "scene": dict(PAPER, system={"n_particles": 250, "box_length": 25.198421}, replicas=2,
                           sampling={"t_end": 300.0, "log_samples": 30}),
             "cases": [{"label": "eps=1", "set": {"restitution.value": 1.0}}]}
TAMSD_GRID = {"study": "tamsd-grid", "factors": [1, 2, 8, 32], "lags": [32, 256],
              "scene": dict(PAPER, system={"n_particles": 250, "box_length": 25.198421}, replicas=2,
                            sampling={"t_end": 2048.0, "log_samples": 20, "uniform_dt": 1.0})}


def assert_schema(ds, study, default):
    """The documented study schema: point labels, wall_s, err_*/floor_*, attrs."""
    assert ds.attrs["study"] == study
    for key in ("spec", "spec_hash", "title", "comment", "default"):
        assert ds.attrs[key], key
    assert ds.attrs["default"].startswith(default)
    assert ds["default"].dims == ("point",) and ds["default"].values.sum() == (default in ds.point.values)
    assert list(ds.sizes) == ["point"] and ds.point.dtype.kind in "OU"
    assert "wall_s" in ds and ds.wall_s.attrs["units"] == "s" and np.all(ds.wall_s.values > 0)
    errs = [v for v in ds.data_vars if v.startswith("err_")]
    assert errs
    for v in errs + [v for v in ds.data_vars if v.startswith("floor_")]:
        assert ds[v].dims == ("point",) and "long_name" in ds[v].attrs and ds[v].attrs["units"] == "1"
    # the spec attribute is a runnable study spec with the same hash
    doc = yaml.safe_load(ds.attrs["spec"])
    assert doc["study"] == study


@pytest.mark.slow
@pytest.mark.background("study-ensemble")
def test_ensemble_error_floor_scales_as_inverse_sqrt_of_ensemble(tmp_path_factory):
    """Jackknife SEs of tau0 and of the TAMSD exponent fall as (N R)^-1/2; errors within floors.

    Tolerance from the spread of a jackknife SE over R replicas: sd(ln SE) ~ 1/sqrt(2(R-1)).
    """
    ds = _dataset(tmp_path_factory, "study-ensemble")
    assert_schema(ds, "edmd-ensemble-error", "N=1000 x 4 replicas")
    assert list(ds.point.values) == ["N=125 x 4 replicas", "N=125 x 16 replicas", "N=500 x 16 replicas"]
    x = np.log(ds.ensemble_size.values.astype(float))
    sd = 1 / np.sqrt(2 * (ds.replicas.values - 1))
    slopes, sigmas = [], []
    for q in ("tau0", "tamsd_exponent"):
        y = np.log(ds[f"floor_{q}"].values)
        w = 1 / sd**2
        xm = (w * x).sum() / w.sum()
        k = (w * (x - xm) * (y - (w * y).sum() / w.sum())).sum() / (w * (x - xm) ** 2).sum()
        slopes.append(k)
        sigmas.append(1 / np.sqrt((w * (x - xm) ** 2).sum()))
    k, sk = np.mean(slopes), np.sqrt(np.sum(np.square(sigmas))) / 2
    print(f"d ln SE / d ln(NR) = {slopes} -> {k:.3f} +- {sk:.3f}")
    assert sk < 0.15 and abs(k + 0.5) < 3 * sk  # and a flat SE (k = 0) is > 3 sigma away
    # the exponent's errors against the pooled reference of the other points are of the floor's size
    err, floor = ds.err_tamsd_exponent.values, ds.floor_tamsd_exponent.values
    assert np.all(np.isfinite(err)) and np.sqrt(np.mean((err / floor) ** 2)) < 3
    # tau0 of the two N = 125 ensembles agree within their floors (N = 125 itself cools ~3 %
    # faster than N >= 250, a finite-size effect that err_tau0 against N = 500 shows)
    t, se = ds.tau0.values[:2], ds.tau0_se.values[:2]
    assert abs(t[0] - t[1]) < 3 * np.hypot(*se) and np.all(np.isfinite(ds.err_tau0.values))
    # the exponent of Delta/t, and tau0 near kinetic theory (its ~1.7 % offset)
    assert np.all(np.abs(ds.tamsd_exponent.values - 1) < 0.1)
    assert np.all(ds.err_tau0_theory.values < 0.1)


def test_ensemble_study_refuses_a_window_without_lags(tmp_path):
    scene = dict(PAPER, sampling={"t_end": 1000.0, "log_samples": 50, "uniform_dt": 10.0})
    doc = {"study": "edmd-ensemble-error", "scene": scene, "n_particles": [125], "replicas": [2, 4]}
    with pytest.raises(studies.StudyError, match="TAMSD window.*empty"):
        run_file(tmp_path, doc)


@pytest.mark.slow
@pytest.mark.background("study-precision")
def test_precision_f32_drifts_more_than_f64_at_eps_1(tmp_path_factory):
    """Elastic gas: f64 keeps T to round-off, f32 drifts by orders of magnitude more; no overlaps."""
    ds = _dataset(tmp_path_factory, "study-precision")
    assert_schema(ds, "edmd-precision", "f64 eps=1")
    e = dict(zip(ds.precision.values, ds.err_energy.values))
    p = dict(zip(ds.precision.values, ds.err_momentum.values))
    print(f"|T/T0 - 1|: {e}; |P|/N/v_th: {p}")
    assert e["f64"] < 1e-10 and e["f32"] > 1e-7 and e["f32"] > 1e3 * e["f64"]
    assert p["f32"] > 1e3 * p["f64"]
    assert np.all(ds.min_gap.values > -1e-4) and np.all(ds.collisions.values > 3e4)
    assert np.all(np.isnan(ds.err_tau0.values))  # no Haff law at eps = 1


@pytest.mark.slow
@pytest.mark.background("study-tamsd-grid")
def test_tamsd_grid_coarser_costs_less_and_errs_more(tmp_path_factory):
    ds = _dataset(tmp_path_factory, "study-tamsd-grid")
    assert_schema(ds, "tamsd-grid", "dt=1 (x1)")
    wall, mem = ds.wall_s.values, ds.peak_memory.values
    assert wall[-1] < wall[0] / 4 and mem[-1] < mem[0] / 4 and np.all(np.diff(mem) < 0)
    err = ds.err_tamsd_lag32.values
    assert np.isnan(err[0]) and err[1] < err[2] < err[3]
    # halving the grid is invisible at the statistical floor; 32 x dt at Delta = 32 is not free
    assert err[1] < 0.1 * ds.floor_tamsd_lag32.values[1] and err[3] > err[1] * 30


@pytest.mark.parametrize("doc,needle", [
    ({"study": "edmd-ensembel-error"}, "did you mean 'edmd-ensemble-error'"),
    ({"study": "edmd-ensemble-error", "scene": PAPER, "n_particle": [100], "replicas": [2]},
     "n_particle: unknown key; did you mean 'n_particles'"),
    ({"study": "edmd-ensemble-error", "scene": PAPER, "n_particles": [100], "replicas": [1]},
     "replicas.0"),
    ({"study": "edmd-ensemble-error", "scene": PAPER, "n_particles": [100], "points": [[100, 2], [200, 2]]},
     "either n_particles and replicas .* or points"),
    ({"study": "edmd-precision", "scene": "missing.yaml", "cases": [{"label": "a"}]}, "scene: .*no such file"),
    ({"study": "edmd-precision", "scene": PAPER, "set": {"restitution.value": 1.5},
      "cases": [{"label": "a"}]}, "restitution.value"),
    ({"study": "tamsd-grid", "scene": PAPER, "lags": [48]}, "not a multiple of the coarsest spacing"),
    ({"study": "edmd-precision", "scene": PAPER, "set": {"sampling.t_end.x": 1.0}, "cases": [{"label": "a"}]},
     r"set\.sampling\.t_end\.x: 'sampling\.t_end' is not a block of the scene; give a dotted path to a key"),
])
def test_bad_study_specs_are_one_line(tmp_path, doc, needle):
    import re

    with pytest.raises(studies.StudyError) as info:
        path = write_study(tmp_path, doc)
        study, scene, fn = studies.load_study(path)
        if doc["study"] in ("tamsd-grid", "edmd-ensemble-error"):  # checked before any run
            fn(study, scene, tmp_path / "o.nc", log=lambda m: None, source=str(path))
    msg = str(info.value)
    assert "\n" not in msg and re.search(needle, msg), msg


def test_study_spec_hash_is_independent_of_how_the_scene_is_given(tmp_path):
    scene_file = tmp_path / "scene.yaml"
    scene_file.write_text(yaml.safe_dump(PAPER))
    a = {"study": "edmd-ensemble-error", "scene": "scene.yaml", "set": {"replicas": 8},
         "n_particles": [125, 250], "replicas": [2, 4]}
    b = dict(a, scene=dict(PAPER, replicas=8), set={})
    hashes = []
    for i, doc in enumerate((a, b)):
        study, scene, _ = studies.load_study(write_study(tmp_path, doc, f"s{i}.yaml"))
        hashes.append(common.canonical(study, scene))
    assert hashes[0] == hashes[1]
    # and the canonical YAML is itself a study spec with that hash
    p = tmp_path / "again.yaml"
    p.write_text(hashes[0][0])
    study, scene, _ = studies.load_study(p)
    assert common.canonical(study, scene)[1] == hashes[0][1]
    c = dict(a, n_particles=[125, 500])
    study, scene, _ = studies.load_study(write_study(tmp_path, c, "c.yaml"))
    assert common.canonical(study, scene)[1] != hashes[0][1]


def test_cli_study_errors_exit_2_with_one_line(tmp_path):
    bad = write_study(tmp_path, {"study": "tamsd-grid", "scene": PAPER, "lags": [32], "factors": [1]})
    proc = subprocess.run([sys.executable, "-m", "gg_taichi.cli", "study", str(bad), "-o",
                           str(tmp_path / "x.nc")], capture_output=True, text=True, timeout=120)
    lines = [l for l in proc.stderr.splitlines() if l.strip() and not l.startswith("[Taichi]")]
    assert proc.returncode == 2 and len(lines) == 1 and "factors" in lines[0], proc.stderr
    assert not (tmp_path / "x.nc").exists()


@pytest.mark.parametrize("name", ["sbm-speed-error", "edmd-ensemble-error", "edmd-precision", "tamsd-grid"])
def test_shipped_study_specs_load(name):
    """experiments/studies/<name>.yaml selects its study; make <name> runs it."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "experiments" / "studies" / f"{name}.yaml"
    study, scene, fn = studies.load_study(path)
    assert study.study == name and scene is not None and callable(fn)
    if name == "edmd-ensemble-error":  # the default specs' ensemble is one of the points
        assert scene.system.n_particles in study.n_particles and scene.replicas in study.replicas
    makefile = (path.parents[2] / "Makefile").read_text()
    assert f"experiments/studies/{name}.yaml" in makefile or "experiments/studies/$@.yaml" in makefile


_SMALL_SBM = yaml.safe_dump(yaml.safe_load(SPEC.replace("n_particles: 4000", "n_particles: 500")
                                          .replace("t_end: 60.0", "t_end: 8.0")
                                          .replace("uniform_t_max: 60.0", "uniform_t_max: 8.0")))
_STUDY = (sys.executable, "-m", "gg_taichi.cli", "study")
#: `gg-taichi study` of a plain SBM spec with --dt, and of an EDMD study with --dt: run beside the other tests
JOBS = {"study-sbm-dt": background.argv(*_STUDY, "{dir}/sbm.yaml", "-o", "{dir}/sbm.nc", "--dt", "0.1", "0.4",
                                        files={"sbm.yaml": _SMALL_SBM}, timeout=300),
        "study-grid-dt": background.argv(*_STUDY, "{dir}/grid.yaml", "-o", "{dir}/g.nc", "--dt", "0.1", timeout=300,
                                         files={"grid.yaml": yaml.safe_dump({"study": "tamsd-grid", "scene": PAPER,
                                                                             "lags": [1024]})}),
        # the slow studies above, each in a child beside the other tests
        "study-sbm": _job("sbm_study", "{dir}"),
        "study-ensemble": _job("study_file", ENSEMBLE, "{dir}"),
        "study-precision": _job("study_file", PRECISION, "{dir}"),
        "study-tamsd-grid": _job("study_file", TAMSD_GRID, "{dir}")}


@pytest.mark.slow
@pytest.mark.background("study-sbm-dt", "study-grid-dt")
def test_cli_plain_sbm_spec_is_the_sbm_study_and_dt_is_sbm_only(tmp_path):
    proc = background.result("study-sbm-dt", JOBS["study-sbm-dt"], tmp_path / "sbm")
    assert proc.returncode == 0, proc.stderr
    ds = xr.open_dataset(proc.folder / "sbm.nc")
    assert ds.attrs["study"] == "sbm-speed-error" and list(ds.dt.values) == [0.1, 0.4, np.inf]
    proc = background.result("study-grid-dt", JOBS["study-grid-dt"], tmp_path / "grid")
    lines = [l for l in proc.stderr.splitlines() if l.strip() and not l.startswith("[Taichi]")]
    assert proc.returncode == 2 and len(lines) == 1 and "--dt" in lines[0], proc.stderr
    assert not (proc.folder / "g.nc").exists()


def test_the_precision_study_runs_the_engine_without_drift_removal(monkeypatch):
    """The study measures the momentum round-off that the engine's Galilean shift would hide."""
    import math

    from gg_taichi.harness import tasks
    from gg_taichi.studies import precision

    seen = {}

    class Built(Exception):
        pass

    def engine_for(spec, replicas, **overrides):
        seen.update(overrides)
        raise Built

    from gg_taichi import backend

    monkeypatch.setattr(tasks, "engine_for", engine_for)
    monkeypatch.setattr(backend, "init", lambda *a, **k: None)  # the engine is never built
    text = "name: p\nsystem: {n_particles: 8, box_length: 12.0}\nrestitution: {law: constant, value: 1.0}\n" \
           "sampling: {t_end: 1.0, log_samples: 3}\nseed: 1\nbackend: {arch: cpu}\n"
    try:
        precision.measure(text, 1)
    except Built:
        pass
    assert seen.get("momentum_tolerance") == math.inf
