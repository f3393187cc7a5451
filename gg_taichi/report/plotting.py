"""Drawing: matplotlib set up for files (Agg), the PNG encoding of a figure (theory lines on top, light
log ticks, plain-text log tick labels), error bars of replica means, and :func:`start`, which draws a list of
figure calls in forked workers where that is safe, while the caller computes the checks."""

import base64
import functools
import io
import math
import multiprocessing
import re
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..analysis.resampling import mean_sem
from .forked import load_in_memory, processes

DPI = 100


def pyplot():
    """pyplot on the Agg backend, imported on first use (the report itself draws without it:
    :func:`new_figure`); a user's own backend is not switched at import."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _import_matplotlib() -> None:
    """What drawing a figure needs, without pyplot (its figure manager and the style library it reads at import,
    ~0.1-0.2 s): matplotlib loads on first use, so a report of a bench JSON or a test that draws nothing does
    not pay for it."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401
    import matplotlib.image  # noqa: F401


def new_figure(*args, figsize=None, **kwargs):
    """``(figure, axes)`` like ``pyplot.subplots``, on an Agg canvas of its own: no pyplot, no figure manager
    (nothing to close), and the user's backend is never switched."""
    _import_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(*args, **kwargs)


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


#: superscripts of a decade's exponent (U+2070-207B; DejaVu Sans, matplotlib's font, has them)
_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")
#: matplotlib's log tick labels: ``$\mathdefault{[-][c\times]10^{e}}$``
_MATHTEXT_LOG_LABEL = re.compile(r"\$\\mathdefault\{(-?)(?:([0-9.]+)\\times)?([0-9.]+)\^\{(-?[0-9]+)\}\}\$")


def plain_log_label(label: str) -> str:
    """``$\\mathdefault{6\\times10^{-2}}$`` as ``6×10⁻²``: the same label in plain text, which matplotlib
    lays out without mathtext (whose pyparsing grammar parsed each tick label anew, at every size and on every
    draw: about half a report's drawing time). Any other label is returned unchanged."""
    m = _MATHTEXT_LOG_LABEL.fullmatch(label)
    if m is None:
        return label
    sign, coeff, base, exponent = m.groups()
    return ("\u2212" if sign else "") + (f"{coeff}\u00d7" if coeff else "") + base + exponent.translate(_SUPERSCRIPT)


@functools.cache
def _plain_log_formatter():
    """matplotlib's log-axis formatter, its labels in plain text (a class made on first use: matplotlib loads
    lazily)."""
    from matplotlib import ticker

    class PlainLogFormatter(ticker.LogFormatterSciNotation):
        def __call__(self, x, pos=None):
            return plain_log_label(super().__call__(x, pos))

    return PlainLogFormatter


def _plain_log_labels(fig) -> None:
    """Log axes' tick labels in plain text (:func:`plain_log_label`), the same ticks and the same numbers."""
    from matplotlib import ticker

    plain = _plain_log_formatter()
    for ax in fig.get_axes():
        for axis in (ax.xaxis, ax.yaxis):
            for get, put in ((axis.get_major_formatter, axis.set_major_formatter),
                             (axis.get_minor_formatter, axis.set_minor_formatter)):
                f = get()
                if type(f) is ticker.LogFormatterSciNotation:  # matplotlib's default on a log axis
                    put(plain(f._base, labelOnlyBase=f.labelOnlyBase,
                                          minor_thresholds=f.minor_thresholds, linthresh=f._linthresh))


@functools.cache
def _mathtext_parser():
    """One mathtext parser for every figure of the process: a renderer's own parser caches its parses, so each
    figure (a new renderer) parsed its labels anew (~5-10 ms a label)."""
    from matplotlib.mathtext import MathTextParser

    return MathTextParser("path")  # the kind RendererAgg makes


