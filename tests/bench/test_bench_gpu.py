"""``make bench-gpu`` (issue 8's GPU check) as a dry run on the CPU: the three children, the
JSON, the table, and the f32 error statistic, which must show f32 and f64 ensembles of the
cooling gas to be samples of one law; and a missing accelerator as a one-line exit 2."""

import json
import shutil
import sys

import numpy as np
import pytest

import background
from gg_taichi.bench import gpu as bench_gpu

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

#: the dry run's three children, and make bench-gpu asked for a missing accelerator, run beside the other tests
MAY_HAVE_CUDA = shutil.which("nvidia-smi") is not None
JOBS = {"bench-gpu-dry-run": background.call("gg_taichi.bench.gpu:run", "cpu", 32, 8, 30.0, 6, "{dir}/gpu.json")}
if not MAY_HAVE_CUDA:
    JOBS["bench-gpu-cuda"] = background.argv(sys.executable, "-m", "gg_taichi.bench.gpu", "--arch", "cuda",
                                             "--replicas", "4", "--baseline-replicas", "2", "--t-end", "5",
                                             "-o", "{dir}/gpu.json")


@pytest.mark.background("bench-gpu-dry-run")
def test_dry_run_on_the_cpu(tmp_path):
    done = background.result("bench-gpu-dry-run", JOBS["bench-gpu-dry-run"], tmp_path / "job")
    doc, out = done.value, done.folder / "gpu.json"
    assert json.loads(out.read_text())["f32_error"] == doc["f32_error"] and not list(out.parent.glob(".gpu.json.tmp-*"))
    assert (doc["f64"]["precision"], doc["f32"]["precision"]) == ("f64", "f32")
    for key in ("baseline", "f64", "f32"):
        r = doc[key]
        T = np.asarray(r["temperature"])
        assert T.shape == (r["replicas"], 6) and r["collisions_per_s"] > 0
        assert np.all(np.diff(T.mean(0)) < 0)  # the gas cools (eps = 0.8)
    e = doc["f32_error"]
    # independent samples of one law: a few sigma at most; a 1 % bias would be ~6 sigma here
    assert e["max_sigma"] < 4.0 and e["max_abs_rel_diff"] < 0.02
    assert "speed-up against one CPU thread" in bench_gpu.table(doc)


def test_f32_error_sees_a_bias():
    rng = np.random.default_rng(1)
    T = 1.0 + 0.05 * rng.standard_normal((4096, 5))
    same = bench_gpu.f32_error(dict(temperature=T), dict(temperature=T[::-1]))
    biased = bench_gpu.f32_error(dict(temperature=T), dict(temperature=T * 1.01))
    assert same["max_sigma"] < 4.0 and biased["max_sigma"] > 6.0


@pytest.mark.skipif(MAY_HAVE_CUDA, reason="this machine may have CUDA")
@pytest.mark.background(*(["bench-gpu-cuda"] if not MAY_HAVE_CUDA else []))
def test_missing_accelerator_is_one_line_exit_2(tmp_path):
    done = background.result("bench-gpu-cuda", JOBS["bench-gpu-cuda"], tmp_path / "job")
    err = done.stderr.strip()
    assert done.returncode == 2 and len(err.splitlines()) == 1 and "cuda" in err, done.stderr
    assert not (done.folder / "gpu.json").exists() and not list(done.folder.glob(".gpu.json.tmp-*"))


def test_a_cpu_emulated_vulkan_device_gets_a_dry_run():
    """lavapipe is Vulkan on the CPU: make bench-gpu there shrinks to a dry run instead of 4096 replicas."""
    if not shutil.which("vulkaninfo"):
        pytest.skip("vulkaninfo is not installed (apt-get install vulkan-tools)")
    import subprocess

    out = subprocess.run(["vulkaninfo", "--summary"], capture_output=True, text=True, timeout=120).stdout
    lavapipe_only = "PHYSICAL_DEVICE_TYPE_CPU" in out and "PHYSICAL_DEVICE_TYPE_DISCRETE_GPU" not in out \
        and "PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU" not in out
    assert bench_gpu.software_vulkan() == lavapipe_only
    arch, emulated = bench_gpu.resolve_arch("vulkan")
    assert arch == "vulkan" and emulated == lavapipe_only
    assert bench_gpu.resolve_arch("cpu") == ("cpu", False)
