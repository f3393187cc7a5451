"""A run dataset read straight through netCDF4: the part of ``xarray.Dataset`` the report reads, in a tenth of
the time.

``xarray.open_dataset`` costs a report ~0.8 s before the first number: xarray and pandas import (~0.45 s),
and decoding the ``spatial`` coordinate (a string variable) imports Dask (~0.3 s, installed for the harness's
cluster). A dataset that ``gg-taichi run`` writes (:mod:`gg_taichi.harness.dataset`) needs none of xarray's
decoding: floats whose fill value is NaN, integers without one, strings, units without a calendar. For those
files :func:`open_run` gives the same numbers (NaN where xarray masks the fill value; dtypes, dimensions and
attributes as xarray's) through :class:`RunDataset`; anything else (a study's dataset, a packed or
time-encoded variable, a non-NaN fill value) returns None and the caller opens it with xarray. Checks and
figures read ``ds.attrs``, ``name in ds``, ``ds.name.values`` / ``ds[name].values``, ``.shape``, ``.dims``
and ``ds.variables``; an ``xarray.Dataset`` (the tests build them) serves them the same way.
"""

import math

import numpy as np

#: variables up to this size are read when the file opens (the report then never touches the file again, so
#: forked figure workers need not share its HDF5 handle); larger ones (a 1 GB uniform-grid trajectory that no
#: check or figure reads) are read only if asked for
EAGER_MAX_BYTES = 256 << 20

#: variable attributes that make xarray transform the stored values (CF decoding): such a file is xarray's
_DECODED_ATTRS = {"scale_factor", "add_offset", "missing_value", "calendar", "_Unsigned", "_Encoding", "dtype"}

#: attributes xarray moves from a variable's attrs into its encoding
_ENCODING_ATTRS = {"_FillValue"}


class Variable:
    """One variable: ``values`` (a NumPy array, read on first use if large), ``dims``, ``attrs``, ``shape``,
    ``dtype``, ``nbytes``; ``load()`` reads it now."""

    __slots__ = ("dims", "attrs", "shape", "dtype", "_nc_var", "_values")

    def __init__(self, nc_var, dims, attrs):
        self._nc_var, self.dims, self.attrs = nc_var, tuple(dims), attrs
        self.shape = tuple(nc_var.shape)
        self._values = None
        if nc_var.dtype is str:  # xarray's decoding of a string coordinate: fixed-width unicode (e.g. "<U1")
            self._values = np.asarray(nc_var[...]).astype(str)
        self.dtype = self._values.dtype if self._values is not None else np.dtype(nc_var.dtype)

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def nbytes(self) -> int:
        return self.size * self.dtype.itemsize

    @property
    def values(self) -> np.ndarray:
        if self._values is None:
            self._values = np.asarray(self._nc_var[...])
        return self._values

    def load(self) -> "Variable":
        self.values  # noqa: B018 - read now
        return self

    def __array__(self, dtype=None, copy=None):
        return self.values if dtype is None else self.values.astype(dtype)

    def __len__(self) -> int:
        return self.shape[0]


class RunDataset:
    """A ``gg-taichi run`` dataset, read: ``attrs``, ``variables`` (name -> :class:`Variable`), ``data_vars``
    (the names that are not coordinates), ``name in ds``, ``ds[name]`` and ``ds.name``."""

    def __init__(self, nc, variables, attrs, coord_names):
        self._nc, self.variables, self.attrs = nc, variables, attrs
        self.coords = {k: v for k, v in variables.items() if k in coord_names}
        self.data_vars = {k: v for k, v in variables.items() if k not in coord_names}

    def __contains__(self, name) -> bool:
        return name in self.variables

    def __getitem__(self, name) -> Variable:
        return self.variables[name]

    def __getattr__(self, name):
        try:
            return self.__dict__["variables"][name]
        except KeyError:
            raise AttributeError(f"dataset has no variable {name!r}") from None

    def __iter__(self):
        return iter(self.data_vars)

    def close(self) -> None:
        if self._nc is not None and self._nc.isopen():
            self._nc.close()


def _attr(value):
    """A netCDF attribute as xarray gives it (a one-element array is its scalar)."""
    if isinstance(value, np.ndarray) and value.size == 1:
        return value.reshape(()).item() if value.dtype.kind in "US" else value.reshape(())[()]
    return value


def _readable(nc_var) -> bool:
    """Whether xarray would give this variable's stored values unchanged (NaN fill only) (False: xarray reads the file)."""
    if nc_var.dtype is str:  # a coordinate such as spatial (x, y, z): decoded to fixed-width unicode
        return "_FillValue" not in nc_var.ncattrs() and nc_var.dimensions == (nc_var.name,)
    kind = np.dtype(nc_var.dtype).kind
    attrs = set(nc_var.ncattrs())
    if kind not in "fiu" or attrs & _DECODED_ATTRS:
        return False
    if " since " in str(getattr(nc_var, "units", "")):  # xarray decodes times and durations
        return False
    if "_FillValue" in attrs:  # xarray masks the fill value: the same as the stored values only if it is NaN
        return kind == "f" and bool(np.isnan(nc_var.getncattr("_FillValue")))
    return True


def open_run(path) -> RunDataset | None:
    """``path`` as a :class:`RunDataset` if it is a run dataset that netCDF4 can read as xarray would; None for
    anything else (the caller opens it with xarray, which also gives the error of a file that is no netCDF)."""
    import netCDF4

    try:
        nc = netCDF4.Dataset(path, "r")
    except Exception:  # noqa: BLE001 - xarray tells the user what the file is not
        return None
    try:
        attrs = {k: _attr(nc.getncattr(k)) for k in nc.ncattrs()}
        if "spec" not in attrs or attrs.get("study") or nc.groups or not all(map(_readable, nc.variables.values())):
            nc.close()
            return None
        nc.set_auto_maskandscale(False)  # the stored values: no masked arrays (the fill value is NaN already)
        coord_names = set(nc.dimensions) | {n for v in nc.variables.values()
                                            for n in str(getattr(v, "coordinates", "")).split()}
        variables = {}
        for name, v in nc.variables.items():
            var = Variable(v, v.dimensions, {k: _attr(v.getncattr(k)) for k in v.ncattrs()
                                             if k not in _ENCODING_ATTRS})
            if var.nbytes <= EAGER_MAX_BYTES:
                var.load()
            variables[name] = var
        if all(v._values is not None for v in variables.values()):
            nc.close()  # everything is in memory
            nc = None
        return RunDataset(nc, variables, attrs, coord_names & set(variables))
    except BaseException:
        if nc.isopen():
            nc.close()
        raise
