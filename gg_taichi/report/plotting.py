"""Drawing: matplotlib set up for files (Agg), the PNG encoding of a figure (theory lines on top, light
log ticks), error bars of replica means, and :func:`render`, which draws a list of figure calls, in
forked workers where that is safe."""

import base64
import io
import math
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..analysis.resampling import mean_sem

DPI = 100


def pyplot():
    """pyplot on the Agg backend, imported on first use: a report of a bench JSON or a test that draws
    nothing does not pay for matplotlib, and a user's own backend is not switched at import."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def new_figure(*args, **kwargs):
    return pyplot().subplots(*args, **kwargs)


def _theory_on_top(fig) -> None:
    """Lines without markers (the theory) above the data points and their error bars."""
    for ax in fig.get_axes():
        for line in ax.get_lines():
            if line.get_marker() in ("None", "", None, " ") and line.get_linestyle() not in ("None", "", " "):
                line.set_zorder(4)


def _light_log_ticks(fig) -> None:
    """No minor ticks on log axes spanning more than 3 decades: they are most of matplotlib's drawing time
    (a Tick and its labels each) and unreadable that dense; the decades keep their labelled major ticks."""
    from matplotlib import ticker

    for ax in fig.get_axes():
        for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            lo, hi = sorted(lim)
            if axis.get_scale() == "log" and lo > 0 and math.log10(hi / lo) > 3:
                axis.set_minor_locator(ticker.NullLocator())


def png(fig) -> str:
    _theory_on_top(fig)
    _light_log_ticks(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    pyplot().close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def errorbar(ax, x, rows, fmt="o", **kw):
    mean, sem = mean_sem(rows)
    ok = np.isfinite(mean) & (x > 0)
    ax.errorbar(x[ok], mean[ok], None if not np.isfinite(sem[ok]).any() else np.nan_to_num(sem[ok]),
                fmt=fmt, ms=3, capsize=0, **kw)
    return mean, sem


#: variables larger than this stay on disk when the figures are drawn in workers (none of them draws one)
FIGURE_DATA_MAX_BYTES = 256 << 20

#: the figure calls a forked worker runs (set just before the pool forks; children inherit it)
_PLAN: list = []


def _draw(i):
    return _PLAN[i]()


def _workers(n_figures: int) -> int:
    """Processes to draw with: matplotlib's drawing is most of a report's time and each figure is independent.
    Forked workers only where forking is safe: never in a process that runs Taichi (its runtime threads), and
    not when GG_TAICHI_REPORT_WORKERS=1 or the machine has one core."""
    if "taichi" in sys.modules or n_figures < 3 or not hasattr(os, "fork"):
        return 1
    want = os.environ.get("GG_TAICHI_REPORT_WORKERS")
    return max(1, min(int(want) if want else (os.cpu_count() or 1), n_figures))


def render(plan, ds=None) -> list[tuple[str, str]]:
    """Make the calls of ``plan`` (in order, the same PNG bytes however they are drawn), in forked workers
    when :func:`_workers` allows; ``ds``'s variables are read into memory first, so that no child reads the
    file behind it."""
    global _PLAN
    n = _workers(len(plan))
    if n > 1:
        if ds is not None:  # the children must not read the parent's open netCDF file: figures' data in memory
            for var in ds.variables.values():
                if var.nbytes <= FIGURE_DATA_MAX_BYTES:
                    var.load()  # in place (uniform-grid positions, which no figure draws, stay on disk)
        _PLAN = plan
        try:
            with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("fork")) as pool:
                results = list(pool.map(_draw, range(len(plan))))
        finally:
            _PLAN = []
    else:
        results = [f() for f in plan]
    out = []
    for r in results:
        if r is None:
            continue
        out += r if isinstance(r, list) else [r]
    return out
