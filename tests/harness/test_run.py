"""The harness: spec -> tasks -> dataset (schema, attrs, round trip, caching, sweeps, Dask)."""

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from gg_taichi import harness, specs
from gg_taichi.harness import tasks
from scenes import small

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "small.nc"
    harness.run_spec(small(), out, progress=False, log=lambda m: None)
    return out


def test_schema_and_attributes(dataset):
    ds = xr.open_dataset(dataset)
    assert set(ds.dims) >= {"replica", "time", "particle", "spatial", "t_uniform", "lag", "length"}
    for name, dims in [("temperature", ("replica", "time")), ("msd", ("replica", "time")),
                       ("n_collisions", ("replica", "time")), ("n_events", ("replica", "time")),
                       ("position", ("replica", "time", "particle", "spatial")),
                       ("velocity", ("replica", "time", "particle", "spatial")),
                       ("uniform_position", ("replica", "t_uniform", "particle", "spatial")),
                       ("tamsd", ("length", "lag")), ("tamsd_sem", ("length", "lag"))]:
        assert ds[name].dims == dims, name
    for name in list(ds.data_vars) + list(ds.coords):
        assert "units" in ds[name].attrs and "long_name" in ds[name].attrs, name
    for key in ("title", "source", "history", "references", "spec", "spec_hash", "gg_taichi_version",
                "git_commit", "taichi_version", "arch", "precision", "seed", "wall_time_s",
                "collisions_per_s", "host"):
        assert key in ds.attrs, key
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert ds.attrs["complete"] == "true" and ds.attrs["arch"] == "cpu"
    assert ds.attrs["spec_hash"] == specs.spec_hash(specs.parse_spec(ds.attrs["spec"]))
    assert list(ds["spatial"].values) == ["x", "y", "z"]
    assert ds["time"].values[0] == 0.0 and np.all(np.diff(ds["time"].values) > 0)


def test_values_are_the_physics(dataset):
    """T(0) = T0 exactly, the MSD starts at 0, positions and MSD agree, counts grow."""
    ds = xr.open_dataset(dataset)
    np.testing.assert_allclose(ds.temperature[:, 0], 1.0, rtol=1e-12)
    assert np.all(ds.msd[:, 0] == 0)
    x = ds.position.values
    np.testing.assert_allclose(((x - x[:, :1]) ** 2).sum(-1).mean(-1), ds.msd.values, rtol=1e-12)
    assert np.all(np.diff(ds.n_collisions.values, axis=1) >= 0)
    assert ds.temperature.values[:, -1].max() < 0.5  # it cooled (Haff: T(60) ~ 0.1)
    # the uniform grid is the same trajectory: it matches the log grid where both sample
    t_common = np.intersect1d(ds.time.values, ds.t_uniform.values)
    for t in t_common:
        np.testing.assert_array_equal(ds.position.sel(time=t).values, ds.uniform_position.sel(t_uniform=t).values)
    # TAMSD at lag = length equals the MSD from t = 0 (Eq. 3 with one window)
    k = int(np.argmin(np.abs(ds.length.values - 30.0)))
    t_len = float(ds.length.values[k])
    j = int(np.argmin(np.abs(ds.lag.values - t_len)))
    u = ds.uniform_position.values
    i_len = int(round(t_len / 0.5))
    r2 = ((u[:, i_len] - u[:, 0]) ** 2).sum(-1).mean()
    np.testing.assert_allclose(float(ds.tamsd.values[k, j]), r2, rtol=1e-10)


def test_round_trip_equals_the_runner(dataset):
    ds = xr.open_dataset(dataset)
    res = tasks.run_task(small().to_yaml(), 0, 3)
    np.testing.assert_array_equal(ds.temperature.values, res.temperature)
    np.testing.assert_array_equal(ds.position.values, res.position)
    np.testing.assert_array_equal(ds.uniform_position.values, res.uniform_position)


