"""The harness: a validated spec -> tasks of replicas run by the engine -> a netCDF dataset.

Modules, in the order of the flow: :mod:`.tasks` (a task = a block of replicas: build and
start the engine or the SBM, sample the log and uniform grids), :mod:`.run` (sweep points ->
tasks, in process or on Dask -> dataset files; caching by spec hash), :mod:`.dataset` (the
dataset's schema, provenance and streamed writes), :mod:`.progress` (the progress line).
"""

from .run import RunStopped, check_writable, combine, default_output, run_one, run_spec

__all__ = ["RunStopped", "check_writable", "combine", "default_output", "run_one", "run_spec"]
