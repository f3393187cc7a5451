"""Work done in forked child processes while the report goes on: where forking is safe (:func:`may_fork`), a
dataset's checks run in one child (:class:`Forked`) and its figures in a pool (:mod:`.plotting`), each child
seeing the dataset already read into memory (:func:`load_in_memory`). Results come back by pickle; where
forking is not safe the same calls run in-process, with the same results.

Why: on 2 cores a report's CPU is about a third imports (NumPy, the specs, matplotlib for the figures) and
half drawing. A child forked before matplotlib is imported runs the checks while this process imports
matplotlib, which the figure workers then inherit."""

import contextlib
import gc
import multiprocessing
import os
import signal
import sys

#: variables larger than this stay on disk when work is forked (no check or figure reads one: the
#: uniform-grid positions of the TAMSD history)
DATA_IN_MEMORY_MAX_BYTES = 256 << 20


def processes() -> int:
    """How many processes a report may work in: 1 (no fork) in a process that runs Taichi (its runtime
    threads) or where the OS has no fork; else GG_TAICHI_REPORT_WORKERS, or the machine's cores."""
    if "taichi" in sys.modules or not hasattr(os, "fork"):
        return 1
    want = os.environ.get("GG_TAICHI_REPORT_WORKERS")
    return max(1, int(want) if want else (os.cpu_count() or 1))


def may_fork() -> bool:
    """Whether children may be forked (:func:`processes` > 1)."""
    return processes() > 1


def load_in_memory(ds) -> None:
    """Read ``ds``'s variables (up to :data:`DATA_IN_MEMORY_MAX_BYTES` each) into memory, in place: a forked
    child must not read through the parent's open netCDF file."""
    if ds is None:
        return
    for var in ds.variables.values():
        if var.nbytes <= DATA_IN_MEMORY_MAX_BYTES:
            var.load()


@contextlib.contextmanager
def frozen_heap():
    """Fork inside this block: every object that exists when it opens is left out of the garbage collector's passes
    in the children (``gc.freeze``), and back in this process's when it closes (``gc.unfreeze``).

    Why: a child's first full collection walks every object it inherited (matplotlib, NumPy, the specs: ~90 000)
    and writes each one's collector header, so the pages holding them are copied from the parent. In a report's
    figure workers that was ~0.1 s of CPU a full pass, plus the copied pages; frozen, a pass sees only what the child
    made. Nothing is collected differently where it matters: the children end with the report, and this process
    gets its objects back at once (a test session or a notebook that reports keeps collecting them)."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def end_with_parent(parent: int) -> None:
    """In a forked child: SIGKILL to this process when ``parent`` (its pid) ends, by Linux's PR_SET_PDEATHSIG, so
    that a report killed while it works leaves no child behind (a pool's worker would wait on its queue
    forever, holding the report's stdout and stderr); a child whose parent has already ended leaves at once.
    The signal comes when the thread that forked the child ends: the report forks from its main thread.
    Elsewhere than on Linux, nothing."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # no prctl: the parent still ends its children itself
        return
    if os.getppid() != parent:
        os._exit(1)


def _child(fn, conn, parent: int) -> None:
    end_with_parent(parent)
    try:
        out = ("ok", fn())
    except BaseException as exc:  # re-raised by the parent
        out = ("error", exc)
    conn.send(out)
    conn.close()


class Forked:
    """``fn()`` computed in a forked child while the caller goes on, its result (or exception) returned by
    :meth:`result`; computed there, in-process, when ``fork`` is False or the child died without answering.
    The child is a bare fork (no pool and no thread in this process), so later forks copy no live thread."""

    def __init__(self, fn, fork: bool):
        self._fn, self._proc, self._conn, self._done = fn, None, None, None
        if fork:
            ctx = multiprocessing.get_context("fork")
            recv, send = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_child, args=(fn, send, os.getpid()), daemon=True)
            with frozen_heap():
                self._proc.start()
            send.close()
            self._conn = recv

    def result(self):
        if self._done is not None:
            return self._done[0]
        if self._proc is None:
            self._done = (self._fn(),)
            return self._done[0]
        try:
            status, value = self._conn.recv()
        except EOFError:  # the child was killed or could not pickle its answer: the same call, here
            status, value = "ok", self._fn()
        finally:
            self._conn.close()
            self._proc.join()
            self._proc = None
        if status == "error":
            raise value
        self._done = (value,)
        return value

    def cancel(self) -> None:
        """Stop the child (the caller failed before asking for the result)."""
        if self._proc is not None:
            self._proc.kill()
            self._proc.join()
            self._conn.close()
            self._proc = None
