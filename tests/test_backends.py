"""The engine and the SBM on every backend present (HOOMD-blue's manner): ``cpu``, plus
``vulkan`` when a Vulkan device is found (Mesa's lavapipe in CI: ``.ci/run`` installs
it).  Under CI (``CI=true``) a missing Vulkan device fails these tests instead of
leaving them out.

Taichi serves one backend per process, so each (backend, precision) runs every check
once in a subprocess (``tests/backend_checks.py``) and these tests judge its results:
the O(N^2) reference windows, the same events as the CPU from the same state,
invariants, Haff's tau0, the SBM's exact MSD, determinism, and the GPU design choices.
"""

import json
import os
import subprocess
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

import background
from fresh_interpreter import WITHOUT_TEARDOWN

HERE = Path(__file__).resolve().parent
CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
PRECISIONS = ("f64", "f32")
#: relative time tolerance of a collision: f64 round-off over a window; f32 ~ 1e3 ulp
T_REL = {"f64": 1e-9, "f32": 2e-4}


@lru_cache(maxsize=None)
def vulkan_present() -> bool:
    """A Vulkan device that Taichi starts on (asked in a subprocess: one backend per process)."""
    code = ("from gg_taichi import backend\n"
            "try:\n    print(backend.init('vulkan', 'f32').arch)\nexcept backend.BackendError:\n    print('none')\n")
    try:
        out = subprocess.run([sys.executable, "-c", code + WITHOUT_TEARDOWN],
                             capture_output=True, text=True, timeout=120,
                             env={**os.environ, "PYTHONPATH": str(HERE.parent)}).stdout
    except subprocess.TimeoutExpired:
        return False
    return out.strip().endswith("vulkan")


def backends():
    """cpu, and vulkan where present -- or, under CI, always (its absence then fails)."""
    return ["cpu", "vulkan"] if (CI or vulkan_present()) else ["cpu"]


def gpu_backends():
    return [b for b in backends() if b != "cpu"]


def _checks_job(arch: str, precision: str) -> background.Job:
    """backend_checks.py for (arch, precision) in its own process (one backend per process), its JSON in the
    job's folder. The CPU only provides the reference the GPU is compared with: its own checks (reference
    windows, invariants, determinism, the SBM) run elsewhere in the suite, in tests/engine and tests/sbm."""
    only = ["reference"] if arch == "cpu" else []
    return background.argv(sys.executable, str(HERE / "backend_checks.py"), arch, precision, "{dir}/results.json",
                           *only, env={"PYTHONPATH": str(HERE.parent)})


#: every (backend, precision)'s checks, run beside the other tests (tests/background.py)
JOBS = {f"backend-{arch}-{precision}": _checks_job(arch, precision) for arch in backends() for precision in PRECISIONS}

pytestmark = [pytest.mark.slow,  # engine runs, subprocesses or a browser: make test-fast leaves them out
              pytest.mark.background(*JOBS)]


@lru_cache(maxsize=None)
def results(arch: str, precision: str) -> dict:
    """Every check of backend_checks.py for (arch, precision), run once per session."""
    if arch == "vulkan" and not vulkan_present():
        pytest.fail("no Vulkan device: CI runs the tests on Vulkan too; install mesa-vulkan-drivers "
                    "(lavapipe) or a GPU driver", pytrace=False)
    name = f"backend-{arch}-{precision}"
    with tempfile.TemporaryDirectory(prefix=f"gg_taichi-{name}-") as here:  # used only if no runner has the job
        done = background.result(name, JOBS[name], Path(here))
        assert done.returncode == 0, done.stderr[-3000:]
        return json.loads((done.folder / "results.json").read_text())


@pytest.fixture(params=backends())
def backend_name(request):
    return request.param


@pytest.fixture(params=gpu_backends() or [pytest.param("vulkan", marks=pytest.mark.skip(
    reason="no Vulkan device here (CI requires one)"))])
def gpu_name(request):
    """The GPU backends present: the checks the CPU runs in-process elsewhere."""
    return request.param


@pytest.fixture(params=PRECISIONS)
def precision(request):
    return request.param


def test_runs_on_the_backend_asked(backend_name, precision):
    r = results(backend_name, precision)
    assert (r["arch"], r["precision"]) == (backend_name, precision)


@pytest.mark.parametrize("law", ["elastic", "eps0.8", "viscoelastic"])
def test_reference_windows(gpu_name, precision, law):
    """The engine's collisions equal the O(N^2) reference's: the same pairs in order,
    times within the precision's tolerance (windows of 50 collisions in f64, 20 in f32:
    chaos amplifies round-off per collision, see backend_checks.py)."""
    for w, win in enumerate(results(gpu_name, precision)["windows"][law]):
        assert len(win["engine_pairs"]) == len(win["ref_pairs"]) > 0, w
        assert win["engine_pairs"] == win["ref_pairs"], f"window {w}"
        np.testing.assert_allclose(win["engine_t"], win["ref_t"], rtol=T_REL[precision])