def test_cache_hit_and_force(dataset, tmp_path):
    out = tmp_path / "c.nc"
    logs = []
    harness.run_spec(small(), out, progress=False, log=logs.append)
    mtime = out.stat().st_mtime_ns
    harness.run_spec(small(), out, progress=False, log=logs.append)
    assert out.stat().st_mtime_ns == mtime and logs[-1].startswith("up to date")
    harness.run_spec(small(**{"seed": 6}), out, progress=False, log=logs.append)  # new hash: reruns
    assert out.stat().st_mtime_ns != mtime and logs[-1].startswith("wrote")
    mtime = out.stat().st_mtime_ns
    harness.run_spec(small(**{"seed": 6}), out, force=True, progress=False, log=logs.append)
    assert out.stat().st_mtime_ns != mtime


def test_without_trajectories_keeps_only_summaries(tmp_path):
    out = tmp_path / "s.nc"
    harness.run_spec(small(**{"output.trajectories": False}), out, progress=False, log=lambda m: None)
    ds = xr.open_dataset(out)
    assert "position" not in ds and "uniform_position" not in ds and "tamsd" in ds
    assert not list(tmp_path.glob(".*"))  # no scratch or temporary file left


@pytest.mark.parametrize("level", ["none", "log", "uniform"])
def test_trajectory_levels_store_what_they_name_and_the_same_summaries(dataset, tmp_path, level):
    """none: T, MSD, counts, TAMSD; log: + positions and velocities on the log grid; uniform: + the uniform
    grid's positions. One file, no scratch beside it, and the same bits of everything they share."""
    out = tmp_path / f"{level}.nc"
    harness.run_spec(small(**{"output.trajectories": level}), out, progress=False, log=lambda m: None)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]
    ds, full = xr.open_dataset(out), xr.open_dataset(dataset)  # the module's dataset: true = uniform
    assert ("position" in ds) == ("velocity" in ds) == (level != "none")
    assert ("uniform_position" in ds) == (level == "uniform")
    for name in ("temperature", "msd", "n_collisions", "tamsd", "tamsd_sem", "tamsd_eb", "tamsd_replica",
                 *(("position", "velocity") if level != "none" else ())):
        assert ds[name].values.tobytes() == full[name].values.tobytes(), name


def test_the_runs_tamsd_is_the_full_history_trapezoid(dataset):
    """Every lag of the small scene is below the streaming window: the TAMSD accumulated during the run equals
    analysis.tamsd of the stored uniform positions (the oracle) to round-off, with its SE and EB."""
    from gg_taichi.analysis import tamsd

    ds = xr.open_dataset(dataset)
    ref = tamsd(ds.uniform_position.values, 0.5)
    np.testing.assert_array_equal(ds.lag.values, ref.lags)
    np.testing.assert_array_equal(ds.length.values, ref.lengths)
    np.testing.assert_allclose(ds.tamsd.values, ref.mean, rtol=1e-10)
    np.testing.assert_allclose(ds.tamsd_sem.values, ref.sem, rtol=1e-8)
    np.testing.assert_allclose(ds.tamsd_eb.values, ref.eb, rtol=1e-8)
    np.testing.assert_allclose(ds.tamsd_replica.values, ref.per_replica, rtol=1e-10)


def test_coarse_lags_stay_within_0p3_se_of_the_full_history(tmp_path):
    """300 spheres to 10 tau0, 3001 uniform samples: lags beyond the window (128) use every 2^l-th origin;
    the TAMSD stays within 0.3 SE of the full-history trapezoid at every (length, lag) -- issue 15's bound,
    measured on the paper scene in docs/performance.md."""
    from gg_taichi.analysis import lag_levels, tamsd
    from scenes import haff_small, run

    ds = xr.open_dataset(run(haff_small(trajectories=True, replicas=3), tmp_path / "h.nc"))
    ref = tamsd(ds.uniform_position.values, 10.0)
    assert lag_levels(ref.lag_steps).max() >= 4  # origins every 16 samples and coarser
    ok = np.isfinite(ref.mean)
    z = np.abs(ds.tamsd.values - ref.mean)[ok] / ref.sem[ok]
    assert z.max() < 0.3, z.max()


