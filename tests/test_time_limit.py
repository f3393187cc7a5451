"""tests/time_limit.py: a test phase over its limit fails with where it was, and the session goes on."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import background
import time_limit

pytestmark = pytest.mark.slow  # a pytest session in a subprocess

HANGS = '''
import subprocess, sys, time
import pytest

@pytest.fixture
def slow_fixture():
    time.sleep(60)

def test_waits_on_a_child():
    subprocess.run([sys.executable, "-c", "import time; time.sleep(60)"])

def test_spins_in_python():
    while True:
        pass

def test_set_up_slowly(slow_fixture):
    pass

def test_quick():
    time.sleep(0.5)  # within the limit
'''


def run_hangs(folder: str) -> dict:
    """The job (a child process beside the other tests: tests/background.py): HANGS in a pytest session of its
    own with a 2 s limit a phase; its exit code, output and wall time."""
    (Path(folder) / "test_hangs.py").write_text(HANGS)
    env = {**os.environ, "GG_TAICHI_TEST_LIMIT": "2", "PYTHONPATH": str(Path(__file__).parent)}
    start = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "time_limit", "-p", "no:cacheprovider",
                        "test_hangs.py"], capture_output=True, text=True, env=env, cwd=folder, timeout=300)
    return dict(returncode=p.returncode, stdout=p.stdout, stderr=p.stderr, elapsed=time.monotonic() - start)


JOBS = {"time-limit-hangs": background.call("test_time_limit:run_hangs", "{dir}",
                                            job_path=background.paths_of(__file__))}


@pytest.mark.background("time-limit-hangs")
def test_a_phase_over_the_limit_fails_with_where_it_was_and_the_session_goes_on(tmp_path):
    p = background.result("time-limit-hangs", JOBS["time-limit-hangs"], tmp_path).value
    out = p["stdout"]
    assert p["returncode"] == 1, out + p["stderr"]
    assert "2 failed, 1 passed, 1 error" in out, out
    for name, phase, line in (("test_waits_on_a_child", "call", 'subprocess.run([sys.executable, "-c"'),
                              ("test_spins_in_python", "call", "while True"),
                              ("test_set_up_slowly", "setup", "time.sleep(60)")):
        assert f"Hung: test_hangs.py::{name} ({phase}): still running after 2 s" in out, (name, out)
        assert line in out, (name, out)
    assert p["elapsed"] < 45, p["elapsed"]  # no 60 s child or sleep waited for


def test_a_limit_inside_another_gives_the_outer_one_back_and_a_late_alarm_is_ignored():
    if time_limit.limit_s() <= 0:
        pytest.skip("GG_TAICHI_TEST_LIMIT=0: no limit for this test's phases")
    outer = time_limit._phase  # this test's own call phase (conftest.py)
    assert outer is not None and outer[0].endswith("(call)")
    with time_limit.limited("zero", 0):
        assert time_limit._phase is outer  # no limit set
    with pytest.raises(time_limit.Hung, match="inner: still running after 0.2 s"):
        with time_limit.limited("inner", 0.2):
            time.sleep(5)
    assert time_limit._phase is outer
    left = time_limit.signal.getitimer(time_limit.signal.ITIMER_REAL)[0]
    assert outer[1] - 10 < left <= outer[1], left  # the test's own limit runs on
    with time_limit.limited("longer", outer[1] + 60):
        assert time_limit._phase is outer  # the outer limit ends first: it holds
        assert time_limit.signal.getitimer(time_limit.signal.ITIMER_REAL)[0] <= left
    time_limit._phase = None
    try:
        assert time_limit._on_alarm(time_limit.signal.SIGALRM, None) is None  # between phases: ignored
    finally:
        time_limit._phase = outer


def test_a_limit_that_is_not_a_number_stops_the_session_in_one_line(tmp_path):
    (tmp_path / "test_any.py").write_text("def test_any():\n    pass\n")
    env = {**os.environ, "GG_TAICHI_TEST_LIMIT": "ten", "PYTHONPATH": str(Path(__file__).parent)}
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "time_limit", "-p", "no:cacheprovider",
                        "test_any.py"], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert p.returncode == 4, (p.returncode, p.stdout, p.stderr)  # pytest's usage error
    assert "GG_TAICHI_TEST_LIMIT='ten': not a number of seconds" in p.stderr and "Traceback" not in p.stderr, p.stderr