@pytest.mark.parametrize("gpu", gpu_backends() or [pytest.param("vulkan", marks=pytest.mark.skip(
    reason="no Vulkan device here (CI requires one)"))])
def test_same_events_as_the_cpu(gpu, precision):
    """From the same state, the GPU backend carries out the CPU's collisions, pair by pair
    (bits may differ between backends; the events must not)."""
    cpu, dev = results("cpu", precision)["same_state"], results(gpu, precision)["same_state"]
    for r, (a, b) in enumerate(zip(cpu, dev)):
        assert len(a["pairs"]) == len(b["pairs"]) == 100, r
        assert a["pairs"] == b["pairs"], f"replica {r}"
        np.testing.assert_allclose(b["t"], a["t"], rtol=T_REL[precision])


def test_invariants(gpu_name, precision):
    """eps = 1: no overlap, momentum zero and energy constant, to the precision's round-off."""
    inv = results(gpu_name, precision)["invariants"]
    eps = 1e-12 if precision == "f64" else 2e-5
    assert np.min(inv["min_gap"]) > -1e3 * eps * 2.0  # diameters
    assert np.max(inv["momentum"]) < 1e3 * eps  # |mean v| against v_th ~ 1.7
    e = np.array(inv["energy"])
    np.testing.assert_allclose(e / e[0], 1.0, rtol=0, atol=1e2 * eps)
    assert min(inv["collisions"]) > 300


def test_haff_tau0(backend_name, precision):
    """N = 1000, 8 replicas, eps = 0.8: tau0 from T^-1/2 = 1 + t/tau0 over t < tau0/2 within
    5 % of kinetic theory (the measured gas cools ~2 % slower: test_physics) and, on a GPU,
    within 4 standard errors of the CPU's."""
    h = results(backend_name, precision)["haff"]
    tau = np.array(h["tau0_replicas"])
    se = tau.std(ddof=1) / np.sqrt(tau.size)
    assert abs(tau.mean() / h["tau0_theory"] - 1) < 0.05, (tau.mean(), se, h["tau0_theory"])
    if backend_name != "cpu":
        ref = np.array(results("cpu", precision)["haff"]["tau0_replicas"])
        se_ref = ref.std(ddof=1) / np.sqrt(ref.size)
        assert abs(tau.mean() - ref.mean()) < 4 * np.hypot(se, se_ref), (tau.mean(), ref.mean())


def test_sbm_exact_msd(gpu_name, precision):
    """The SBM's MSD (ultraslow law) within 4 standard errors of its exact value."""
    from gg_taichi.theory import sbm_msd

    s = results(gpu_name, precision)["sbm"]
    for t, (m, se) in zip(s["t"], s["msd"]):
        assert abs(m - sbm_msd(t, 25.0, 2.0, 2.0)) < 4 * se, (t, m, se)


def test_block_sampling_gives_the_bits_of_a_launch_per_sample(backend_name, precision):
    """EDMD.advance_samples (one launch a block; a launch a sample where the driver caps loop iterations)
    writes the bits of EDMD.sample, in f64 and f32 (tests/engine/test_advance_samples.py: f64 in depth)."""
    if backend_name == "cpu" and precision == "f64":
        pytest.skip("the CPU in f64: tests/engine/test_advance_samples.py, in-process")
    b = results(backend_name, precision)["block_sampling"]
    assert b["same_bits"] and b["collisions"] > 100


def test_streaming_tamsd_against_the_oracle(backend_name, precision):
    """The streaming TAMSD kernel: its exact lags equal the full-history trapezoid to the precision's
    round-off, its coarse ones within 0.3 SE (a random walk; levels 0-3)."""
    if backend_name == "cpu" and precision == "f64":
        pytest.skip("the CPU in f64: tests/engine/test_tamsd_stream.py, in-process")
    t = results(backend_name, precision)["tamsd_stream"]
    assert t["nan_same"] and t["levels"] >= 3
    assert t["exact_rel"] < (1e-12 if precision == "f64" else 1e-4), t
    assert t["coarse_se"] < 0.3, t


def test_deterministic(gpu_name, precision):
    assert results(gpu_name, precision)["deterministic"]


def test_gpu_design_runs_on_gpus(backend_name, precision):
    """One replica per GPU thread, no cell-gather, separate arrays: the GPU path is the one
    these tests exercise on Vulkan; the CPU keeps its slots, gather and records."""
    d = results(backend_name, precision)["design"]
    if backend_name == "cpu":
        assert d["records"] and d["gather"]
    else:
        assert d == dict(gather=False, pad=1, serial=False, records=False)
