"""tests/background.py: a job gives the same result from the session's runner as run by the test itself, a
failed call says so with the child's stderr, a runner that ends early is an error, not a hang; and the
tests that wait for jobs run after the others."""

import sys

import pytest

import background

ECHO = background.argv(sys.executable, "-c", "import sys, pathlib; print('out'); print('err', file=sys.stderr); "
                       "pathlib.Path(sys.argv[1]).write_text('made'); sys.exit(3)", "{dir}/made.txt",
                       files={"given.txt": "given"})
SQUARE = background.call("math:pow", 3.0, 2.0)
FAILS = background.call("math:sqrt", "not a number")


@pytest.fixture
def runner(tmp_path):
    """The session's runner, given these jobs (the session's own jobs are put back afterwards)."""
    saved, saved_runner = dict(background._started), background._runner
    background._started.clear()
    background._runner = None
    yield lambda jobs: background.start(jobs, tmp_path / "runner")
    background.stop()
    background._started.update(saved)
    background._runner = saved_runner


def test_a_job_from_the_runner_is_the_job_run_in_place(runner, tmp_path):
    runner({"echo": ECHO, "square": SQUARE})
    from_runner = background.result("echo")
    assert background.result("square").value == 9.0
    background.stop()
    in_place = background.result("echo", ECHO, tmp_path / "here")
    for done in (from_runner, in_place):
        assert (done.returncode, done.stdout, done.stderr) == (3, "out\n", "err\n")
        assert (done.folder / "made.txt").read_text() == "made" and (done.folder / "given.txt").read_text() == "given"
    assert from_runner.folder != in_place.folder == tmp_path / "here"
    assert background.result("square", SQUARE, tmp_path / "sq").value == 9.0


def test_a_failed_call_raises_with_the_childs_stderr(runner, tmp_path):
    runner({"fails": FAILS})
    with pytest.raises(RuntimeError, match=r"(?s)'fails' failed \(exit 1\).*TypeError"):
        background.result("fails")


def test_a_runner_that_ended_early_is_an_error(runner):
    runner({"slow": background.argv(sys.executable, "-c", "import time; time.sleep(60)")})
    background._runner.kill()
    background._runner.wait()
    with pytest.raises(RuntimeError, match="runner ended before the job did"):
        background.result("slow")


def test_a_job_neither_started_nor_given_is_an_error():
    with pytest.raises(KeyError, match="not started"):
        background.result("never-registered")


def test_waiting_tests_run_last(request):
    """conftest's order: every test marked ``background`` after every test that is not."""
    waits = [item.get_closest_marker("background") is not None for item in request.session.items]
    assert waits == sorted(waits)
