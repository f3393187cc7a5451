"""The progress line of a run: the fraction of simulated time on a log scale, the engine's own rate
(compile and sampling I/O excluded) and a fitted ETA; tqdm on a terminal, plain lines otherwise."""

import math
import sys
import time

import numpy as np

from .. import specs


class Progress:
    """Progress of one run: the fraction of simulated time on a log scale; tqdm on a terminal, plain
    lines otherwise.

    The rate shown is the engine's own (work / seconds in its loop, compile and sampling I/O excluded):
    collisions/s for EDMD, particle-steps/s for the SBM.  The ETA is fitted to the work done so far: a
    straight line through (wall time, log-time fraction) over the latter half of the samples, so a run
    whose cost per decade changes is not extrapolated from its first seconds.
    """

    def __init__(self, spec, enabled: bool):
        self.t_end = spec.sampling.t_end
        self.t_min = specs.t_min(spec)
        self.enabled = enabled
        self.bar = None
        self.last_line = 0.0
        self.t0 = None  # the clock starts at the first sample: the compile is not run time
        self.history = []  # (wall s since the first sample, fraction)
        self.name = spec.name
        self.unit = "particle-steps/s" if spec.model == "sbm" else "collisions/s"
        self.tty = sys.stderr.isatty()

    def compiling(self) -> None:
        if self.enabled:
            print(f"{self.name}: compiling kernels (seconds to tens of seconds the first time on a machine; "
                  "Taichi's offline cache makes later runs start faster)", file=sys.stderr, flush=True)

    def fraction(self, t: float) -> float:
        if t <= self.t_min:
            return 0.0
        return min(1.0, math.log(t / self.t_min) / math.log(self.t_end / self.t_min))

    def eta(self) -> float:
        """Seconds left: (1 - f) over the slope of f against wall time in the latter half of the run so far."""
        pts = self.history[len(self.history) // 2:]
        if len(pts) < 2:
            return float("nan")
        w, f = np.array(pts).T
        if np.ptp(w) <= 0 or np.ptp(f) <= 0:
            return float("nan")
        slope = np.polyfit(w, f, 1)[0]
        return float((1.0 - f[-1]) / slope) if slope > 0 else float("nan")

    def __call__(self, t: float, work: int = 0, loop_s: float = 0.0) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.t0 is None:
            self.t0 = now
        f = self.fraction(t)
        elapsed = now - self.t0
        self.history.append((elapsed, f))
        rate = f"{work / loop_s:.3g} {self.unit}" if loop_s > 0 and work > 0 else f"- {self.unit}"
        eta = self.eta()
        eta_text = f"ETA {eta:.0f} s" if math.isfinite(eta) else "ETA after a few samples"
        if self.tty:
            if self.bar is None:
                from tqdm import tqdm

                self.bar = tqdm(total=1000, desc=self.name, unit="‰", leave=False,
                                bar_format="{desc}: {percentage:3.0f}% (log t) |{bar}| {elapsed} {postfix}")
            self.bar.n = int(1000 * f)
            self.bar.set_postfix_str(f"{rate}, {eta_text}", refresh=False)
            self.bar.refresh()
        elif now - self.last_line > 10.0 or f >= 1.0:
            self.last_line = now
            print(f"{self.name}: t = {t:.4g} ({100 * f:.0f}% of log time), {rate} (engine loop), "
                  f"{elapsed:.0f} s elapsed, {eta_text}", file=sys.stderr, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()
