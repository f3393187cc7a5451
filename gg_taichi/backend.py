"""The one module that talks to Taichi's runtime.

Everything else imports ``ti`` from here, so that a maintained fork of Taichi
can replace 1.7.4 by changing this file alone.  Importing it starts nothing:
:func:`init` is the single explicit initialisation (HOOMD-style auto-select:
``arch="auto"`` takes a GPU when one with the needed precision exists and runs
the engine's kernels, else the CPU, and says which).

SPIR-V backends (Vulkan, Metal) are asked, not Taichi's extension table: a tiny
f64 kernel shows whether the device has real 64-bit floats, and a long loop
whether the driver caps the loop iterations of an invocation (Mesa's lavapipe
ends every loop after 65535 iterations in all, silently).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

from . import taichi_frontend

taichi_frontend.install_before_import()  # Taichi's own decorations get the fast class-body question too
try:
    import taichi as ti  # noqa: E402  (after the hook above)
finally:
    taichi_frontend.remove_import_hook()  # used or not: it serves this one import

# Taichi's frontend without its repeated work (the same IR, half the AST transform's time), in place before the
# engine's modules decorate their kernels: this installs Python memos only and starts no runtime
taichi_frontend.install()

__all__ = ["ti", "init", "current", "generation", "shutdown", "BackendError", "BackendInfo", "ARCHES", "advise_huge_pages"]

ARCHES = ("auto", "cpu", "cuda", "vulkan", "metal")

#: Taichi compile options beside its defaults, per arch; a ``TI_<OPTION>`` in the environment wins over an
#: entry (Taichi reads those itself). On the CPU, Taichi's CFG pass (store-to-load forwarding and dead-store
#: elimination over a kernel's whole control-flow graph, in every simplify round) was two thirds of the event
#: loop's cold compile, and LLVM's O3 after it makes nearly the same code without it (the event loop: 84
#: loads against 80, the same stores) at the same speed, with every dataset's bits the same
#: (docs/performance.md, "Taichi's CFG pass"). GPUs keep Taichi's default: not measured there.
COMPILE_OPTIONS = {"cpu": {"cfg_optimization": False}}


class BackendError(RuntimeError):
    """A backend that cannot serve the request (unknown arch, no f64, ...)."""


@dataclass(frozen=True)
class BackendInfo:
    """What :func:`init` actually started."""

    arch: str  #: "cpu", "cuda", "vulkan" or "metal"
    precision: str  #: "f64" or "f32"
    threads: int | None  #: CPU threads (None: Taichi's default)
    taichi_version: str
    #: loop iterations one invocation may run in all before the driver ends its loops
    #: (lavapipe: 65535); None: no cap.  Engines split their work to stay below it.
    loop_limit: int | None = None

    @property
    def fp(self):
        return ti.f64 if self.precision == "f64" else ti.f32


_current: BackendInfo | None = None
#: backends started in this process: fields and compiled kernels live only as long as theirs
_generation = 0


def _arch_obj(name: str):
    return {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan, "metal": ti.metal}[name]


def _supports_f64(arch_name: str) -> bool:
    """Real 64-bit floats on the running backend (Taichi started with default_fp f64).

    CPU and CUDA have them; Metal never.  Vulkan: Taichi's static table says no even
    where the device has shaderFloat64, so the device is asked: (1 + 1e-12) - 1 in two
    kernels (no compile-time folding) is 1.000088900582341e-12 in f64, 0 in f32.
    """
    if arch_name in ("cpu", "cuda"):
        return True
    if arch_name == "metal":
        return False
    import numpy as np

    try:
        a = ti.field(ti.f64, shape=2)
        b = ti.field(ti.f64, shape=2)

        @ti.kernel
        def add():
            for k in range(2):
                b[k] = a[k] + 1e-12

        @ti.kernel
        def sub():
            for k in range(2):
                b[k] = b[k] - a[k]

        a.from_numpy(np.array([1.0, 1.0]))
        add()
        sub()
        got = b.to_numpy()
    except Exception:  # noqa: BLE001 -- a device without f64 fails to compile or launch it
        return False
    want = (np.float64(1.0) + np.float64(1e-12)) - np.float64(1.0)
    return bool(np.all(got == want))


def _loop_limit(arch_name: str) -> int | None:
    """The loop iterations an invocation of this backend may run before its loops are cut
    (lavapipe: 65535, with no error); None when a loop of 2^17 iterations completes."""
    if arch_name in ("cpu", "cuda"):
        return None
    n = 1 << 17
    out = ti.field(ti.i32, shape=1)

    @ti.kernel
    def count():  # no annotated argument: this module's annotations are strings
        for k in range(1):
            c = 0
            for _ in range(n):
                c += 1
            out[k] = c

    count()
    got = int(out.to_numpy()[0])
    return None if got >= n else got


def _park() -> None:
    """After a backend that started but cannot serve (Taichi fell back to the CPU, no f64, the probe failed),
    for an explicit arch: Taichi left running a bare CPU program, not reset. A process that exits after
    ``ti.reset()`` with no program started again crashes in Taichi 1.7.4's teardown (SIGSEGV, SIGBUS or a
    corrupted heap: 4 of 30 plain ``ti.init(); ti.reset()`` runs here, 8 of 60 ``backend.init('cuda')`` on
    this machine without CUDA before :func:`_driver_present`), which turned the one-line error of an
    unavailable backend into exit 139. A later :func:`init` replaces the parked program (``ti.init`` resets it)."""
    try:
        ti.init(arch=ti.cpu, log_level=ti.ERROR)
        ti.sync()
    except Exception:  # noqa: BLE001 -- the error being reported matters more than a safe exit
        pass


def _driver_present(arch_name: str) -> bool:
    """Whether Taichi finds the GPU arch's driver (libcuda, the Vulkan loader, Metal) before anything
    starts: an absent one is then not started at all (``ti.init`` would fall back to a CPU program that must
    be reset, see :func:`_park`). Taichi's warning about a missing library is not the user's line."""
    if arch_name == "cpu":
        return True
    from taichi.lang.misc import is_arch_supported

    ti.set_logging_level(ti.ERROR)
    return bool(is_arch_supported(_arch_obj(arch_name)))


def _try_init(arch_name: str, precision: str, threads: int | None, quiet: bool) -> bool:
    """Start Taichi on ``arch_name``; False if that arch is not available here."""
    kwargs = dict(
        arch=_arch_obj(arch_name),
        default_fp=ti.f64 if precision == "f64" else ti.f32,
        default_ip=ti.i32,
        offline_cache=True,
        log_level=ti.ERROR if quiet else ti.WARN,
        random_seed=0,
    )
    if threads is not None and arch_name == "cpu":
        kwargs["cpu_max_num_threads"] = int(threads)
    for option, value in COMPILE_OPTIONS.get(arch_name, {}).items():
        if not os.environ.get(f"TI_{option.upper()}"):  # as Taichi reads it: empty is unset
            kwargs[option] = value
    ti.init(**kwargs)
    actual = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    if actual in ("x64", "arm64"):
        actual = "cpu"
    return actual == arch_name  # False: Taichi silently fell back to the CPU


def init(arch: str = "cpu", precision: str = "f64", threads: int | None = None,
         quiet: bool = True, probe=None) -> BackendInfo:
    """Initialise Taichi once for this process and return what was started.

    arch: one of :data:`ARCHES`. ``auto`` tries cuda, vulkan, metal (in that
      order, only those with the precision asked) and falls back to the CPU.
    precision: ``"f64"`` (default) or ``"f32"``; ``f64`` on a backend without
      64-bit floats raises :class:`BackendError` (never a silent downgrade).
    threads: CPU worker threads (``cpu_max_num_threads``); None = all cores.
    probe: a callable run on a GPU backend once it has started (the caller's first
      compile: e.g. a tiny engine); an exception from it means the backend cannot run
      the engine's kernels.  ``auto`` then falls back to the next candidate with one
      line on stderr; an explicit arch raises :class:`BackendError`.

    A second call with the same arguments returns the existing backend; with
    different ones it raises, because Taichi fields die with a re-init.
    """
    global _current, _generation
    if arch not in ARCHES:
        raise BackendError(f"backend.arch: unknown arch {arch!r}; use one of {', '.join(ARCHES)}")
    if precision not in ("f64", "f32"):
        raise BackendError(f"backend.precision: {precision!r} is not supported; use f64 or f32")
    if _current is not None:
        want_arch = _current.arch if arch == "auto" else arch
        if (want_arch, precision, threads) != (_current.arch, _current.precision, _current.threads):
            raise BackendError(
                f"Taichi already runs on {_current.arch}/{_current.precision}; "
                "one process serves one backend (start a new process for another)")
        return _current
    threads = threads if threads is not None else _env_threads()
    candidates = ["cuda", "vulkan", "metal", "cpu"] if arch == "auto" else [arch]
    for name in candidates:
        if not _driver_present(name):
            if arch != "auto":
                raise BackendError(
                    f"backend.arch: {name} is not available on this machine; use arch: cpu or auto")
            continue
        try:
            started = _try_init(name, precision, threads, quiet)
        except Exception as exc:  # noqa: BLE001 -- a driver that fails to start is "not available"
            started = False
            if arch != "auto":
                _park()
                raise BackendError(f"backend.arch: {name} failed to start ({_first_line(exc)}); "
                                   "use arch: cpu or auto") from None
        if not started:
            if arch != "auto":
                _park()
                raise BackendError(
                    f"backend.arch: {name} is not available on this machine; use arch: cpu or auto")
            ti.reset()  # the next candidate's ti.init starts a program again
            continue
        if precision == "f64" and not _supports_f64(name):
            if arch != "auto":
                _park()
                raise BackendError(
                    f"backend.precision: {name} has no 64-bit floats here; use precision: f32 or arch: cpu")
            ti.reset()
            continue
        _current = BackendInfo(name, precision, threads, ".".join(map(str, ti.__version__)), _loop_limit(name))
        _generation += 1
        if probe is not None and name != "cpu":
            try:
                probe()
            except Exception as exc:  # noqa: BLE001 -- any failure of the first compile or run
                _current = None
                why = f"{name} cannot run the engine's kernels ({_first_line(exc)})"
                if arch != "auto":
                    _park()
                    raise BackendError(f"backend.arch: {why}; use arch: cpu or auto") from None
                ti.reset()
                print(f"gg-taichi: backend {why}; trying the next backend", file=sys.stderr)
                continue
        return _current
    raise BackendError("no Taichi backend could start; install a CPU build of taichi")  # pragma: no cover


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:300]


def _env_threads() -> int | None:
    value = os.environ.get("GG_TAICHI_THREADS")
    return int(value) if value else None


def current() -> BackendInfo | None:
    """The backend started by :func:`init`, or None before it."""
    return _current


def shutdown() -> None:
    """Stop Taichi: every field and compiled kernel is gone, and the next :func:`init` (or
    :func:`ensure`) starts afresh.  Only for a caller that holds no Taichi object of its own (the
    command line between specs): a new backend's first fields make the offline cache hit again."""
    global _current
    if _current is not None:
        ti.reset()
        _current = None