#: inches of canvas added around a figure before it is drawn, so that labels and legends reaching past the
#: figure's edge are drawn (``bbox_inches="tight"`` shows them) and the cut to the ink keeps them
MARGIN_INCHES = 1.0


def _add_margin(fig, margin: float) -> bool:
    """Grow the canvas by ``margin`` inches on every side, the axes keeping their size and their place relative
    to one another (the subplot parameters rescaled); False, the figure unchanged, if an axes is not on the
    figure's grid (its place is a figure fraction that would move)."""
    axes = fig.get_axes()
    if not all(ax.get_subplotspec() is not None or ax.get_axes_locator() is not None for ax in axes):
        return False
    w, h = fig.get_size_inches()
    p = fig.subplotpars
    fig.set_size_inches(w + 2 * margin, h + 2 * margin)
    fig.subplots_adjust(left=(p.left * w + margin) / (w + 2 * margin), right=(p.right * w + margin) / (w + 2 * margin),
                        bottom=(p.bottom * h + margin) / (h + 2 * margin), top=(p.top * h + margin) / (h + 2 * margin))
    return True


def _placed_outside(fig, renderer) -> bool:
    """Whether a legend, title, axis label or text of the drawn figure lies (in part) outside its canvas: one
    drawn wholly past the margin leaves no ink to find. Tick labels sit beside their axes, inside the margin
    (or their ink touches the edge, which :func:`ink_box` sees)."""
    artists = list(fig.legends) + list(fig.texts)
    for ax in fig.get_axes():
        artists += [ax.get_legend(), ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label,
                    *ax.texts]
    w, h = fig.canvas.get_width_height(physical=True)
    for a in artists:
        if a is None or not a.get_visible() or (hasattr(a, "get_text") and not a.get_text()):
            continue
        box = a.get_window_extent(renderer)
        if box.x0 < 0 or box.y0 < 0 or box.x1 > w or box.y1 > h:
            return True
    return False


def ink_box(rgba: np.ndarray, pad: int) -> tuple[int, int, int, int] | None:
    """The rows and columns ``(top, bottom, left, right)`` of a drawn buffer (rows from the top) that hold its
    ink -- every pixel unlike the corner's, the figure's background -- padded by ``pad`` pixels where the
    buffer has them; None if ink touches the buffer's edge (an artist reaching past it: cut) or there is none.
    matplotlib's own tight box (``get_tightbbox``) measures every artist again, a fifth of a figure's time."""
    ink = np.any(rgba != rgba[0, 0], axis=2)
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    if not len(rows):
        return None
    h, w = ink.shape
    top, bottom, left, right = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    if top == 0 or left == 0 or bottom == h or right == w:
        return None
    return max(0, top - pad), min(h, bottom + pad), max(0, left - pad), min(w, right + pad)


