"""Run datasets read through netCDF4 (report.netcdf): every variable, dimension, dtype and attribute as xarray
reads it, and every file that xarray would decode differently left to xarray."""

import numpy as np
import pytest
import xarray as xr

from gg_taichi import specs
from gg_taichi.harness.dataset import DatasetWriter
from gg_taichi.report import io as report_io
from gg_taichi.report import netcdf
from report_synthetic import elastic_dataset, haff_dataset, sbm_dataset, visco_dataset

SPEC = """
name: reader
system: {n_particles: 8, box_length: 10.0}
restitution: {law: constant, value: 0.9}
sampling: {t_end: 10.0, log_samples: 6, uniform_dt: 1.0, uniform_t_max: 4.0}
output: {trajectories: uniform, invariants: true}
replicas: 3
seed: 7
backend: {arch: cpu}
"""


def _harness_dataset(path):
    """A dataset in the harness's own schema (DatasetWriter: a string coordinate, NaN fill values, integers
    without one, an uniform-grid trajectory), filled with numbers that exercise NaN, -0.0 and int64."""
    spec = specs.parse_spec(SPEC)
    rng = np.random.default_rng(3)
    time = np.concatenate(([0.0], np.geomspace(0.1, 10.0, 6)))
    t_uniform = np.arange(5.0)
    w = DatasetWriter(path, spec=spec, spec_yaml=SPEC, spec_hash="h", time=time, t_uniform=t_uniform,
                      n_particles=8, trajectories="uniform")
    nc = w.nc
    R, n = 3, len(time)
    for name in ("temperature", "msd", "min_gap", "momentum", "compressibility"):
        x = rng.standard_normal((R, n))
        x[1, -2:] = np.nan  # an early stop
        x[0, 0] = -0.0
        nc.variables[name][:] = x
    nc.variables["n_collisions"][:] = rng.integers(0, 2 ** 40, (R, n))
    nc.variables["n_events"][:] = rng.integers(0, 2 ** 40, (R, n))
    nc.variables["position"][:] = rng.standard_normal((R, n, 8, 3))
    nc.variables["velocity"][:] = rng.standard_normal((R, n, 8, 3))
    nc.variables["uniform_position"][:] = rng.standard_normal((R, 5, 8, 3))

    class Tamsd:
        lengths, lags, error_method = np.array([2.0, 4.0]), np.array([1.0, 2.0, 3.0]), "replicas"
        mean = sem = eb = np.array([[1.0, np.nan, 2.0], [0.5, 0.25, np.nan]])
        per_replica = np.stack([mean] * R)

    w.write_tamsd(Tamsd)
    w.set_attrs(complete=True, wall_time_s=1.5, collisions=12, arch="cpu", precision="f64")
    return w.commit()


def _assert_reads_as_xarray(path):
    fast = netcdf.open_run(path)
    assert fast is not None, "a run dataset went to xarray"
    with xr.open_dataset(path) as ref:
        assert set(fast.variables) == set(ref.variables)
        assert set(fast.data_vars) == set(ref.data_vars) and set(fast.coords) == set(ref.coords)
        assert fast.attrs.keys() == ref.attrs.keys()
        for k, v in ref.attrs.items():
            assert type(fast.attrs[k]) is type(v) and np.array_equal(fast.attrs[k], v), k
        for name in ref.variables:
            a, b = ref[name], fast[name]
            assert (b.dims, b.shape, b.dtype) == (a.dims, a.shape, a.dtype), name
            assert getattr(fast, name) is b and name in fast
            assert b.attrs == a.attrs, name
            if a.dtype.kind == "f":  # NaN where xarray masks, and the sign of zeros
                assert np.array_equal(b.values, a.values, equal_nan=True), name
                assert np.array_equal(np.signbit(b.values), np.signbit(a.values)), name
            else:
                assert np.array_equal(b.values, a.values), name
    return fast


def test_a_dataset_of_the_harness_reads_as_xarray_reads_it(tmp_path):
    fast = _assert_reads_as_xarray(_harness_dataset(tmp_path / "run.nc"))
    assert fast._nc is None  # everything read: the file is closed before any figure worker forks


def test_datasets_written_by_xarray_read_as_xarray_reads_them(tmp_path):
    for i, ds in enumerate((haff_dataset()[0], visco_dataset(), sbm_dataset(), elastic_dataset(complete=False))):
        ds.to_netcdf(tmp_path / f"{i}.nc")
        _assert_reads_as_xarray(tmp_path / f"{i}.nc")


def test_a_variable_too_large_to_read_at_once_is_read_when_asked_for(tmp_path, monkeypatch):
    path = _harness_dataset(tmp_path / "run.nc")
    monkeypatch.setattr(netcdf, "EAGER_MAX_BYTES", 1000)  # uniform_position (2880 B) and more stay on disk
    fast = netcdf.open_run(path)
    assert fast.uniform_position._values is None and fast._nc.isopen()
    with xr.open_dataset(path) as ref:
        assert np.array_equal(fast.uniform_position.values, ref.uniform_position.values)
    fast.close()


def _variant(path, out, edit):
    import shutil

    import netCDF4

    shutil.copy(path, out)
    with netCDF4.Dataset(out, "a") as nc:
        edit(nc)
    return out


@pytest.mark.parametrize("edit", [
    lambda nc: nc.variables["msd"].setncattr("scale_factor", 2.0),  # packed: xarray unpacks
    lambda nc: nc.createVariable("filled", "f8", ("time",), fill_value=-999.0),  # masked to NaN by xarray
    lambda nc: nc.createVariable("counted", "i8", ("time",), fill_value=-1),  # int with a fill: xarray's floats
    lambda nc: nc.variables["time"].setncattr("units", "seconds since 2000-01-01"),  # datetimes
    lambda nc: nc.setncattr("study", "sbm-speed-error"),  # a study: selections by coordinate
    lambda nc: nc.delncattr("spec"),  # not a run
], ids=["scale_factor", "float-fill", "int-fill", "time-units", "study", "no-spec"])
def test_a_file_that_xarray_decodes_is_left_to_xarray(tmp_path, edit):
    path = _variant(_harness_dataset(tmp_path / "run.nc"), tmp_path / "variant.nc", edit)
    assert netcdf.open_run(path) is None


def test_load_reads_a_run_through_netcdf4_and_anything_else_through_xarray(tmp_path):
    path = _harness_dataset(tmp_path / "run.nc")
    assert isinstance(report_io.load(path), netcdf.RunDataset)
    packed = _variant(path, tmp_path / "packed.nc", lambda nc: nc.variables["msd"].setncattr("scale_factor", 2.0))
    ds = report_io.load(packed)
    assert isinstance(ds, xr.Dataset)
    with xr.open_dataset(path) as ref:
        assert np.allclose(ds.msd.values, 2 * ref.msd.values, equal_nan=True)
    assert netcdf.open_run(tmp_path / "missing.nc") is None
    (tmp_path / "text.nc").write_text("not netCDF")
    with pytest.raises(report_io.ReportError, match="not a netCDF dataset"):
        report_io.load(tmp_path / "text.nc")