def generation() -> int:
    """How many backends this process has started: what was built under an earlier one is gone
    (a Taichi re-init frees every field), so caches of compiled engines key on it."""
    return _generation


def ensure(arch: str = "cpu", precision: str = "f64") -> BackendInfo:
    """The running backend, starting one with these defaults if none runs yet."""
    return _current if _current is not None else init(arch, precision)


_MADV_HUGEPAGE = 14
_MADV_COLLAPSE = 25  # Linux >= 6.1
_HUGE = 2 << 20


def advise_huge_pages(min_bytes: int = 64 << 20) -> int:
    """Back the large anonymous mappings of this process (Taichi's field memory
    pool among them) with 2 MiB transparent huge pages, best effort.

    Random access to 10^6 particles' records misses the TLB on nearly every
    cache miss; with huge pages (``madvise`` mode of THP, the default of most
    kernels) the page walks go (issue 8: 1.17x at N = 10^6).  Changes no value:
    only how memory is mapped.  Linux only; anything else, or a kernel without
    MADV_COLLAPSE, returns 0.  Returns the bytes collapsed.
    """
    import ctypes
    import sys

    if not sys.platform.startswith("linux"):
        return 0
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
        with open("/proc/self/maps") as f:
            maps = f.read().splitlines()
    except (OSError, AttributeError):
        return 0
    done = 0
    for line in maps:
        parts = line.split()
        if len(parts) > 5 or not parts[1].startswith("rw"):
            continue  # file-backed or named ([heap], [stack]) or read-only
        lo, hi = (int(x, 16) for x in parts[0].split("-"))
        lo, hi = (lo + _HUGE - 1) & ~(_HUGE - 1), hi & ~(_HUGE - 1)
        if hi - lo < min_bytes:
            continue
        libc.madvise(lo, hi - lo, _MADV_HUGEPAGE)
        if libc.madvise(lo, hi - lo, _MADV_COLLAPSE) == 0:
            done += hi - lo
    return done
