"""The backend module: one init, clear errors, no init at import."""

import os

import pytest

from fresh_interpreter import ran
from gg_taichi import backend


def test_import_starts_nothing():
    code = ("import gg_taichi, gg_taichi.engine, gg_taichi.backend as b; "
            "import taichi.lang.impl as impl; "
            "assert b.current() is None; assert not impl.get_runtime().prog, 'taichi started'")
    ran(code)


def test_current_backend_is_cpu_f64():
    info = backend.current()
    assert info.arch == "cpu" and info.precision == "f64"


def test_reinit_with_other_settings_is_refused():
    with pytest.raises(backend.BackendError, match="one process serves one backend"):
        backend.init("cpu", "f32")


@pytest.mark.parametrize("arch,msg", [("opengl", "unknown arch"), ("cpu ", "unknown arch")])
def test_unknown_arch(arch, msg):
    with pytest.raises(backend.BackendError, match=msg):
        backend.init(arch)


def test_unavailable_gpu_is_a_clear_error():
    code = ("from gg_taichi import backend\n"
            "try:\n    backend.init('cuda')\nexcept backend.BackendError as e:\n    print('ERR', e)\n"
            "else:\n    print('OK', backend.current().arch)\n")
    out = ran(code).stdout
    assert ("ERR backend.arch: cuda is not available" in out) or ("OK cuda" in out)


def test_an_absent_gpu_driver_starts_no_taichi_program():
    """Without libcuda, backend.init('cuda') refuses before ti.init: no CPU fallback program to reset, since a
    process exiting after ti.reset() crashed in Taichi's teardown (8 of 60 runs of the test above)."""
    code = ("import taichi as ti\nfrom gg_taichi import backend\nfrom taichi.lang.misc import is_arch_supported\n"
            "if is_arch_supported(ti.cuda):\n    print('present')\nelse:\n"
            "    try:\n        backend.init('cuda')\n    except backend.BackendError:\n"
            "        print('started' if ti.lang.impl.get_runtime().prog is not None else 'none')\n")
    out = ran(code).stdout.split()
    if out[-1] == "present":
        pytest.skip("this machine has a CUDA driver")
    assert out[-1] == "none", out


def test_auto_falls_back_to_cpu_without_gpu():
    code = "from gg_taichi import backend; print(backend.init('auto').arch)"
    out = ran(code).stdout
    assert out.strip().splitlines()[-1] in ("cpu", "cuda", "vulkan", "metal")


@pytest.mark.slow
def test_f32_engine_runs_in_its_own_process():
    """precision f32 on request: the engine compiles and keeps spheres apart."""
    code = """
import numpy as np
from gg_taichi import backend
backend.init("cpu", "f32")
from gg_taichi.engine import EDMD, Box, ConstantRestitution
eng = EDMD(Box(200, 23.4), ConstantRestitution(0.9), replicas=2)
eng.initialize(1.0, "random", seed=1)
eng.advance(20.0)
s = eng.snapshot(20.0)
x = s.position[0]
d = x[:, None] - x[None]
d -= 23.4 * np.round(d / 23.4)
r = np.sqrt((d**2).sum(-1)) + np.eye(len(x)) * 99
print("RESULT", eng.st.pos.dtype, int(s.n_collisions.min()), float(r.min()))
"""
    out = ran(code).stdout
    line = [l for l in out.splitlines() if l.startswith("RESULT")][0].split()
    assert line[1] == "f32"
    assert int(line[2]) > 500
    assert float(line[3]) > 2.0 * (1 - 1e-5)  # f32 round-off at contact


