import os

import pytest

import background

#: the suite's own Taichi offline cache, beside the user's: a run of the suite compiles ~1700 kernels (54 MB) for
#: each version of the code, and two versions fill the user's cache (Taichi's default, 100 MiB), which then drops
#: its least recently used kernels, the user's own scenes among them (their next run compiles cold). Set before
#: any Taichi program starts, so the tests' subprocesses and background jobs inherit it; a caller's own
#: TI_OFFLINE_CACHE_FILE_PATH wins.
SUITE_CACHE = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
                           "gg_taichi", "test-ticache")
os.environ.setdefault("TI_OFFLINE_CACHE_FILE_PATH", SUITE_CACHE)
# every test phase under a time limit: a hang fails its test, not the whole CI run (tests/time_limit.py)
from time_limit import (pytest_configure, pytest_runtest_call, pytest_runtest_setup,  # noqa: F401
                        pytest_runtest_teardown)


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    """One explicit Taichi init for the whole test session (CPU, f64)."""
    from gg_taichi import backend

    threads = int(os.environ.get("GG_TAICHI_THREADS", "0")) or None
    return backend.init("cpu", "f64", threads=threads)


def _jobs_of(item) -> dict:
    """name -> Job of the ``background`` marks of ``item``, from its module's JOBS."""
    table = getattr(item.module, "JOBS", {})
    jobs = {}
    for mark in item.iter_markers("background"):
        for name in mark.args:
            if name not in table:
                raise pytest.UsageError(f"{item.nodeid}: background job {name!r} is not in "
                                        f"{item.module.__name__}.JOBS")
            jobs[name] = table[name]
    return jobs


def pytest_collection_modifyitems(config, items):
    """Every ``background`` mark names a job of its module (one name, one job); the tests that wait for a job
    (``tests/background.py``) run last, so that their jobs run while the other tests do; otherwise pytest's
    order."""
    seen = {}
    for item in items:
        for name, job in _jobs_of(item).items():
            if seen.setdefault(name, job) != job:
                raise pytest.UsageError(f"{item.nodeid}: background job {name!r} is defined twice, differently")
    items.sort(key=lambda item: item.get_closest_marker("background") is not None)


@pytest.fixture(scope="session", autouse=True)
def background_jobs(request, tmp_path_factory):
    """The jobs of the selected tests, started in the tests' order when the session starts (not under
    pytest-xdist, whose every worker sees every test: there each test runs its job in place)."""
    jobs = {}
    if "PYTEST_XDIST_WORKER" not in os.environ:
        for item in request.session.items:
            for name, job in _jobs_of(item).items():
                jobs.setdefault(name, job)
    background.start(jobs, tmp_path_factory.mktemp("background"))
    yield
    background.stop()
