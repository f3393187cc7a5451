import os

import pytest

import background


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    """One explicit Taichi init for the whole test session (CPU, f64)."""
    from gg_taichi import backend

    threads = int(os.environ.get("GG_TAICHI_THREADS", "0")) or None
    return backend.init("cpu", "f64", threads=threads)


def pytest_collection_modifyitems(config, items):
    """Tests that wait for a background job (``tests/background.py``) last, so that their jobs run while the
    other tests do; otherwise pytest's order."""
    items.sort(key=lambda item: item.get_closest_marker("background") is not None)


@pytest.fixture(scope="session", autouse=True)
def background_jobs(request, tmp_path_factory):
    """The jobs of the selected tests, started in the tests' order when the session starts."""
    jobs = {}
    for item in request.session.items:
        for mark in item.iter_markers("background"):
            for name in mark.args:
                jobs.setdefault(name, item.module.JOBS[name])
    background.start(jobs, tmp_path_factory.mktemp("background"))
    yield
    background.stop()