@pytest.mark.slow
def test_auto_falls_back_past_a_gpu_that_cannot_run_the_engine():
    """A GPU backend that starts but fails the caller's probe (its first compile) is left
    with one stderr line naming it and why; the CPU runs.  An explicit arch: BackendError."""
    code = ("from gg_taichi import backend\n"
            "def probe():\n    raise RuntimeError('no kernel for you')\n"
            "print('ARCH', backend.init('auto', 'f32', probe=probe).arch)\n")
    out = ran(code)
    assert out.stdout.strip().splitlines()[-1] == "ARCH cpu"
    gpu_lines = [l for l in out.stderr.splitlines() if "cannot run the engine's kernels" in l]
    assert all("(no kernel for you); trying the next backend" in l for l in gpu_lines)
    assert len(gpu_lines) == len(set(gpu_lines)) <= 3  # one line per GPU backend tried
    code = ("from gg_taichi import backend\n"
            "def probe():\n    raise RuntimeError('no kernel for you')\n"
            "try:\n    backend.init('vulkan', 'f32', probe=probe)\n"
            "except backend.BackendError as e:\n    print('ERR', e)\n")
    out = ran(code).stdout
    last = out.strip().splitlines()[-1]
    assert last.startswith("ERR backend.arch: vulkan"), last
    assert ("cannot run the engine's kernels (no kernel for you)" in last) or ("not available" in last)


@pytest.mark.slow
def test_event_loop_that_does_nothing_is_a_backend_failure_not_a_collapse():
    """A launch that leaves replicas unfinished without popping its chunk of events (a
    broken kernel or a driver's silent loop cut-off) raises EventLoopFailure, exit 2."""
    from gg_taichi.engine import EDMD, Box, CollapseError, ConstantRestitution
    from gg_taichi.engine.edmd import EventLoopFailure

    eng = EDMD(Box(64, 16.0), ConstantRestitution(0.8), replicas=2)
    eng.initialize(1.0, "random", seed=1)
    eng.advance(0.5)
    real = eng._advance

    def broken(t_stop, max_events):  # what lavapipe did: nothing, and no error
        eng.popped.fill(0)
        eng.done.fill(0)
        return eng.R

    eng._advance = broken
    with pytest.raises(EventLoopFailure, match="processed no events at all") as exc:
        eng.advance(5.0)
    assert isinstance(exc.value, backend.BackendError) and not isinstance(exc.value, CollapseError)

    def cut_off(t_stop, max_events):  # a loop cut short after 7 events
        n = real(t_stop, 7)
        return n if n == 0 else n

    eng._advance = lambda t_stop, max_events: cut_off(t_stop, max_events)
    with pytest.raises(EventLoopFailure, match="stopped after 7 of 100 events"):
        eng.advance(50.0, chunk_events=100)


def test_f64_probe_and_loop_cap_on_the_cpu():
    info = backend.current()
    assert backend._supports_f64("cpu") and info.loop_limit is None
    assert not backend._supports_f64("metal")


def test_the_cpu_compiles_without_taichis_cfg_pass_unless_the_environment_asks():
    """backend.COMPILE_OPTIONS: CPU kernels skip Taichi's CFG pass (two thirds of the event loop's cold compile,
    the same code after LLVM's O3: docs/performance.md); a TI_CFG_OPTIMIZATION of the caller's wins, as Taichi's
    own variables do, and an empty one is unset (Taichi's reading)."""
    from gg_taichi.backend import ti

    assert backend.COMPILE_OPTIONS["cpu"] == {"cfg_optimization": False}
    if not os.environ.get("TI_CFG_OPTIMIZATION"):
        assert ti.lang.impl.current_cfg().cfg_optimization is False
    code = ("from gg_taichi import backend; backend.init('cpu'); "
            "print(backend.ti.lang.impl.current_cfg().cfg_optimization)")
    for env_value, want in (("1", "True"), ("0", "False"), ("", "False")):
        out = ran(code, env=dict(os.environ, TI_CFG_OPTIMIZATION=env_value)).stdout.split()
        assert out[-1] == want, (env_value, out)


def test_the_suite_compiles_into_its_own_offline_cache():
    """tests/conftest.py: the session's Taichi and every child it starts use the suite's cache, not the user's
    (two versions of the suite's ~1700 kernels fill Taichi's 100 MiB default), unless the caller chose one."""
    import conftest
    from gg_taichi.backend import ti

    assert ti.lang.impl.current_cfg().offline_cache_file_path == os.environ["TI_OFFLINE_CACHE_FILE_PATH"]
    assert conftest.SUITE_CACHE.endswith(os.path.join("gg_taichi", "test-ticache"))
    code = "import os; print(os.environ['TI_OFFLINE_CACHE_FILE_PATH'])"
    out = ran(code, timeout=60).stdout
    assert out.split() == [os.environ["TI_OFFLINE_CACHE_FILE_PATH"]]
