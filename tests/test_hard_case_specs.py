"""Every spec in experiments/hard-cases/ runs to its stated outcome (issue 7).

Each spec is run as a user would run it, through the CLI in a child process: one ``gg-taichi run a.yaml
b.yaml ...`` call per precision (a process has one Taichi precision), as ``make hard-cases`` runs them, which
gives each the bits of a run of its own (tests/test_cli.py). Its dataset is judged by the report's stability
checks: no check may fail, and the checks each case exists for must pass; its page renders. The calls and the
judging are jobs beside the other tests (tests/background.py), which read their results.
"""

import re
import subprocess
import sys
import traceback
from pathlib import Path

import pytest

import background
from gg_taichi import report, specs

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


def _precision(name) -> str:
    """A case's precision; f64 for a missing or invalid spec (its own test then fails on it)."""
    try:
        return specs.load_spec(HARD / f"{name}.yaml").backend.precision
    except (OSError, specs.SpecError):
        return "f64"


PRECISION = {n: _precision(n) for n in sorted(OUTCOMES)}


def _said_about(name, lines) -> list:
    """The CLI's stderr lines about case ``name``: each that names it, and any lines that continue it (up to the
    next line of the CLI's or Taichi's own)."""
    said, inside = [], False
    for line in lines:
        if line.startswith(f"gg-taichi: {name}: "):
            said.append(line)
            inside = True
        elif line.startswith(("gg-taichi: ", "wrote: ", "[Taichi]")):
            inside = False
        elif inside:
            said.append(line)
    return said


def judge(precision: str, folder: str) -> dict:
    """The job (in a child process): every case of ``precision`` through one CLI call, then each dataset's checks
    and page. name -> code (its exit code), stop (the call's stderr lines about it), stderr, checks (name ->
    [verdict, reason]), verdict and page_bytes of its page, error (a traceback of the judging, else "")."""
    names = [n for n in sorted(OUTCOMES) if PRECISION[n] == precision]
    out = Path(folder) / precision
    proc = subprocess.run([sys.executable, "-m", "gg_taichi.cli", "run", *(str(HARD / f"{n}.yaml") for n in names),
                           "--out-dir", str(out), "--no-progress"], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=800)
    lines = proc.stderr.strip().splitlines()
    codes = dict.fromkeys(names, proc.returncode)
    if proc.returncode and len(names) > 1:  # the CLI's last line then names each spec's exit code
        codes = {n: int(c) for n, c in re.findall(r"([\w.-]+): exit (\d+)", lines.pop())}
    judged = {}
    for n in names:
        got = dict(code=codes.get(n), stop=_said_about(n, lines),
                   stderr=proc.stderr[-3000:], checks={}, verdict=None, page_bytes=0, error="")
        try:
            path = out / f"{n}.nc"
            got["checks"] = {c.name: [c.verdict, c.reason] for c in report.run_checks(report.load(path))}
            page, got["verdict"] = report.write_report([path], out / f"{n}.html")
            got["page_bytes"] = page.stat().st_size
        except Exception:  # this case fails alone, with the traceback
            got["error"] = traceback.format_exc()
        judged[n] = got
    return judged


def test_a_stop_message_that_runs_on_is_seen_whole():
    lines = ["[Taichi] Starting on arch=x64", "gg-taichi: a: collapse at t = 1; use restitution.tc", "wrote: b.nc",
             "gg-taichi: c: stopped", "  and a second line", "gg-taichi: a: exit 3, b: exit 0, c: exit 3"]
    assert _said_about("a", lines[:-1]) == [lines[1]]
    assert _said_about("c", lines[:-1]) == lines[3:5]  # two lines: test_hard_case's one-line check fails on it
    assert _said_about("b", lines[:-1]) == []


JOBS = {f"hard-cases-{p}": background.call("test_hard_case_specs:judge", p, "{dir}",
                                           job_path=background.paths_of(__file__))
        for p in sorted(set(PRECISION.values()))}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.background(f"hard-cases-{PRECISION[n]}"))
                                  for n in sorted(OUTCOMES)])
def test_hard_case(name, tmp_path_factory):
    got = background.value(f"hard-cases-{PRECISION[name]}", JOBS, tmp_path_factory)[name]
    want_code, must_pass = OUTCOMES[name]
    assert got["code"] == want_code, got["stderr"]
    if got["code"] == 3:  # one line that names the remedy; every sample so far kept
        assert len(got["stop"]) == 1 and "restitution.tc" in got["stop"][0], got["stop"]
    assert not got["error"], got["error"]
    failed = {k: reason for k, (verdict, reason) in got["checks"].items() if verdict == "fail"}
    assert not failed, failed
    for k in must_pass:
        assert k in got["checks"] and got["checks"][k][0] == "pass", (k, got["checks"].get(k))
    # and the page renders (figures of odd data: N = 1 has no gap, a collapse ends early); the checks a case
    # exists for pass (above); others may be undecided at 2-4 replicas, never failed, and a declared stop
    # (collapse-eps0.2: expect: {stop: collapse}) is the case's outcome, not an incomplete run
    assert got["verdict"] in ("pass", "inconclusive") and got["page_bytes"] > 10_000, got["verdict"]
