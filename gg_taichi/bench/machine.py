"""Facts of the machine a bench runs on: the CPU's model, and the card's speed at this moment (these machines'
speed drifts by a third within an hour, and the model changes between weeks: figures compare side by side only);
and how a bench times a whole ``gg-taichi`` command on it (:func:`timed_cli`)."""

import os
import platform
import resource
import statistics
import subprocess
import sys
import time

#: seconds one timed command may take before its bench case fails (a hung child must not hang the bench)
CHILD_TIMEOUT_S = 1800


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``, as ``lscpu`` prints it), else the platform's
    processor string, else "unknown": timings are only comparable on the same model."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and value.strip():
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


#: the card's speed: a fixed pure-Python loop (one core, no library), timed in a fresh process
CARD_SPEED_LOOP = "s = 0\nfor i in range(2_000_000):\n    s += i * i"


def card_speed(rounds: int = 3) -> float:
    """Median seconds of :data:`CARD_SPEED_LOOP` over ``rounds`` fresh processes (the interpreter's start left
    out). These machines' speed drifts by a third within an hour; two benches' figures compare only where this
    agrees, and a bench whose start and end differ ran through a change."""
    code = ("import time\nt = time.perf_counter()\n" + CARD_SPEED_LOOP + "\nprint(time.perf_counter() - t)")
    times = []
    for _ in range(rounds):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600)
        times.append(float(out.stdout.strip()))
    return statistics.median(times)


def timed_cli(args, case: str, what: str, env: dict | None = None) -> tuple[float, float]:
    """``gg-taichi ARGS`` in a fresh process (``env``: extra environment): (wall s, CPU s of it and its children).
    RuntimeError naming bench case ``case`` and ``what`` ran on a non-zero exit (with the end of its stderr) or
    past :data:`CHILD_TIMEOUT_S`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        out = subprocess.run([sys.executable, "-m", "gg_taichi.cli", *map(str, args)], capture_output=True,
                             text=True, check=False, timeout=CHILD_TIMEOUT_S, stdin=subprocess.DEVNULL,
                             env=None if env is None else {**os.environ, **env})
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError(f"bench case {case}: {what} took more than {CHILD_TIMEOUT_S} s") from exc
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"bench case {case}: {what} failed (exit {out.returncode}):\n{out.stderr[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
