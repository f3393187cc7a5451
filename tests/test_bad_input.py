"""Bad input through the real command line (issue 7): every case exits 2 with exactly one line on
stderr that names the key or file and the fix, no traceback, and nothing written.

Each case runs ``python -m gg_taichi.cli`` in a subprocess, from an empty working folder (so a
default ``data/`` would show), with ``-o`` into an empty output folder; the cases run one after another
in a job beside the other tests (tests/background.py). Most cases fail in spec validation before Taichi
starts.
"""

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

import background
from cli_spec import GOOD

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

#: run the CLI with Taichi's 64-bit-float check answering "no" (a backend without f64)
NO_F64 = ("import sys, gg_taichi.backend as b; b._supports_f64 = lambda arch: False; "
          "from gg_taichi.cli import main; sys.exit(main(sys.argv[1:]))")


def edit(*pairs):
    text = GOOD
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new)
    return text


RUN = ["run", "{spec}", "-o", "{out}/x.nc", "--no-progress"]

#: (id, spec text, command line, fragments the one line must contain, fake a backend without f64)
CASES = [
    ("radius-zero", edit(("box_length: 14.5", "box_length: 14.5, radius: 0")), RUN,
     ["system.radius", "must be > 0", "positive length"], False),
    ("radius-negative", edit(("box_length: 14.5", "box_length: 14.5, radius: -1.0")), RUN,
     ["system.radius", "must be > 0"], False),
    ("eps-above-1", edit(("value: 0.9", "value: 1.3")), RUN,
     ["restitution.value", "1.3 is outside [0, 1]", "between 0"], False),
    ("eps-below-0", edit(("value: 0.9", "value: -0.1")), RUN,
     ["restitution.value", "outside [0, 1]"], False),
    ("visco-c2-zero-eps-negative-in-speed-range",
     edit(("{law: constant, value: 0.9}", "{law: viscoelastic, c1: 0.7, c2: 0.0}")), RUN,
     ["restitution.c1", "below 0", "speed range 6 sqrt(3 T0/m)", "use c1 <= 0.62612 or c2 > 0"], False),
    ("visco-hot-gas-widens-the-speed-range",
     edit(("{law: constant, value: 0.9}", "{law: viscoelastic, c1: 0.5, c2: 0.0}"),
          ("replicas: 1", "initial: {temperature: 100.0}\nreplicas: 1")), RUN,
     ["restitution.c1", "speed range", "c2 > 0"], False),
    ("visco-eps-min-negative",
     edit(("{law: constant, value: 0.9}", "{law: viscoelastic, c1: 0.5, c2: 0.05}")), RUN,
     ["restitution.c1", "eps_min", "< 0", "use c1 <= 2 sqrt(c2)"], False),
    ("n-zero", edit(("n_particles: 50", "n_particles: 0")), RUN,
     ["system.n_particles", "0 is outside [1, ", "whole number of spheres"], False),
    ("n-negative", edit(("n_particles: 50", "n_particles: -3")), RUN,
     ["system.n_particles", "outside [1, "], False),
    ("n-fractional", edit(("n_particles: 50", "n_particles: 2.5")), RUN,
     ["system.n_particles", "whole number"], False),
    ("phi-beyond-random-placement", edit(("n_particles: 50, box_length: 14.5", "n_particles: 1000, box_length: 20")),
     RUN, ["initial.placement", "random placement cannot reach", "use placement: lattice"], False),
    ("phi-above-close-packing",
     edit(("n_particles: 50, box_length: 14.5", "n_particles: 1000, box_length: 15"),
          ("replicas: 1", "initial: {placement: lattice}\nreplicas: 1")), RUN,
     ["system.box_length", "exceeds close packing 0.7405", "use box_length >= "], False),
    ("box-smaller-than-a-sphere", edit(("n_particles: 50, box_length: 14.5", "n_particles: 1, box_length: 1.5")),
     RUN, ["system.box_length", "not larger than a sphere", "use box_length > 2"], False),
    ("unknown-arch-in-spec", edit(("arch: cpu", "arch: tpu")), RUN,
     ["backend.arch", "'tpu' is not one of", "did you mean 'cpu'?"], False),
    ("unknown-arch-option", GOOD, RUN + ["--arch", "tpu"],
     ["--arch", "unknown arch 'tpu'", "use one of auto, cpu"], False),
    ("f64-on-metal-in-spec", edit(("arch: cpu", "arch: metal")), RUN,
     ["backend.precision", "f64 is not supported by Taichi on metal", "precision: f32"], False),
    ("f64-on-metal-option", GOOD, RUN + ["--arch", "metal"],
     ["--arch metal", "no f64", "precision: f32"], False),
    ("f64-on-a-backend-without-it", GOOD, ["run", "{spec}", "-o", "{out}/new/folder/x.nc"],
     ["backend.precision", "no 64-bit floats", "precision: f32"], True),
    ("f32-deep-cooling", edit(("arch: cpu", "arch: cpu, precision: f32"), ("t_end: 5.0", "t_end: 1.0e20")), RUN,
     ["backend.precision", "f32 cannot hold this run", "use precision: f64"], False),
    ("times-not-increasing", edit(("{t_end: 5.0, log_samples: 5}", "{t_end: 5.0, times: [1.0, 2.0, 0.5]}")), RUN,
     ["sampling.times[2]", "not larger than the previous time 2", "strictly increasing"], False),
    ("times-repeated", edit(("{t_end: 5.0, log_samples: 5}", "{t_end: 5.0, times: [1.0, 1.0]}")), RUN,
     ["sampling.times[1]", "strictly increasing"], False),
    ("yaml-syntax-error", edit(("value: 0.9}", "value: 0.9")), RUN,
     ["spec.yaml line 4", "YAML syntax error", "fix the YAML there"], False),
    ("yaml-bad-indent", edit(("seed: 1", "seed: 1\n  - x: [")), RUN,
     ["spec.yaml line ", "YAML syntax error"], False),
    ("yaml-duplicate-key", edit(("seed: 1", "seed: 1\nseed: 2")), RUN,
     ["spec.yaml line 7", "duplicate key 'seed'", "remove one of them"], False),
    ("unknown-top-level-key", edit(("seed: 1", "sede: 1")), RUN,
     ["sede: unknown key", "did you mean 'seed'?"], False),
    ("unknown-nested-key", edit(("n_particles: 50", "n_particle: 50")), RUN,
     ["system.n_particle: unknown key", "did you mean 'n_particles'?"], False),
    ("key-in-the-wrong-block", edit(("box_length: 14.5", "box_length: 14.5, temperature: 2.0")), RUN,
     ["system.temperature", "did you mean 'initial.temperature'?"], False),
    ("invariants-not-boolean", edit(("seed: 1", "seed: 1\noutput: {invariants: 'yes'}")), RUN,
     ["output.invariants", "expected true or false", "use true"], False),
    ("missing-spec-file", None, ["run", "{tmp}/nope.yaml", "-o", "{out}/x.nc"],
     ["nope.yaml: no such file"], False),
    ("check-missing-spec-file", None, ["check", "{tmp}/nope.yaml"], ["nope.yaml: no such file"], False),
    ("output-under-a-file", GOOD, ["run", "{spec}", "-o", "{tmp}/blocker/x.nc"],
     ["blocker/x.nc", "blocker is a file, not a folder", "choose another -o path"], False),
    ("output-deep-under-a-file", GOOD, ["run", "{spec}", "-o", "{tmp}/blocker/a/b/x.nc"],
     ["blocker is a file, not a folder", "choose another -o path"], False),
    ("output-in-proc", GOOD, ["run", "{spec}", "-o", "/proc/gg-taichi-x.nc"],
     ["/proc/gg-taichi-x.nc", "not writable", "choose another -o path"], False),
    ("output-in-a-new-folder-in-proc", GOOD, ["run", "{spec}", "-o", "/proc/gg-taichi-new/x.nc"],
     ["the folder /proc is not writable", "choose another -o path"], False),
    ("sweep-output-is-another-file", edit(("seed: 1", "seed: 1\nsweep: {restitution.value: [0.5, 0.9]}")),
     ["run", "{spec}", "-o", "{tmp}/blocker"], ["blocker: exists and is not a gg-taichi dataset"], False),
    ("sweep-f32-deep-cooling",
     edit(("t_end: 5.0", "t_end: 1.0e20"), ("seed: 1", "seed: 1\nsweep: {backend.precision: [f64, f32]}")), RUN,
     ["sweep.backend.precision[1]", "f32 cannot hold this run", "use precision: f64"], False),
    ("output-is-a-folder", GOOD, ["run", "{spec}", "-o", "{out}"],
     ["is a folder", "give a dataset file path"], False),
    ("output-is-another-file", GOOD, ["run", "{spec}", "-o", "{tmp}/blocker"],
     ["blocker: exists and is not a gg-taichi dataset", "choose another -o path"], False),
    ("report-of-a-text-file", None, ["report", "{tmp}/blocker", "-o", "{out}/r.html", "--json", "{out}/r.json"],
     ["blocker", "dataset", "gg-taichi run"], False),
    ("report-of-a-foreign-netcdf", None, ["report", "{tmp}/foreign.nc", "-o", "{out}/r.html"],
     ["foreign.nc", "dataset", "gg-taichi run"], False),
    ("report-of-a-folder", None, ["report", "{tmp}", "-o", "{out}/r.html"], ["{tmp}"], False),
    ("report-of-a-missing-file", None, ["report", "{tmp}/none.nc", "-o", "{out}/r.html"],
     ["none.nc", "no such file"], False),
]


