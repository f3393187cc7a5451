"""`gg-taichi` from the outside: exit codes, one-line errors, no tracebacks, interruption."""

import shlex
import signal
import subprocess
import sys
import time

import pytest

import background
from cli_spec import GOOD

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out


_CLI = (sys.executable, "-m", "gg_taichi.cli")


def cli(*args, cwd=None, timeout=300):
    return subprocess.run([*_CLI, *args], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout, stdin=subprocess.DEVNULL)


def one_line_error(proc, code=2):
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    lines = [l for l in proc.stderr.splitlines() if l.strip() and not l.startswith("[Taichi]")]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def write(tmp_path, text, name="spec.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_help_has_examples():
    out = cli("--help")
    assert out.returncode == 0 and "gg-taichi run" in out.stdout
    for sub in ("run", "check"):
        o = cli(sub, "--help")
        assert o.returncode == 0 and "Example" in o.stdout


def test_version():
    from gg_taichi import __version__

    out = cli("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"gg-taichi {__version__}", out


def test_readme_python_example_runs_as_written():
    """experiments/README.md's first Python block, run from the repository root."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    code = re.search(r"```python\n(.*?)```", (root / "experiments" / "README.md").read_text(), re.S).group(1)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("fig2-constant-eps "), out.stderr


def test_the_report_leaves_without_teardown_only_where_nothing_needs_the_exit(monkeypatch):
    """cli._may_leave: no Taichi runtime (its exit writes the offline cache) unless the command stops it, no
    Dask client, no profiler, tracer or coverage (they write their results at exit), no child process still
    running (an orphan would hold the command's output open)."""
    import cProfile

    from gg_taichi import cli

    monkeypatch.delitem(sys.modules, "taichi", raising=False)
    monkeypatch.delitem(sys.modules, "coverage", raising=False)
    monkeypatch.delitem(sys.modules, "distributed", raising=False)  # the Dask tests may have loaded it
    previous_trace = sys.gettrace()  # a debugger or coverage of this very test run: set aside for the test
    sys.settrace(None)
    try:
        assert cli._may_leave()
        profiler = cProfile.Profile()
        profiler.enable()
        try:
            under_profiler = cli._may_leave()
        finally:
            profiler.disable()
        assert not under_profiler
        sys.settrace(lambda *a: None)
        under_tracer = cli._may_leave()
        sys.settrace(None)
        assert not under_tracer
        monkeypatch.setitem(sys.modules, "coverage", sys)
        assert not cli._may_leave()
        monkeypatch.delitem(sys.modules, "coverage")
        monkeypatch.setitem(sys.modules, "taichi", sys)
        assert not cli._may_leave()
        assert cli._may_leave(taichi=True)  # the run command stops Taichi itself before it leaves
        import multiprocessing

        monkeypatch.setattr(multiprocessing, "active_children", lambda: ["a figure worker"])
        assert not cli._may_leave(taichi=True)  # os._exit would orphan a child still running
        monkeypatch.setattr(multiprocessing, "active_children", lambda: [])
        assert cli._may_leave(taichi=True)
        monkeypatch.setitem(sys.modules, "distributed", sys)
        assert not cli._may_leave(taichi=True)  # a Dask client's exit is its own
    finally:
        sys.settrace(previous_trace)


def _run_probe(argv: str, cache: str | None) -> background.Job:
    """gg-taichi run in a fresh interpreter, with an exit handler and an object that says when the module teardown
    frees it; ``cache``: its own offline cache."""
    code = ("import atexit, os, sys; "
            + (f"os.environ['TI_OFFLINE_CACHE_FILE_PATH'] = {cache!r}; " if cache else "")
            + "from gg_taichi import cli; "
            "atexit.register(lambda: print('exit handlers', flush=True)); "
            "Freed = type('Freed', (), {'__del__': lambda self: print('teardown', flush=True)}); freed = Freed(); "
            "sys.argv = ['gg-taichi', 'run', '{dir}/spec.yaml', '-o', '{dir}/run.nc', '--no-progress']; "
            f"rc = cli.main({argv}); print('returned', rc, flush=True)")
    return background.argv(sys.executable, "-c", code, files={"spec.yaml": GOOD}, timeout=300)


#: the run command as the process itself (a cold compile into its own cache), and main() called from code
LEAVE_JOBS = {"run-leaves": _run_probe("None", "{dir}/cache"), "run-returns": _run_probe("sys.argv[1:]", None)}


@pytest.mark.background(*LEAVE_JOBS)
def test_the_run_command_leaves_without_teardown_once_its_dataset_is_written_and_its_kernels_cached(tmp_path):
    """The command's own process (argv None) stops Taichi, whose program writes the kernels it compiled into the
    offline cache, runs the exit handlers and ends by os._exit: no module teardown. main() called with its own
    argv returns its code, and the interpreter's exit goes on as usual."""
    import netCDF4

    for name, expected in (("run-leaves", ["exit handlers"]),
                           ("run-returns", ["returned 0", "exit handlers", "teardown"])):
        done = background.result(name, JOBS[name], tmp_path / name)
        assert done.returncode == 0, done.stderr
        assert [line for line in done.stdout.splitlines() if not line.startswith("[Taichi]")] == expected, done.stdout
        with netCDF4.Dataset(done.folder / "run.nc") as ds:
            assert ds.variables["temperature"][:].size > 0
        if name == "run-leaves":  # the kernels of the run that left are in its cache: at least the start's
            cache = done.folder / "cache"  # placement, velocities and rebuild, and the sampled event loop
            assert len(list(cache.glob("*.tic"))) >= 4 and (cache / "ticache.tcb").exists(), list(cache.iterdir())


def test_the_study_command_leaves_without_teardown_once_its_dataset_is_written(monkeypatch):
    """As run: the study command as the process itself ends by cli._leave (Taichi stopped first: its teardown may
    crash, docs in README), and main() called with an argv returns the study's code."""
    import gg_taichi.cli as cli_module

    left = []
    monkeypatch.setattr(cli_module, "_study", lambda args: 0)
    monkeypatch.setattr(cli_module, "_may_leave", lambda taichi=False: True)
    monkeypatch.setattr(cli_module, "_leave", lambda code, taichi=False: left.append((code, taichi)))
    monkeypatch.setattr(sys, "argv", ["gg-taichi", "study", "s.yaml", "-o", "s.nc"])
    assert cli_module.main(None) == 0 and left == [(0, True)]
    assert cli_module.main(["study", "s.yaml", "-o", "s.nc"]) == 0 and left == [(0, True)]


def test_check_ok(tmp_path):
    out = cli("check", str(write(tmp_path, GOOD)))
    assert out.returncode == 0 and out.stdout.startswith("ok: tiny")


@pytest.mark.parametrize("text,needle", [
    (GOOD.replace("value: 0.9", "value: 1.3"), "restitution.value"),
    (GOOD.replace("n_particles", "n_particle"), "did you mean 'n_particles'"),
    (GOOD.replace("radius", "radius").replace("box_length: 14.5", "box_length: 14.5, radius: -1"),
     "system.radius"),
    (GOOD.replace("{law: constant, value: 0.9}", "{law: constant, value: 0.9"), "line"),
])
def test_bad_spec_is_one_line_exit_2(tmp_path, text, needle):
    for cmd in ("check", "run"):
        line = one_line_error(cli(cmd, str(write(tmp_path, text))))
        assert needle in line, line
    assert not (tmp_path / "data").exists()


def test_missing_file(tmp_path):
    assert "no such file" in one_line_error(cli("run", str(tmp_path / "nope.yaml")))


def test_unknown_arch(tmp_path):
    line = one_line_error(cli("run", str(write(tmp_path, GOOD)), "--arch", "tpu", "-o", str(tmp_path / "x.nc")))
    assert "unknown arch" in line
    assert not (tmp_path / "x.nc").exists()


def test_unwritable_output(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    line = one_line_error(cli("run", str(write(tmp_path, GOOD)), "-o", str(blocker / "out.nc")))
    assert "out.nc" in line


def test_run_writes_the_dataset_then_caches(tmp_path):
    spec = write(tmp_path, GOOD)
    first = cli("run", str(spec), "-o", str(tmp_path / "t.nc"), "--no-progress")
    assert first.returncode == 0, first.stderr
    assert (tmp_path / "t.nc").exists()
    again = cli("run", str(spec), "-o", str(tmp_path / "t.nc"))
    assert again.returncode == 0 and "up to date" in again.stderr


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_leaves_no_broken_file(tmp_path, sig):
    long = GOOD.replace("n_particles: 50, box_length: 14.5", "n_particles: 1000, box_length: 40.0") \
               .replace("value: 0.9", "value: 1.0") \
               .replace("{t_end: 5.0, log_samples: 5}", "{t_end: 2000.0, log_samples: 5, uniform_dt: 0.01}")
    spec = write(tmp_path, long)
    out_dir = tmp_path / "out"
    # SIGINT as from a terminal: a shell starts background jobs with SIGINT ignored, and a child inherits that
    p = subprocess.Popen([sys.executable, "-m", "gg_taichi.cli", "run", str(spec), "-o",
                          str(out_dir / "long.nc"), "--no-progress"], stderr=subprocess.PIPE, text=True,
                         stdin=subprocess.DEVNULL, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while not any(out_dir.glob(".long.nc.tmp-*")) and time.time() < deadline and p.poll() is None:
        time.sleep(0.1)
    time.sleep(1.0)
    p.send_signal(sig)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0], err
    # the rerun hint is the whole command, options included, ready for a shell
    rerun = shlex.split(lines[0].split("Rerun: ", 1)[1])
    assert rerun == ["gg-taichi", "run", str(spec), "-o", str(out_dir / "long.nc"), "--no-progress"], lines[0]
    assert list(out_dir.iterdir()) == []  # neither a half file nor a temporary one


def test_killed_run_leaves_no_dataset_and_the_next_run_cleans_up(tmp_path):
    """SIGKILL: no chance to clean up, yet no dataset appears; a rerun removes the leftover."""
    long = GOOD.replace("{t_end: 5.0, log_samples: 5}", "{t_end: 5000.0, log_samples: 5, uniform_dt: 0.01}")
    spec = write(tmp_path, long)
    out_dir = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "gg_taichi.cli", "run", str(spec), "-o",
                          str(out_dir / "k.nc"), "--no-progress"], stderr=subprocess.DEVNULL,
                         stdin=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not any(out_dir.glob(".k.nc.tmp-*")) and time.time() < deadline and p.poll() is None:
        time.sleep(0.1)
    p.kill()
    p.wait(timeout=60)
    assert not (out_dir / "k.nc").exists()
    assert any(out_dir.glob(".k.nc.tmp-*"))
    short = write(tmp_path, GOOD, "short.yaml")
    assert cli("run", str(short), "-o", str(out_dir / "k.nc"), "--no-progress").returncode == 0
    assert [f.name for f in out_dir.iterdir()] == ["k.nc"]


def test_interrupted_sweep_keeps_finished_points_and_no_temporary(tmp_path, monkeypatch, capsys):
    """Ctrl-C while the combined dataset of a sweep is being written: the finished points stay,
    no half-written or temporary file does, and the message gives the command to rerun."""
    import xarray as xr

    from gg_taichi import cli as cli_mod

    def interrupted(self, path, *args, **kwargs):
        with open(path, "wb") as fh:
            fh.write(b"CDF half")
        raise KeyboardInterrupt

    monkeypatch.setattr(xr.Dataset, "to_netcdf", interrupted)
    previous = signal.getsignal(signal.SIGTERM)
    spec = write(tmp_path, GOOD + "sweep: {restitution.value: [0.5, 0.9]}\n")
    argv = ["run", str(spec), "-o", str(tmp_path / "out" / "s.nc"), "--no-progress"]
    try:
        assert cli_mod.main(argv) == 130
        assert signal.getsignal(signal.SIGTERM) is previous  # main() called from code gives the handler back
    finally:
        signal.signal(signal.SIGTERM, previous)
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("gg-taichi: interrupted") and "Traceback" not in "\n".join(err)
    assert shlex.split(err[-1].split("Rerun: ", 1)[1]) == ["gg-taichi", *argv]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["s"]  # no s.nc, no .s.nc.tmp-*
    assert sorted(p.name for p in (tmp_path / "out" / "s").iterdir()) == [
        "tiny--restitution.value=0.5.nc", "tiny--restitution.value=0.9.nc"]


def test_a_terminated_study_is_interrupted_and_main_gives_back_the_callers_sigterm_handler(tmp_path, monkeypatch,
                                                                                            capsys):
    """SIGTERM while a study works: exit 130 with the one-line rerun hint (cli._sigterm_interrupts), and the
    handler of the code that called main() is back afterwards."""
    import os

    from gg_taichi import cli as cli_mod, studies

    seen = []
    caller = lambda signum, frame: seen.append(signum)  # noqa: E731 -- this test's own: SIGTERM never ends pytest

    def study(study, scene, out, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the command's handler raises here
        raise AssertionError("SIGTERM did not interrupt the study")

    monkeypatch.setattr(studies, "load_study", lambda path: (None, None, study))
    spec = tmp_path / "s.yaml"
    spec.write_text("study: edmd-precision\n")
    previous = signal.signal(signal.SIGTERM, caller)
    try:
        assert cli_mod.main(["study", str(spec), "-o", str(tmp_path / "s.nc")]) == 130
        assert signal.getsignal(signal.SIGTERM) is caller and seen == []
    finally:
        signal.signal(signal.SIGTERM, previous)
    err = capsys.readouterr().err
    assert "interrupted; no study dataset was written" in err and "Traceback" not in err, err
    assert not (tmp_path / "s.nc").exists()


#: `run A B C D --out-dir`: a stopped spec (exit 3) first, then the good spec, another eps of its scene, and f32
SEVERAL = {
    "stop.yaml": GOOD.replace("name: tiny", "name: stops").replace("t_end: 5.0", "t_end: 1.0e4")
    .replace("value: 0.9", "value: 1.0")  # elastic: ~1.5 events per particle per unit time, forever
    + "engine: {max_events_per_particle_per_time: 0.5}\n",
    "good.yaml": GOOD,
    "other.yaml": GOOD.replace("name: tiny", "name: tiny-eps").replace("value: 0.9", "value: 0.7"),  # one engine
    "f32.yaml": GOOD.replace("name: tiny", "name: tiny-f32").replace("{arch: cpu}", "{arch: cpu, precision: f32}"),
}
#: the runs these tests compare, run beside the other tests (tests/background.py)
JOBS = {"run-several": background.argv(*_CLI, "run", *(f"{{dir}}/{n}" for n in SEVERAL), "--out-dir", "{dir}/many",
                                       "--no-progress", files=SEVERAL, timeout=300),
        "run-alone": background.argv(*_CLI, "run", "{dir}/good.yaml", "-o", "{dir}/alone.nc", "--no-progress",
                                     files={"good.yaml": GOOD}, timeout=300),
        **LEAVE_JOBS}


@pytest.mark.background("run-several", "run-alone")
def test_several_specs_run_in_one_process_with_the_bits_of_separate_runs(tmp_path):
    """`run A B C --out-dir D`: a stopped spec (exit 3) does not stop the next, another precision restarts
    Taichi, and each dataset has the bits of its spec run alone (issue 19: kernels compiled once per scene)."""
    import netCDF4
    import numpy as np

    proc = background.result("run-several", JOBS["run-several"], tmp_path / "several")
    out = proc.folder / "many"
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr and "stops: exit 3" in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["stops.nc", "tiny-eps.nc", "tiny-f32.nc", "tiny.nc"]
    alone = background.result("run-alone", JOBS["run-alone"], tmp_path / "alone")
    assert alone.returncode == 0, alone.stderr
    with netCDF4.Dataset(out / "tiny.nc") as a, netCDF4.Dataset(alone.folder / "alone.nc") as b:
        assert set(a.variables) == set(b.variables)
        for v in a.variables:
            assert np.array_equal(a[v][:], b[v][:]), v
    with netCDF4.Dataset(out / "stops.nc") as s, netCDF4.Dataset(out / "tiny-f32.nc") as f, \
            netCDF4.Dataset(out / "tiny-eps.nc") as e:
        assert s.getncattr("complete") == "false" and f.getncattr("precision") == "f32"
        assert not np.array_equal(e["temperature"][:], b_temperature(alone.folder / "alone.nc"))


def test_a_bug_in_one_spec_does_not_stop_the_next(monkeypatch, tmp_path, capsys):
    """An internal error (a bug, not bad input) in one spec of `run A B`: its traceback is printed, the next spec
    runs, and the call exits 1 with every spec's exit in its last line (one bug, an IndexError in deep-cooling,
    once ended the hard cases' call before the rest ran). Alone, a spec's bug ends the call as before."""
    from gg_taichi import cli as cli_mod, harness

    a = write(tmp_path, GOOD.replace("name: tiny", "name: a"), "a.yaml")
    b = write(tmp_path, GOOD.replace("name: tiny", "name: b"), "b.yaml")
    ran = []

    def run_spec(spec, *args, **kwargs):
        ran.append(spec.name)
        if spec.name == "a":
            raise IndexError("index 57 is out of bounds for axis 0 with size 57")

    monkeypatch.setattr(harness, "run_spec", run_spec)
    assert cli_mod.main(["run", str(a), str(b), "--out-dir", str(tmp_path / "d"), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert ran == ["a", "b"]
    assert "Traceback" in err and "IndexError: index 57" in err and "a: internal error, a bug" in err, err
    assert err.strip().splitlines()[-1] == "gg-taichi: a: exit 1, b: exit 0", err
    with pytest.raises(IndexError):
        cli_mod.main(["run", str(a), "--out-dir", str(tmp_path / "d"), "--no-progress"])


def b_temperature(path):
    import netCDF4

    with netCDF4.Dataset(path) as d:
        return d["temperature"][:]


@pytest.mark.parametrize("case", ["-o with two specs", "one name twice", "bad second spec"])
def test_several_specs_refused_before_anything_runs(tmp_path, case):
    good = write(tmp_path, GOOD, "good.yaml")
    second = {"-o with two specs": GOOD.replace("name: tiny", "name: b"),
              "one name twice": GOOD.replace("seed: 1", "seed: 2"),
              "bad second spec": GOOD.replace("replicas: 1", "replicas: -1")}[case]
    args = ["run", str(good), str(write(tmp_path, second, "second.yaml")), "--out-dir", str(tmp_path / "d")]
    if case == "-o with two specs":
        args += ["-o", str(tmp_path / "x.nc")]
    line = one_line_error(cli(*args))
    assert {"-o with two specs": "--out-dir", "one name twice": "both write",
            "bad second spec": "replicas"}[case] in line
    assert not (tmp_path / "d").exists() and not (tmp_path / "x.nc").exists()
