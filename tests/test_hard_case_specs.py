"""Every spec in experiments/hard-cases/ runs to its stated outcome (issue 7).

Each spec is run as a user would run it (f64 in this process through the harness,
f32 through the CLI in a child process, since a process has one Taichi
precision: every f32 spec in one ``gg-taichi run a.yaml b.yaml`` call, as
``make hard-cases`` runs them, which gives each the bits of a run of its own) and
its dataset is judged by the report's stability checks: no check may fail, and
the checks each case exists for must pass.
"""

import re
import sys
from pathlib import Path

import pytest

import background
from gg_taichi import harness, report, specs

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

HARD = Path(__file__).resolve().parents[1] / "experiments" / "hard-cases"

#: case -> (expected exit, checks that must pass)
OUTCOMES = {
    "collapse-eps0.2": (3, {"collapse-detected", "no-overlap", "momentum-conserved"}),
    "collapse-eps0.2-tc": (0, {"run-completed", "no-overlap", "momentum-conserved"}),
    "collapse-eps0.2-vstar": (0, {"run-completed", "no-overlap", "momentum-conserved"}),
    "collapse-eps0.5": (0, {"run-completed", "no-overlap", "momentum-conserved"}),
    "deep-cooling": (0, {"run-completed", "no-overlap", "momentum-conserved", "haff-local-tau0"}),
    "dense-lattice-0.45": (0, {"no-overlap", "momentum-conserved", "energy-conserved",
                               "pressure-carnahan-starling"}),
    "dense-lattice-0.5": (0, {"no-overlap", "momentum-conserved", "energy-conserved"}),
    "dense-lattice-0.6": (0, {"no-overlap", "momentum-conserved", "energy-conserved"}),
    "tiny-n1": (0, {"run-completed", "momentum-conserved"}),
    "tiny-n2": (0, {"run-completed", "no-overlap", "momentum-conserved"}),
    "tiny-box": (0, {"no-overlap", "momentum-conserved", "energy-conserved"}),
    "f64-paper": (0, {"no-overlap", "momentum-conserved", "haff-law"}),
    "f32-paper": (0, {"no-overlap", "momentum-conserved", "haff-law"}),
    "f32-elastic": (0, {"no-overlap", "momentum-conserved", "energy-conserved"}),
}


def test_every_hard_case_spec_has_an_outcome():
    assert {p.stem for p in HARD.glob("*.yaml")} == set(OUTCOMES)


def _precision(name):
    return specs.load_spec(HARD / f"{name}.yaml").backend.precision


def _is_f32(name) -> bool:
    """Whether a case's spec asks for f32 (a missing or invalid spec is not: its own test then fails on it)."""
    try:
        return _precision(name) == "f32"
    except (OSError, specs.SpecError):
        return False


#: every f32 case through one CLI call (one child process, one compile of the scene they share), run beside
#: the other tests (tests/background.py)
F32 = [n for n in sorted(OUTCOMES) if _is_f32(n)]
JOBS = {"hard-cases-f32": background.argv(sys.executable, "-m", "gg_taichi.cli", "run",
                                          *(str(HARD / f"{n}.yaml") for n in F32),
                                          "--out-dir", "{dir}/f32", "--no-progress")}


@pytest.fixture(scope="module")
def f32_runs(tmp_path_factory):
    """name -> (its exit code, the call's stderr, its dataset) of the f32 cases' one CLI call."""
    proc = background.result("hard-cases-f32", JOBS["hard-cases-f32"], tmp_path_factory.mktemp("f32"))
    codes = dict.fromkeys(F32, proc.returncode)
    if proc.returncode and len(F32) > 1:  # the CLI's last line then names each spec's exit code
        codes = {n: int(c) for n, c in re.findall(r"([\w.-]+): exit (\d+)", proc.stderr.strip().splitlines()[-1])}
        assert set(codes) == set(F32), proc.stderr[-3000:]
    return {n: (codes[n], proc.stderr, proc.folder / "f32" / f"{n}.nc") for n in F32}


def run_case(name, tmp_path, request):
    if name in F32:
        return request.getfixturevalue("f32_runs")[name]
    out = tmp_path / f"{name}.nc"
    try:
        harness.run_spec(specs.load_spec(HARD / f"{name}.yaml"), out, progress=False, log=lambda m: None)
        return 0, "", out
    except harness.RunStopped as exc:
        return 3, str(exc), out


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.background("hard-cases-f32")) if n in F32 else n
                                  for n in sorted(OUTCOMES)])
def test_hard_case(name, tmp_path, request):
    code, message, out = run_case(name, tmp_path, request)
    want_code, must_pass = OUTCOMES[name]
    assert code == want_code, message
    if code == 3:  # one line that names the remedy; every sample so far kept
        assert "\n" not in message.strip() and "restitution.tc" in message
    checks = {c.name: c for c in report.run_checks(report.load(out))}
    failed = {k: c.reason for k, c in checks.items() if c.verdict == "fail"}
    assert not failed, failed
    for k in must_pass:
        assert k in checks and checks[k].verdict == "pass", (k, checks.get(k))
    # and the page renders (figures of odd data: N = 1 has no gap, a collapse ends early)
    page, verdict = report.write_report([out], tmp_path / f"{name}.html")
    # the checks a case exists for pass (above); others may be undecided at 2-4 replicas, never failed, and a
    # declared stop (collapse-eps0.2: expect: {stop: collapse}) is the case's outcome, not an incomplete run
    assert verdict in ("pass", "inconclusive") and page.stat().st_size > 10_000, verdict