BLOCKER_TEXT = "a regular file, not a folder and not a dataset\n"


def _foreign_netcdf(path):
    import netCDF4

    with netCDF4.Dataset(path, "w") as nc:
        nc.createDimension("x", 3)
        nc.createVariable("a", "f8", ("x",))[:] = [1.0, 2.0, 3.0]
        nc.title = "not from gg-taichi"


#: each case's limit (a case takes ~1 s); the job's limit holds every case at it, within a test phase's 20 min
CASE_TIMEOUT_S = 20


def _run(root, case):
    """Set up the case's folder and run its command line: (exit code, stdout, stderr, state before)."""
    name, text, argv, _, no_f64 = case
    tmp = root / name
    out, cwd = tmp / "out", tmp / "cwd"
    for d in (tmp, out, cwd):
        d.mkdir()
    if text is not None:
        (tmp / "spec.yaml").write_text(text)
    (tmp / "blocker").write_text(BLOCKER_TEXT)
    _foreign_netcdf(tmp / "foreign.nc")
    subs = dict(spec=str(tmp / "spec.yaml"), out=str(out), tmp=str(tmp))
    head = ["-c", NO_F64] if no_f64 else ["-m", "gg_taichi.cli"]
    state = dict(subs=subs, before=sorted(p.name for p in tmp.iterdir()),
                 foreign=hashlib.sha256((tmp / "foreign.nc").read_bytes()).hexdigest())
    print(f"bad input: {name}", file=sys.stderr, flush=True)  # the job's stderr names a case that hangs
    try:
        p = subprocess.run([sys.executable, *head, *(a.format(**subs) for a in argv)], cwd=cwd, text=True,
                           capture_output=True, stdin=subprocess.DEVNULL, timeout=CASE_TIMEOUT_S)
        return p.returncode, p.stdout, p.stderr, state
    except subprocess.TimeoutExpired as exc:  # this case fails alone; run() killed the process
        out_text, err_text = (x.decode() if isinstance(x, bytes) else (x or "") for x in (exc.stdout, exc.stderr))
        return None, out_text, err_text + f"\n(killed: still running after {CASE_TIMEOUT_S} s)", state


