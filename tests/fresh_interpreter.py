"""Code run in a new interpreter, for what it imports: no module of the test process counts there."""

import os
import subprocess
import sys

#: the last lines of a child's code that started Taichi: it ends without the interpreter's teardown, as `gg-taichi`
#: does (``cli``). Taichi 1.7.4's teardown crashes now and then (SIGSEGV) on a busy machine, after ``ti.init``
#: alone: 5 of ~150 exits with a busy loop beside them (plain ``import taichi as ti; ti.init(arch=ti.cpu)``: 1 of
#: ~48), 2026-12-21; with os._exit, 0 of 160. What the child prints or returns is all written before.
WITHOUT_TEARDOWN = "\nimport os as _os, sys as _sys\n_sys.stdout.flush()\n_sys.stderr.flush()\n_os._exit(0)\n"


def ran(code: str, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    """``code`` run in a new interpreter that started Taichi, ending by :data:`WITHOUT_TEARDOWN`: its output as
    text; a non-zero exit raises ``CalledProcessError`` (the test fails)."""
    return subprocess.run([sys.executable, "-c", code + WITHOUT_TEARDOWN], capture_output=True, text=True,
                          check=True, timeout=timeout, env=env)


def exit_without_teardown() -> None:
    """:data:`WITHOUT_TEARDOWN` for a script of the tests' own (``backend_checks.py``): exit 0 now, streams flushed."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)

#: a Python expression: the SciPy modules loaded so far, sorted
SCIPY_LOADED = "sorted(m for m in sys.modules if m.split('.')[0] == 'scipy')"

#: the first lines of a script: a ProcessPoolExecutor's thread 1 s late to end its workers, as on a busy machine
#: (CI's hang of 2026-12-21 needed that lateness: the report's figure workers outlived it)
POOL_THREAD_LATE = ("import time\n"
                    "import concurrent.futures.process as pool_module\n"
                    "late = pool_module._ExecutorManagerThread.join_executor_internals\n"
                    "pool_module._ExecutorManagerThread.join_executor_internals = "
                    "lambda self: (time.sleep(1.0), late(self))\n")


def printed(code: str, timeout: float = 120) -> list[str]:
    """The words ``code`` prints in a new interpreter (``sys`` imported first); its failure fails the test."""
    p = subprocess.run([sys.executable, "-c", "import sys; " + code], capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr
    return p.stdout.split()
