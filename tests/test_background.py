"""tests/background.py: a job gives the same result from the session's runner as run by the test itself
(arguments, files, environment, working directory), a failed call says so with the child's stderr, a job
past its timeout is killed with its children, a runner that ends early is an error, not a hang; and the
tests that wait for jobs run after the others."""

import os
import signal
import sys
import time
from pathlib import Path

import pytest

import background
from processes import alive

ECHO = background.argv(sys.executable, "-c", "import os, sys, pathlib; print(os.environ['GG_BACKGROUND_TEST'], "
                       "os.getcwd()); print('err', file=sys.stderr); "
                       "pathlib.Path(sys.argv[1]).write_text('made'); sys.exit(3)", "{dir}/made.txt",
                       env={"GG_BACKGROUND_TEST": "env"}, files={"given.txt": "given"})
SQUARE = background.call("math:pow", 3.0, 2.0)
FAILS = background.call("math:sqrt", "not a number")
#: a helper of this test module, called in the child: its folder on the child's sys.path (background.paths_of)
HELPER = background.call("test_background:doubled", 21, job_path=background.paths_of(__file__))
HELPER_UNREACHABLE = background.call("test_background:doubled", 21)


def doubled(x):
    """The helper HELPER calls, and what it imports: a module that only the tests' folder holds."""
    import processes  # noqa: F401

    return 2 * x


#: a child that starts a grandchild, reports its pid and outlives a 1 s timeout
STUCK = background.argv(sys.executable, "-c", "import subprocess, sys, time; "
                        "g = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']); "
                        "open(sys.argv[1], 'w').write(str(g.pid)); time.sleep(60)", "{dir}/grandchild.pid",
                        timeout=1.0)


@pytest.fixture
def runner(tmp_path):
    """The session's runner, given these jobs (the session's own jobs are put back afterwards)."""
    saved, saved_here = dict(background._started), dict(background._ran_here)
    saved_runner, saved_log = background._runner, background._log
    background._started.clear()
    background._ran_here.clear()
    background._runner = None
    yield lambda jobs: background.start(jobs, tmp_path / "runner")
    background.stop()
    background._started.update(saved)
    background._ran_here.update(saved_here)
    background._runner, background._log = saved_runner, saved_log


def test_a_job_from_the_runner_is_the_job_run_in_place(runner, tmp_path):
    runner({"echo": ECHO, "square": SQUARE})
    from_runner = background.result("echo")
    assert background.result("square").value == 9.0
    background.stop()
    in_place = background.result("echo", ECHO, tmp_path / "here")
    assert in_place.folder == tmp_path / "here" and from_runner.folder != in_place.folder
    for done in (from_runner, in_place):
        assert (done.returncode, done.stdout, done.stderr) == (3, f"env {os.getcwd()}\n", "err\n")
        assert (done.folder / "made.txt").read_text() == "made" and (done.folder / "given.txt").read_text() == "given"
    assert background.result("square", SQUARE, tmp_path / "sq").value == 9.0


def test_a_job_run_in_place_runs_once_for_the_tests_that_share_it(runner, tmp_path, tmp_path_factory):
    first = background.result("echo", ECHO, tmp_path / "first")
    again = background.result("echo", ECHO, tmp_path / "again")
    assert again.folder == first.folder == tmp_path / "first" and not (tmp_path / "again").exists()
    assert background.value("square", {"square": SQUARE}, tmp_path_factory) == 9.0


def test_a_call_reaches_its_test_modules_helpers_through_job_path(runner, tmp_path):
    runner({"helper": HELPER, "unreachable": HELPER_UNREACHABLE})
    assert background.result("helper").value == 42
    here = background.paths_of(__file__)
    if here[0] not in os.environ.get("PYTHONPATH", "").split(os.pathsep):  # else the child reaches it anyway
        with pytest.raises(RuntimeError, match="ModuleNotFoundError: No module named 'test_background'"):
            background.result("unreachable")
    assert here == (str(Path(__file__).resolve().parent),)
    sub = os.path.join(here[0], "engine", "test_x.py")
    assert background.paths_of(sub) == (os.path.dirname(sub), here[0])  # a subfolder's module: it, then tests/


#: a call whose arguments name its folder: "{dir}" inside a JSON-encoded argument, a list and a keyword
FOLDER_ECHO = background.call("test_background:echoed", "{dir}/a", ["{dir}"], key="{dir}",
                              job_path=background.paths_of(__file__))


def echoed(*args, **kwargs):
    return [list(args), kwargs]


def test_a_calls_folder_reaches_its_arguments_whatever_its_name_holds(runner, tmp_path):
    """The folder's name is put into a call's arguments after their JSON is decoded: a quote or a backslash in
    it (JSON's own escapes) reaches the function as it is."""
    folder = tmp_path / 'a "quoted" \\ name'
    done = background.result("folder-echo", FOLDER_ECHO, folder)
    assert done.value == [[f"{folder}/a", [str(folder)]], {"key": str(folder)}]


def test_the_suite_and_its_call_jobs_refuse_python_minus_o(tmp_path):
    """-O removes plain asserts: those of the helpers that the tests and their jobs run (backend checks, the hard
    cases' judge) would pass whatever they check. pytest refuses to start, and a call job's child refuses too."""
    import subprocess

    env = dict(os.environ, PYTHONOPTIMIZE="1")
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--co", __file__],
                       capture_output=True, text=True, env=env, timeout=120, cwd=Path(__file__).parent)
    assert p.returncode != 0 and "PYTHONOPTIMIZE" in p.stdout + p.stderr, p.stdout + p.stderr
    job = SQUARE.prepare(tmp_path / "o")
    c = subprocess.run(job, capture_output=True, text=True, env=env, timeout=60)
    assert c.returncode == 1 and "removes the asserts" in c.stderr and not (tmp_path / "o" / "value.json").exists()


def test_a_failed_call_raises_with_the_childs_stderr(runner):
    runner({"fails": FAILS})
    with pytest.raises(RuntimeError, match=r"(?s)'fails' failed \(exit 1\).*TypeError"):
        background.result("fails")


@pytest.mark.parametrize("where", ["runner", "in place"])
def test_a_job_past_its_timeout_is_killed_with_its_children(runner, tmp_path, where):
    if where == "runner":
        runner({"stuck": STUCK})
    t0 = time.monotonic()
    done = background.result("stuck", STUCK, tmp_path / "here")
    assert done.returncode == -9 and "timed out after 1.0 s" in done.stderr
    assert time.monotonic() - t0 < 30
    grandchild = int((done.folder / "grandchild.pid").read_text())
    deadline = time.monotonic() + 10
    while alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(grandchild)


def test_a_runner_that_ended_early_is_an_error(runner):
    runner({"slow": background.argv(sys.executable, "-c", "import time; time.sleep(60)")})
    os.kill(background._runner.pid, signal.SIGTERM)  # as stop() ends it: the job goes with it
    background._runner.wait()
    with pytest.raises(RuntimeError, match="runner ended .* before the job did"):
        background.result("slow")


def test_a_job_neither_started_nor_given_is_an_error():
    with pytest.raises(KeyError, match="not started"):
        background.result("never-registered")


def test_waiting_tests_run_last(request):
    """conftest's order: every test marked ``background`` after every test that is not (pytest's --ff and --nf
    reorder after it)."""
    if request.config.getoption("failedfirst", False) or request.config.getoption("newfirst", False):
        pytest.skip("--ff / --nf put their own order last")
    waits = [item.get_closest_marker("background") is not None for item in request.session.items]
    assert waits == sorted(waits)
