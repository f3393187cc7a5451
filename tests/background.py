"""Child-process jobs of slow tests, run beside the in-process tests (issue 19: the suite's time).

On its own the suite keeps about one of a 2-core machine's cores busy (2026-12-21: 984 CPU-s in
900 s of tests), while a few tests each wait up to a minute on one single-threaded child: the
backend checks on lavapipe, the bench's cold compiles. Such a test declares its child as a job and
waits for the job's result; ``conftest.py`` starts the jobs of the selected tests when the session
starts, one after another in one runner process (this file as a script), and moves the tests that
wait for them to the end of the session, so that the jobs run while the other tests do.

A job is the same child the test would start itself (argv, environment, working directory); only
the moment it runs changes. A test run without the session's runner (a job not started) runs its
job itself. Usage in a test module::

    JOBS = {"name": background.call("package.module:function", arg, ...)}   # or background.argv(...)
    # a test's own helper: background.call("test_x:helper", arg, job_path=background.paths_of(__file__))

    @pytest.mark.background("name")
    def test_x(tmp_path):
        done = background.result("name", JOBS["name"], tmp_path)  # tmp_path: where to run it if not started
        done.value  # the function's return value (through JSON); done.returncode, .stdout, .stderr, .folder

"{dir}" in an argument is the job's own folder, which holds the job's ``files`` before it starts.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from fresh_interpreter import WITHOUT_TEARDOWN  # a call job's child ends so: Taichi 1.7.4's teardown may crash

#: the code of a ``call`` job's child: import the function, call it, its return value as JSON. "{dir}" in the
#: arguments is expanded here, after the JSON is decoded (the folder's name may hold a quote or a backslash), and
#: under ``-O`` (PYTHONOPTIMIZE) the child refuses: the helpers it runs check with plain asserts, which -O removes
_CALL = ("import importlib, json, pathlib, sys\n"
         "if sys.flags.optimize:\n"
         "    sys.exit('background job: python -O (PYTHONOPTIMIZE) removes the asserts of its checks; unset it')\n"
         "sys.path[:0] = json.loads(sys.argv[5])\n"
         "folder = str(pathlib.Path(sys.argv[4]).parent)\n"
         "def expand(x):\n"
         "    if isinstance(x, str):\n"
         "        return x.replace(_DIR, folder)\n"
         "    if isinstance(x, list):\n"
         "        return [expand(v) for v in x]\n"
         "    if isinstance(x, dict):\n"
         "        return {k: expand(v) for k, v in x.items()}\n"
         "    return x\n"
         "mod, fn = sys.argv[1].split(':')\n"
         "args, kwargs = expand(json.loads(sys.argv[2])), expand(json.loads(sys.argv[3]))\n"
         "value = getattr(importlib.import_module(mod), fn)(*args, **kwargs)\n"
         "pathlib.Path(sys.argv[4]).write_text(json.dumps(value))\n"
         ).replace("_DIR", "'{' + 'dir}'") + WITHOUT_TEARDOWN  # not {dir}: Job.prepare would replace it in this code


def _hide_dir(text: str) -> str:
    """JSON text whose "{dir}"s :meth:`Job.prepare` leaves alone (JSON's escape of "{"): the child expands them."""
    return text.replace("{dir}", "\\u007bdir}")


@dataclass(frozen=True)
class Job:
    """A child process: ``args`` ("{dir}" replaced by the job's folder), extra environment ``env``, the
    ``files`` (name, text) written into its folder first; a ``call`` job writes its return value there."""
    args: tuple[str, ...]
    env: tuple[tuple[str, str], ...] = ()
    timeout: float = 900.0
    returns_value: bool = False
    files: tuple[tuple[str, str], ...] = ()

    def prepare(self, folder: Path) -> list[str]:
        """The job's folder made, with its files; its command line."""
        folder.mkdir(parents=True, exist_ok=True)
        for name, text in self.files:
            (folder / name).write_text(text.replace("{dir}", str(folder)))
        return [a.replace("{dir}", str(folder)) for a in self.args]


def argv(*args: str, env: dict | None = None, files: dict | None = None, timeout: float = 900.0) -> Job:
    """A job that runs ``args``."""
    return Job(tuple(str(a) for a in args), tuple(sorted((env or {}).items())), timeout,
               files=tuple((files or {}).items()))


def call(target: str, *args, job_timeout: float = 900.0, job_path: tuple[str, ...] = (), **kwargs) -> Job:
    """A job that calls ``target`` ("module:function") with JSON-able ``args`` in a fresh Python process; its
    result's ``value`` is the function's return value, through JSON (a failed call raises). ``job_path``: folders
    put first on the child's ``sys.path``, as pytest puts a test module's (``paths_of(__file__)``), so that a
    test's own helpers can run as the job."""
    return Job((sys.executable, "-c", _CALL, target, _hide_dir(json.dumps(args)), _hide_dir(json.dumps(kwargs)),
                "{dir}/value.json", json.dumps([str(p) for p in job_path])), (), job_timeout, returns_value=True)


def paths_of(test_file: str) -> tuple[str, ...]:
    """The ``job_path`` that imports what the test module ``test_file`` imports: its folder, then tests/."""
    here, tests = Path(test_file).resolve().parent, Path(__file__).resolve().parent
    return (str(here),) if here == tests else (str(here), str(tests))


@dataclass
class Done:
    """A finished job: its exit code and output, its folder, and a ``call`` job's return value."""
    returncode: int
    stdout: str
    stderr: str
    folder: Path
    value: object = None


# -- the session's side (conftest.py) ------------------------------------------------------------------

_started: dict[str, tuple[Job, Path]] = {}  # name -> (job, folder) of the jobs the runner was given
_ran_here: dict[str, tuple[Job, Path]] = {}  # name -> (job, folder) of the jobs result() ran itself
_runner: subprocess.Popen | None = None
_log: Path | None = None  # the runner's own stderr


def start(jobs: dict[str, Job], root: Path) -> None:
    """Start ``jobs`` (in this order) in one runner process, a folder each under ``root``."""
    global _runner, _log
    plan = []
    for name, job in jobs.items():
        folder = root / name
        _started[name] = (job, folder)
        plan.append(dict(name=name, args=job.prepare(folder), env=dict(job.env), timeout=job.timeout,
                         folder=str(folder)))
    if plan:
        (root / "plan.json").write_text(json.dumps(plan))
        _log = root / "runner.log"
        with open(_log, "w") as log:  # its own session: a Ctrl-C of pytest reaches it through stop() only
            _runner = subprocess.Popen([sys.executable, __file__, str(root / "plan.json"), str(os.getpid())],
                                       start_new_session=True, stdin=subprocess.DEVNULL, stdout=log, stderr=log)


def stop() -> None:
    """End the runner: it kills the job it runs, with that job's children, and exits (a session that ends early;
    should pytest itself die, the runner gets the same signal from the kernel)."""
    global _runner
    if _runner is not None and _runner.poll() is None:
        _runner.terminate()
        try:
            _runner.wait(10)
        except subprocess.TimeoutExpired:
            _runner.kill()
            _runner.wait()
    _runner = None
    _started.clear()
    _ran_here.clear()


def result(name: str, job: Job | None = None, folder: Path | None = None) -> Done:
    """Job ``name``, done: waited for if the runner has it, else run here (``job`` in ``folder``) the first time
    and read again after (the tests that share a job run it once). The runner bounds each job by its timeout, so
    the wait ends."""
    if name in _ran_here:
        job, folder = _ran_here[name]
    elif name in _started:
        job, folder = _started[name]
        done = folder / "returncode"
        while not done.exists():
            if (_runner is None or _runner.poll() is not None) and not done.exists():
                log = _log.read_text()[-2000:] if _log is not None and _log.exists() else ""
                code = None if _runner is None else _runner.returncode
                raise RuntimeError(f"background job {name!r}: its runner ended (exit {code}) before the job did"
                                   + (f":\n{log}" if log else ""))
            time.sleep(0.05)
    else:
        if job is None or folder is None:
            raise KeyError(f"background job {name!r} was not started and no job was given to run here")
        _run_one(job.prepare(folder), dict(job.env), job.timeout, folder)
        _ran_here[name] = (job, folder)
    return _read(name, job, folder)


def value(name: str, jobs: dict, tmp_path_factory) -> object:
    """The value of ``call`` job ``name`` of a test module's ``jobs``: from the runner, or run here once (in the
    session's temporary folder)."""
    return result(name, jobs[name], tmp_path_factory.getbasetemp() / "jobs-run-here" / name).value


def _read(name: str, job: Job, folder: Path) -> Done:
    """The files a finished job left in its folder, as a Done (a ``call`` job's value decoded)."""
    code = int((folder / "returncode").read_text())
    done = Done(code, (folder / "stdout").read_text(), (folder / "stderr").read_text(), folder)
    if job.returns_value:
        if code != 0:
            raise RuntimeError(f"background job {name!r} failed (exit {code}):\n{done.stderr[-3000:]}")
        done.value = json.loads((folder / "value.json").read_text())
    return done


# -- the runner's side ---------------------------------------------------------------------------------

_current: dict = {}  # the running job's process group, for the runner's SIGTERM handler


def _run_one(args: list[str], env: dict, timeout: float, folder: Path) -> None:
    """Run one job in a process group of its own (a timeout or the runner's end kills its children too); its
    stdout, stderr and, last (its presence says the job is done), its return code: -9 timed out, 127 not
    started."""
    try:
        p = subprocess.Popen(args, env={**os.environ, **env}, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, encoding="utf-8", errors="replace", process_group=0)
    except OSError as exc:
        code, out, err = 127, "", f"background: could not start {args[0]}: {exc}"
    else:
        _current["pgid"] = p.pid
        try:
            out, err = p.communicate(timeout=timeout)
            code = p.returncode
        except subprocess.TimeoutExpired:
            _kill_group(p.pid)
            out, err = p.communicate()
            code, err = -9, err + f"\n(background: timed out after {timeout} s)"
        _current.pop("pgid", None)
    (folder / "stdout").write_text(out)
    (folder / "stderr").write_text(err)
    (folder / "returncode.tmp").write_text(str(code))
    os.replace(folder / "returncode.tmp", folder / "returncode")


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _on_term(signum, frame):
    """The session ended (stop()) or died: the running job and its children go too, then the runner."""
    if "pgid" in _current:
        _kill_group(_current["pgid"])
    os._exit(1)


def _term_with_parent(parent: int) -> None:
    """SIGTERM to this process when the pytest process dies (Linux's PR_SET_PDEATHSIG; elsewhere stop() only)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # it died before the call above
        os._exit(1)


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, _on_term)
    _term_with_parent(int(sys.argv[2]))
    for j in json.loads(Path(sys.argv[1]).read_text()):
        _run_one(j["args"], j["env"], j["timeout"], Path(j["folder"]))
