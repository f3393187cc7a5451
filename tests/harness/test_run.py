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
    from gg_taichi.harness.estimate import estimate

    out = tmp_path / f"{level}.nc"
    spec = small(**{"output.trajectories": level})
    harness.run_spec(spec, out, progress=False, log=lambda m: None)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]
    assert abs(out.stat().st_size - estimate(spec).dataset_bytes) < 30e3  # gg-taichi check's size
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


def test_coarse_lags_of_the_paper_scene_stay_within_0p3_se_of_the_full_history(monkeypatch):
    """The paper scene (N = 1000, eps = 0.8, uniform dt = 1), 2 replicas to t = 5000, the window the default
    experiment gets (128: lags >= 128 over every 2^l-th origin): the TAMSD within 0.3 SE of the full-history
    trapezoid at every (length, lag) -- issue 15's bound (the default experiment itself: 0.18, docs/performance.md),
    the SE being that of the particles' mean."""
    import importlib
    import warnings

    from gg_taichi.analysis import lag_levels, tamsd, tamsd_from_traces

    monkeypatch.setattr(importlib.import_module("gg_taichi.analysis.tamsd"), "WINDOW_BUDGET", 0.0)  # the smallest window, as for 4 x 1000 particles
    text = (Path(__file__).parents[2] / "experiments" / "fig2-constant-eps.yaml").read_text()
    spec = specs.parse_spec(text).to_dict()
    spec["replicas"], spec["sampling"]["t_end"], spec["sampling"]["uniform_t_max"] = 2, 5000.0, 5000.0
    spec["sampling"]["log_samples"] = 20
    res = tasks.run_task(specs.parse_spec(spec).to_yaml(), 0, 2, keep_uniform=True)
    ref = tamsd(res.uniform_position, 1.0)
    got = tamsd_from_traces(res.tamsd_traces, 1.0, res.tamsd_lag_steps, res.tamsd_length_steps)
    assert lag_levels(ref.lag_steps).max() >= 5  # origins every 32 samples and coarser
    ok = np.isfinite(ref.mean)
    # the yardstick: the SE of a mean over the N R particles' values, not over the 2 replicas' means, whose
    # one-degree-of-freedom SE falls 10x below its typical size at some cell by chance (on the Xeon's bits: z = 1.13
    # at a cell off by 0.09 %); the two agree within 1.3x in the median. The test fails at a window of 32 (z = 1.34).
    traces = np.asarray(res.tamsd_traces, dtype=float)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # NaN cells: lag > length
        sem = np.nanstd(traces, axis=(0, 1), ddof=1) / np.sqrt(traces.shape[0] * traces.shape[1])
    z = np.abs(got.mean - ref.mean)[ok] / sem[ok]
    assert z.max() < 0.3, z.max()
