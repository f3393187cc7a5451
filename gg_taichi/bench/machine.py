"""Facts of the machine a bench runs on: the CPU's model, and the card's speed at this moment (these machines'
speed drifts by a third within an hour, and the model changes between weeks: figures compare side by side only)."""

import platform
import statistics
import subprocess
import sys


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
