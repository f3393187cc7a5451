"""Every spec in experiments/hard-cases/ runs to its stated outcome (issue 7).

Each spec is run as a user would run it (f64 in this process through the harness,
f32 through the CLI in a child process, since a process has one Taichi
precision) and its dataset is judged by the report's stability checks: no check
may fail, and the checks each case exists for must pass.
"""

import subprocess
import sys
from pathlib import Path

import pytest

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


def run_case(name, tmp_path):
    path = HARD / f"{name}.yaml"
    out = tmp_path / f"{name}.nc"
    spec = specs.load_spec(path)
    if spec.backend.precision == "f32":
        proc = subprocess.run([sys.executable, "-m", "gg_taichi.cli", "run", str(path), "-o", str(out),
                               "--no-progress"], capture_output=True, text=True, timeout=600)
        return proc.returncode, proc.stderr, out
    try:
        harness.run_spec(spec, out, progress=False, log=lambda m: None)
        return 0, "", out
    except harness.RunStopped as exc:
        return 3, str(exc), out


@pytest.mark.parametrize("name", sorted(OUTCOMES))
def test_hard_case(name, tmp_path):
    code, message, out = run_case(name, tmp_path)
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