def run_cases(folder: str) -> dict:
    """The job (in a child process, one case after another, beside the other tests: tests/background.py):
    name -> (exit code, stdout, stderr, state before) of every case, each in its folder under ``folder``."""
    return {case[0]: _run(Path(folder), case) for case in CASES}


JOBS = {"bad-input": background.call("test_bad_input:run_cases", "{dir}", job_path=background.paths_of(__file__),
                                     job_timeout=CASE_TIMEOUT_S * len(CASES) + 60)}


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Every case's result, from the job."""
    return background.value("bad-input", JOBS, tmp_path_factory)


@pytest.mark.background("bad-input")
@pytest.mark.parametrize("name,fragments", [pytest.param(c[0], c[3], id=c[0]) for c in CASES])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(results, name, fragments):
    code, stdout, stderr, state = results[name]
    assert code == 2, (code, stderr)
    assert "Traceback" not in stderr and "Traceback" not in stdout
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    line = lines[0]
    assert line.startswith("gg-taichi: "), line
    subs = {k: Path(v) for k, v in state["subs"].items()}
    for frag in fragments:
        assert frag.format(**subs) in line, (frag, line)
    # nothing written: no dataset, no temporary or probe file, no default data/ or reports/
    tmp = subs["tmp"]
    assert list(subs["out"].iterdir()) == []
    assert list((tmp / "cwd").iterdir()) == []
    assert sorted(p.name for p in tmp.iterdir()) == state["before"]
    assert (tmp / "blocker").read_text() == BLOCKER_TEXT
    assert hashlib.sha256((tmp / "foreign.nc").read_bytes()).hexdigest() == state["foreign"]
