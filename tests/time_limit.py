"""A time limit on each phase (setup, call, teardown) of every test: one still running after
GG_TAICHI_TEST_LIMIT seconds (default :data:`LIMIT_S`; 0: none) is taken for hung and fails with where it
was, and the session goes on to end with its summary. Without it, one hang uses up CI's 90 minutes and
shows nothing (2026-12-21: a report's orphaned figure workers held a test's pipes open for 85 minutes).

A pytest plugin: ``conftest.py`` takes its hooks, and ``pytest -p time_limit`` (this folder on the path)
loads it elsewhere. The limit is the process's real-time timer; its SIGALRM handler raises :class:`Hung`
in the main thread (Linux gives a process's signal to its main thread unless that one blocks it or has one
pending), which interrupts a wait on a child process, a pipe or a lock. A call that does not return to
Python (a Taichi kernel, a C library) is interrupted when it returns."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
import traceback
from contextlib import contextmanager

import pytest

#: seconds a test phase may run: well above the slowest (a wait for a background job, ~2 min on 2 cores), well
#: below CI's 90 minutes
LIMIT_S = 1200.0


class Hung(BaseException):
    """A test phase over its time limit (a BaseException: no ``except Exception`` of the code under test
    takes it for its own error)."""


def limit_s() -> float:
    """The seconds of GG_TAICHI_TEST_LIMIT (unset or empty: :data:`LIMIT_S`); ValueError if not a number."""
    text = os.environ.get("GG_TAICHI_TEST_LIMIT", "").strip()
    return float(text) if text else LIMIT_S


def pytest_configure(config):
    """A GG_TAICHI_TEST_LIMIT that is not a number stops the session before any test, in one line; so does -O
    (PYTHONOPTIMIZE), which removes the plain asserts of the helpers the tests run (tests/backend_checks.py and
    the jobs' helpers), so that their checks would pass whatever they see."""
    if sys.flags.optimize:
        raise pytest.UsageError("python -O (PYTHONOPTIMIZE) removes the asserts of the suite's helper checks; "
                                "run the tests without it")
    try:
        limit_s()
    except ValueError:
        raise pytest.UsageError(f"GG_TAICHI_TEST_LIMIT={os.environ['GG_TAICHI_TEST_LIMIT']!r}: not a number of "
                                "seconds; give seconds (0: no limit) or unset it") from None


#: (what, seconds) of the phase under a limit, or None; the handler raises only while one is
_phase: tuple[str, float] | None = None


def _on_alarm(signum, frame):
    if _phase is not None:  # an alarm on its way as the phase ended finds none: ignored
        what, seconds = _phase
        where = "".join(traceback.format_stack(frame, limit=8))
        raise Hung(f"{what}: still running after {seconds:g} s, taken for hung (GG_TAICHI_TEST_LIMIT); "
                   f"it was at:\n{where}")


@contextmanager
def limited(what: str, seconds: float):
    """Raise :class:`Hung` in the code run inside if it still runs after ``seconds``. No limit where
    ``seconds`` <= 0, off the main thread (only it runs signal handlers) or without SIGALRM. Inside another
    limit that ends first, that one holds; inside a longer one, the outer one goes on afterwards with the
    time it has left. A test that arms SIGALRM or the real-time timer itself turns the limit off. The
    handler stays once set (SIGALRM is this module's), so that a late alarm never meets the default action,
    which ends the process."""
    global _phase
    if seconds <= 0 or threading.current_thread() is not threading.main_thread() or not hasattr(signal, "SIGALRM"):
        yield
        return
    if signal.getsignal(signal.SIGALRM) is not _on_alarm:
        signal.signal(signal.SIGALRM, _on_alarm)
    outer, start = _phase, time.monotonic()
    outer_left = signal.getitimer(signal.ITIMER_REAL)[0] if outer is not None else 0.0
    if 0 < outer_left <= seconds:  # inside a limit that ends first: that one holds
        yield
        return
    _phase = (what, seconds)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        _phase = None  # first: an alarm already on its way finds no phase
        signal.setitimer(signal.ITIMER_REAL, 0)
        _phase = outer
        if outer_left > 0:  # a limit inside another: the outer one's time goes on
            signal.setitimer(signal.ITIMER_REAL, max(outer_left - (time.monotonic() - start), 1e-3))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item):
    with limited(f"{item.nodeid} (setup)", limit_s()):
        return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    with limited(f"{item.nodeid} (call)", limit_s()):
        return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item, nextitem):
    with limited(f"{item.nodeid} (teardown)", limit_s()):
        return (yield)