def test_sweep_writes_each_run_and_a_combined_dataset(tmp_path):
    base = small(**{"output.trajectories": False}).to_dict()
    base["sampling"].pop("uniform_dt", None)
    base["sampling"].pop("uniform_t_max", None)
    base["sweep"] = {"restitution.value": [0.5, 0.9]}
    spec = specs.parse_spec(base)
    paths = harness.run_spec(spec, out_dir=tmp_path, progress=False, log=lambda m: None)
    assert len(paths) == 3
    comb = xr.open_dataset(paths[-1])
    assert comb.sizes["run"] == 2 and list(comb["restitution_value"].values) == [0.5, 0.9]
    # stronger dissipation cools faster
    assert float(comb.temperature.isel(run=0)[:, -1].mean()) < float(comb.temperature.isel(run=1)[:, -1].mean())


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dask_cluster_gives_the_same_bits(dataset, tmp_path):
    """A real `dask scheduler` and `dask worker` on 127.0.0.1, one replica per task."""
    port = _free_port()
    dask = str(Path(sys.executable).with_name("dask"))
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    sched = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    worker = None
    try:
        worker = subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1",
                                   "--nthreads", "1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        from distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(f"tcp://127.0.0.1:{port}", timeout="5s") as c:
                    c.wait_for_workers(1, timeout=30)
                break
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.5)
        out = tmp_path / "dask.nc"
        harness.run_spec(small(), out, scheduler=f"tcp://127.0.0.1:{port}", progress=False, log=lambda m: None)
        a, b = xr.open_dataset(dataset), xr.open_dataset(out)
        assert b.attrs["tasks"] == 3
        for v in a.data_vars:
            assert np.array_equal(a[v].values, b[v].values, equal_nan=True), v
    finally:
        for p in (worker, sched):
            if p is not None:
                p.terminate()
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()


def test_physical_stop_keeps_an_incomplete_dataset(tmp_path, monkeypatch):
    """A collapse mid-run: RunStopped (exit 3), the samples so far kept, marked incomplete."""
    from gg_taichi.engine import EDMD, CollapseError

    real = EDMD.advance_samples

    def failing(self, times, block, chunk_events=None):
        """The block's samples up to t = 10 taken (next_sample says how far), then the stop."""
        ok = times[times <= 10.0]
        real(self, ok, block, chunk_events)
        if ok.size < times.size:
            raise CollapseError("simulated time stalled at t = 10 (inelastic collapse); regularise")

    monkeypatch.setattr(EDMD, "advance_samples", failing)
    out = tmp_path / "stop.nc"
    with pytest.raises(harness.RunStopped, match="incomplete"):
        harness.run_spec(small(), out, progress=False, log=lambda m: None)
    ds = xr.open_dataset(out)
    assert ds.attrs["complete"] == "false" and "collapse" in ds.attrs["incomplete_reason"]
    t = ds.time.values
    T = ds.temperature.values
    assert np.all(np.isfinite(T[:, t <= 10.0])) and np.all(np.isnan(T[:, t > 10.0]))


def test_the_estimate_sizes_the_dataset_and_its_collisions(dataset):
    """gg-taichi check's figures against the run: the file's bytes within 64 kB (HDF5 structure), the collisions
    within kinetic theory's accuracy at N = 120 (Enskog's chi and Haff's law at low density: 15 %)."""
    from gg_taichi.harness.estimate import estimate

    est = estimate(small())
    assert abs(est.dataset_bytes - dataset.stat().st_size) < 64 << 10
    collisions = xr.open_dataset(dataset).n_collisions.values[:, -1].sum()
    assert est.work == pytest.approx(collisions, rel=0.15)