def png(fig) -> str:
    """The figure as base64 PNG, cut to its ink like ``bbox_inches="tight"`` but drawn once: on a canvas grown by
    :data:`MARGIN_INCHES` (so that labels and legends past the figure's edge are drawn), then cut to
    :func:`ink_box` padded by ``savefig.pad_inches`` (``savefig``'s tight box costs a second, layout-only
    drawing, a quarter of a report's figure time); a figure whose ink reaches past the margin is saved by
    ``savefig``'s tight box."""
    from matplotlib import image, rcParams
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    _theory_on_top(fig)
    _light_log_ticks(fig)
    _plain_log_labels(fig)
    fig.set_dpi(DPI)
    if not _add_margin(fig, MARGIN_INCHES):
        return _saved_tight(fig)
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    renderer = canvas.get_renderer()
    renderer.mathtext_parser = _mathtext_parser()
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    box = ink_box(rgba, round(rcParams["savefig.pad_inches"] * DPI))
    if box is None or _placed_outside(fig, renderer):
        return _saved_tight(fig)
    top, bottom, left, right = box
    buf = io.BytesIO()
    image.imsave(buf, rgba[top:bottom, left:right], format="png", dpi=DPI)
    _close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _saved_tight(fig) -> str:
    """matplotlib's own tight PNG (two drawings)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    _close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _close(fig) -> None:
    """Let pyplot forget a figure it made (one of :func:`new_figure`'s has no manager: nothing to do)."""
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close(fig)  # a figure pyplot does not manage is left as it is


def errorbar(ax, x, rows, fmt="o", **kw):
    mean, sem = mean_sem(rows)
    ok = np.isfinite(mean) & (x > 0)
    ax.errorbar(x[ok], mean[ok], None if not np.isfinite(sem[ok]).any() else np.nan_to_num(sem[ok]),
                fmt=fmt, ms=3, capsize=0, **kw)
    return mean, sem


#: the figure calls a forked worker runs (set just before the pool forks; children inherit it)
_PLAN: list = []


def _draw(i):
    return _PLAN[i]()


def _workers(n_figures: int) -> int:
    """Processes to draw with: matplotlib's drawing is most of a report's time and each figure is independent.
    Forked workers, as many as :func:`.forked.processes` allows, and only for 3 figures or more."""
    return 1 if n_figures < 3 else min(processes(), n_figures)


class Drawing:
    """Figure calls started by :func:`start`: drawing in forked workers while the caller goes on (the checks),
    or, in-process, when :meth:`result` asks for them."""

    def __init__(self, plan, pool=None, futures=None):
        self._plan, self._pool, self._futures = plan, pool, futures
        self._added = []  # (position in the plan's order, the call or its future)

    def __len__(self) -> int:
        """The calls of the plan (the added ones not counted)."""
        return len(self._plan)

    def add(self, at: int, fn, *args) -> None:
        """One more figure, ``fn(*args)``, placed before the plan's call ``at`` in :meth:`result`: a figure that
        needs what the caller computes after the workers forked (the HCS monitor). ``fn`` is a module-level
        function and ``args`` are picklable: a worker gets them by pickle, not by the fork."""
        call = self._pool.submit(fn, *args) if self._pool is not None else functools.partial(fn, *args)
        self._added.append((at, call))

    def cancel(self) -> None:
        """Drop the figures not yet drawn and let the workers go (the caller failed before asking for them)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

    def result(self) -> list[tuple]:
        """The figures of the plan, in its order (calls returning None left out, lists spliced in)."""
        calls = list(self._plan if self._pool is None else self._futures)
        # later positions (and, at one position, later additions) first: the indices still to insert at hold
        for _, (at, call) in sorted(enumerate(self._added), key=lambda e: (e[1][0], e[0]), reverse=True):
            calls.insert(at, call)
        if self._pool is None:
            results = [f() for f in calls]
        else:
            try:
                results = [f.result() for f in calls]
            finally:
                self._pool.shutdown()
        out = []
        for r in results:
            if r is None:
                continue
            out += r if isinstance(r, list) else [r]
        return out


def start(plan, ds=None) -> Drawing:
    """Start the calls of ``plan`` (the same PNG bytes however they are drawn): in forked workers when
    :func:`_workers` allows, each call its own task so that the workers share them out; ``ds``'s variables are
    read into memory first, so that no child reads the file behind it. The children are forked here, before
    the caller starts any thread."""
    global _PLAN
    n = _workers(len(plan))
    if n == 1:
        return Drawing(plan)
    load_in_memory(ds)  # the children must not read the parent's open netCDF file
    _import_matplotlib()  # once, here, for every worker (~0.5-1 s of CPU apiece)
    _mathtext_parser().parse("$x$")  # mathtext's grammar and fonts (~0.1 s a process), once for every worker
    _PLAN = plan
    try:
        pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("fork"))
        futures = [pool.submit(_draw, i) for i in range(len(plan))]  # the first submit forks every worker
    finally:
        _PLAN = []
    return Drawing(plan, pool, futures)

