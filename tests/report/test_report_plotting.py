"""Drawing (report.plotting): log tick labels without mathtext, and figures drawn while the checks run."""

import numpy as np
from fresh_interpreter import POOL_THREAD_LATE

from gg_taichi.report import plotting
from gg_taichi.report.common import Check
from gg_taichi.report.figures import cite, with_findings


def test_plain_log_label_writes_matplotlibs_log_labels_in_plain_text():
    assert plotting.plain_log_label(r"$\mathdefault{10^{3}}$") == "10\u00b3"
    assert plotting.plain_log_label(r"$\mathdefault{10^{-12}}$") == "10\u207b\u00b9\u00b2"
    assert plotting.plain_log_label(r"$\mathdefault{10^{0}}$") == "10\u2070"
    assert plotting.plain_log_label(r"$\mathdefault{6\times10^{-2}}$") == "6\u00d710\u207b\u00b2"
    assert plotting.plain_log_label(r"$\mathdefault{-10^{4}}$") == "\u221210\u2074"
    for other in ("", r"$\mathdefault{0}$", r"$\tau_0$", "10^3", r"$\mathdefault{10^{3}}$ x"):
        assert plotting.plain_log_label(other) == other


def test_a_drawn_log_axis_labels_its_decades_without_mathtext():
    fig, ax = plotting.new_figure()
    x = np.geomspace(1e-2, 1e5, 50)
    ax.loglog(x, x ** 2)
    plotting.png(fig)
    labels = [t.get_text() for t in ax.get_xticklabels() + ax.get_yticklabels() if t.get_text()]
    assert labels and not [s for s in labels if "$" in s], labels
    assert "10\u00b3" in labels and "10\u207b\u00b9" in labels  # the same decades, now in plain text


def test_with_findings_ends_a_citing_caption_with_what_its_checks_measured():
    checks = [Check("haff-law", "pass", expected=31.8, measured=32.1, error=1.1, tolerance=3.0,
                    reason="within 3 sigma"),
              Check("tau-v-candidate", "fail", expected=1.0, measured=2.0, error=0.1, tolerance=3.0, reason="off")]
    figs = [cite("T(t).", "PNG1", "haff-law"), ("EB.", "PNG2"), cite("VACF.", "PNG3", "tau-v-candidate", "absent")]
    out = with_findings(figs, checks)
    assert [b for _, b in out] == ["PNG1", "PNG2", "PNG3"]
    assert out[0][0].startswith("T(t). The haff-law check: ") and "32.1" in out[0][0]
    assert out[1][0] == "EB."
    assert out[2][0].startswith("VACF. The tau-v-candidate check: ") and "absent" not in out[2][0]
    assert [c for c, _ in with_findings(figs)] == ["T(t).", "EB.", "VACF."]  # the checks did not run


#: run in a fresh interpreter: the test session's Taichi runtime (conftest) rules out forking in-process
DRAW_BOTH_WAYS = """
import os, sys
from functools import partial
import numpy as np
from gg_taichi.report import plotting

def fig(i):
    f, ax = plotting.new_figure(figsize=(2, 2))
    ax.semilogy(np.arange(1, 5), np.arange(1, 5) ** (i + 1))
    return f"figure {i}", plotting.png(f)

plan = [partial(fig, i) for i in range(4)] + [lambda: None]
os.environ["GG_TAICHI_REPORT_WORKERS"] = "1"
drawing = plotting.start(plan)
drawing.add(2, fig, 9)  # computed after the start: sent to a worker by pickle
serial = drawing.result()
os.environ["GG_TAICHI_REPORT_WORKERS"] = "2"
assert plotting._workers(len(plan)) == 2
drawing = plotting.start(plan)
assert drawing._pool is not None  # forked workers draw
drawing.add(2, fig, 9)
forked = drawing.result()
print([c for c, _ in serial], forked == serial)
"""


def test_forked_workers_return_the_plans_figures_and_an_added_one_in_order_with_the_same_bytes():
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", DRAW_BOTH_WAYS], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "['figure 0', 'figure 1', 'figure 9', 'figure 2', 'figure 3'] True", p.stdout


#: workers fed one call at a time: a figure added while both draw goes before the plan's queued calls
FEED_ORDER = """
import os, sys, time
from functools import partial
from gg_taichi.report import plotting

LOG = sys.argv[1]

def mark(name, seconds):
    with open(LOG, "a") as f:
        f.write(name + "\\n")
    time.sleep(seconds)
    return name, ""

def die():
    os._exit(3)

os.environ["GG_TAICHI_REPORT_WORKERS"] = "2"
plan = [partial(mark, "plan0", 1.0), partial(mark, "plan1", 2.0), partial(mark, "plan2", 0.0), partial(mark, "plan3", 0.0)]
drawing = plotting.start(plan)
drawing.add(4, mark, "added", 0.0)  # both workers are drawing: plan0 for a second, plan1 for two
print(",".join(name for name, _ in drawing.result()))
print(",".join(open(LOG).read().split()))
drawing = plotting.start([partial(mark, "a", 0.0), die, partial(mark, "b", 0.5), partial(mark, "c", 0.0)])
try:
    drawing.result()
except Exception as exc:
    print(type(exc).__name__)
"""


def test_a_figure_added_while_the_workers_draw_is_drawn_next_and_a_dead_worker_fails_the_drawing(tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", FEED_ORDER, str(tmp_path / "log")], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    in_order, started, dead = p.stdout.split()
    assert in_order == "plan0,plan1,plan2,plan3,added"  # the results keep the plan's order
    started = started.split(",")
    assert sorted(started[:2]) == ["plan0", "plan1"] and started[2:] == ["added", "plan2", "plan3"], started
    assert dead == "BrokenProcessPool"  # an answer, not a hang


#: the pool's thread made late to end its workers (as on a busy machine): result() and cancel() must still come
#: back only once no worker is left, or a process that then ends by os._exit orphans them (CI, 2026-12-21)
NO_WORKER_LEFT = POOL_THREAD_LATE + """
import multiprocessing, os, sys, time
from functools import partial
from gg_taichi.report import plotting

def fig(i, seconds=0.0):
    time.sleep(seconds)
    return f"figure {i}", ""

os.environ["GG_TAICHI_REPORT_WORKERS"] = "2"
drawing = plotting.start([partial(fig, i) for i in range(4)])
drawing.add(1, fig, 9)
names = [c for c, _ in drawing.result()]
print(len(multiprocessing.active_children()), ",".join(n.split()[1] for n in names))
drawing = plotting.start([partial(fig, i, 0.5) for i in range(6)])
time.sleep(0.2)  # both workers drawing, four calls queued
drawing.cancel()
print(len(multiprocessing.active_children()))
"""


def test_no_worker_outlives_a_drawings_result_or_its_cancel_even_when_the_pools_thread_is_late():
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", NO_WORKER_LEFT], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["0", "0,9,1,2,3", "0"], p.stdout


#: the second worker's fork fails (no memory, a process limit), then is interrupted: the first worker, forked
#: before the pool's thread started, must not be left waiting on its queue
SECOND_FORK_FAILS = """
import multiprocessing, os, sys
import multiprocessing.context as context
from functools import partial
from gg_taichi.report import plotting

forks, failure = [], None
fork = context.ForkProcess._Popen
def second_fails(process_obj):
    forks.append(1)
    if len(forks) % 2 == 0:
        raise failure
    return fork(process_obj)
context.ForkProcess._Popen = staticmethod(second_fails)

def fig(i):
    return f"figure {i}", ""

os.environ["GG_TAICHI_REPORT_WORKERS"] = "2"
failure = OSError(11, "Resource temporarily unavailable")
drawing = plotting.start([partial(fig, i) for i in range(4)])
try:
    drawing.result()
except OSError as exc:
    print(exc.errno, len(multiprocessing.active_children()))
failure = KeyboardInterrupt()
try:
    plotting.start([partial(fig, i) for i in range(4)])
except KeyboardInterrupt:
    print("interrupted", len(multiprocessing.active_children()))
"""


def test_a_worker_forked_before_a_failed_or_interrupted_fork_does_not_outlive_the_drawing():
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", SECOND_FORK_FAILS], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["11", "0", "interrupted", "0"], p.stdout


def test_a_best_placed_legend_is_searched_once_a_drawing_and_drawn_where_matplotlib_places_it(monkeypatch):
    from matplotlib.legend import Legend

    def two_legends():
        fig, (a, b) = plotting.new_figure(1, 2, figsize=(6, 3))
        x = np.geomspace(1, 1e3, 40)
        a.loglog(x, x, "o", label="rising")
        a.legend()
        b.semilogx(x, -np.log(x), "s", label="falling")
        b.plot(x, 0 * x, label="zero")
        b.legend(fontsize=7)
        return fig

    searched, find = [], Legend._find_best_position

    def counted(self, *args):
        searched.append(self)
        return find(self, *args)

    monkeypatch.setattr(Legend, "_find_best_position", counted)
    fig = two_legends()
    ours = plotting.png(fig)
    assert len(searched) == 2  # once a legend
    for ax in fig.get_axes():  # and the legend is matplotlib's own again after the drawing
        assert ax.get_legend()._legend_box._offset == ax.get_legend()._findoffset
    monkeypatch.setattr(plotting._BestPlacedOnce, "__enter__", lambda self: self)  # matplotlib's way
    searched.clear()
    assert plotting.png(two_legends()) == ours  # the same place: the same bytes
    assert len(searched) == 6  # matplotlib searches three times a legend in one drawing


def _labelled_figure(legend_anchor=None):
    """A log-log figure whose y label reaches past the figure's left edge (as the EB figure's does)."""
    fig, ax = plotting.new_figure(figsize=(4, 3))
    x = np.geomspace(1, 1e4, 30)
    ax.loglog(x, x ** 0.5, "o-", label=r"$\langle\overline{\delta^2}\rangle$")
    ax.set(xlabel=r"lag $\Delta$ [time]",
           ylabel=r"EB $=\langle(\overline{\delta^2})^2\rangle/\langle\overline{\delta^2}\rangle^2-1$ [1] " + "x" * 12)
    ax.legend(loc="upper left", bbox_to_anchor=legend_anchor) if legend_anchor else ax.legend()
    return fig


def _png_size_and_border(b64):
    import base64
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))).convert("RGB"))
    border = np.concatenate([img[0], img[-1], img[:, 0], img[:, -1]])
    return img.shape[:2], bool((border == 255).all())


def _tight(fig):
    import base64
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=plotting.DPI, bbox_inches="tight")
    plotting.pyplot().close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _draws(monkeypatch):
    from matplotlib.figure import Figure

    count, draw = [0], Figure.draw

    def counted(self, renderer):
        count[0] += 1
        return draw(self, renderer)

    monkeypatch.setattr(Figure, "draw", counted)
    return count


def test_ink_box_finds_the_ink_pads_it_and_refuses_ink_at_the_edge():
    rgba = np.full((60, 80, 4), 255, np.uint8)
    assert plotting.ink_box(rgba, 3) is None  # no ink
    rgba[10:20, 30:41, 0] = 0  # a red-less block: rows 10-19, columns 30-40
    assert plotting.ink_box(rgba, 0) == (10, 20, 30, 41)
    assert plotting.ink_box(rgba, 4) == (6, 24, 26, 45)
    assert plotting.ink_box(rgba, 50) == (0, 60, 0, 80)  # padding stops at the buffer
    rgba[30, 50, 3] = 254  # only the alpha differs: ink too
    assert plotting.ink_box(rgba, 0) == (10, 31, 30, 51)
    for edge in ((0, 5), (59, 5), (5, 0), (5, 79)):
        touched = rgba.copy()
        touched[edge] = (1, 2, 3, 255)
        assert plotting.ink_box(touched, 2) is None, edge


def test_ink_box_is_the_same_on_any_layout_of_the_buffer():
    rng = np.random.default_rng(5)
    for _ in range(20):
        rgba = np.full((40, 50, 4), 200, np.uint8)
        r0, c0 = rng.integers(1, 20, 2)
        block = rng.integers(0, 256, (int(rng.integers(1, 19)), int(rng.integers(1, 29)), 4), dtype=np.uint8)
        rgba[r0:r0 + block.shape[0], c0:c0 + block.shape[1]] = block
        pad = int(rng.integers(0, 6))
        fast = plotting.ink_box(rgba, pad)  # C-contiguous RGBA: one 32-bit compare a pixel
        assert fast == plotting.ink_box(np.asfortranarray(rgba), pad)  # the general path
        padded = np.concatenate([rgba, np.zeros_like(rgba[:, :, :1])], axis=2)
        assert fast == plotting.ink_box(padded[:, :, :4], pad)  # a strided view


def test_a_figure_is_drawn_once_and_cut_to_about_savefigs_tight_box(monkeypatch):
    count = _draws(monkeypatch)
    ours = plotting.png(_labelled_figure())
    assert count[0] == 1  # savefig's tight box draws twice
    (h, w), background_border = _png_size_and_border(ours)
    (th, tw), _ = _png_size_and_border(_tight(_labelled_figure()))
    assert abs(h - th) <= 4 and abs(w - tw) <= 4, ((h, w), (th, tw))  # the same box, to its text's blank edges
    assert background_border  # nothing cut: the label beyond the figure's edge is inside, its padding around it


def test_a_figure_reaching_beyond_the_margin_is_saved_by_savefigs_tight_box(monkeypatch):
    far = (1.0 + 3 * plotting.MARGIN_INCHES, 1.0)  # a legend three margins right of the axes
    count = _draws(monkeypatch)
    ours = plotting.png(_labelled_figure(far))
    assert count[0] == 3  # the drawing that found the legend outside, then savefig's two
    (h, w), background_border = _png_size_and_border(ours)
    (th, tw), _ = _png_size_and_border(_tight(_labelled_figure(far)))
    assert abs(h - th) <= 2 and abs(w - tw) <= 2 and w > 1000, ((h, w), (th, tw))  # the legend is in
    assert background_border


def test_a_figure_whose_ink_reaches_past_the_margin_is_saved_by_savefigs_tight_box(monkeypatch):
    def unclipped():
        fig, ax = plotting.new_figure(figsize=(3, 2))
        ax.set_xlim(0, 1)
        ax.plot([0, 3], [0, 1], clip_on=False)  # a line past the axes, the figure and its margin
        return fig

    count = _draws(monkeypatch)
    ours = plotting.png(unclipped())
    assert count[0] == 3
    (h, w), _ = _png_size_and_border(ours)
    (th, tw), _ = _png_size_and_border(_tight(unclipped()))
    assert abs(h - th) <= 2 and abs(w - tw) <= 2 and w > 500, ((h, w), (th, tw))


def test_a_mathtext_label_is_parsed_once_for_every_figure_of_the_process(monkeypatch):
    from matplotlib import _mathtext

    parsed, parse = [], _mathtext.Parser.parse

    def counted(self, s, *args, **kwargs):
        parsed.append(s)
        return parse(self, s, *args, **kwargs)

    monkeypatch.setattr(_mathtext.Parser, "parse", counted)
    label = r"lag $\Delta_{\rm once}$ [time]"  # a label no other test draws
    for _ in range(3):
        fig, ax = plotting.new_figure(figsize=(2, 2))
        ax.set_xlabel(label)
        plotting.png(fig)
    assert parsed.count(label) == 1, parsed  # each figure's renderer parsed it anew before


_DRAW = """
import sys
from gg_taichi.report import plotting
lean = {lean}
print(plotting.lean_matplotlib() if lean else None)
print("matplotlib" in sys.modules)  # nothing imported yet: the report's first drawing imports it
import numpy as np
fig, ax = plotting.new_figure(figsize=(3, 2))
from matplotlib.lines import Line2D
x = np.geomspace(1.0, 1e3, 30)
line, = ax.loglog(x, x ** 0.5, "o", label=r"$\\tau_0$")
line.set(lw=2, c="r", ls="--")  # an alias too
ax.set(xlabel="lag", ylabel="MSD")
ax.legend()
print("Properties:" in (Line2D.set.__doc__ or ""), line.get_linewidth(), line.get_color(), line.get_linestyle())
print(plotting.png(fig))
"""


def test_a_lean_matplotlib_draws_the_same_png_and_sets_the_same_properties():
    """lean_matplotlib (the report command's own process) imports nothing itself; the report's first drawing
    imports matplotlib without the property list of every set() docstring: set() and its aliases act the same
    and a figure is the same PNG bytes. Once matplotlib's artists are loaded it changes nothing."""
    import subprocess
    import sys

    outs = {}
    for lean in (False, True):
        p = subprocess.run([sys.executable, "-c", _DRAW.format(lean=lean)], capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        outs[lean] = p.stdout.split("\n")
    assert outs[False][:2] == ["None", "False"] and outs[True][:2] == ["True", "False"]
    assert outs[False][2] == "True 2.0 r --"  # matplotlib as it comes: the property list
    assert outs[True][2] == "False 2.0 r --"
    assert outs[False][3] == outs[True][3] and len(outs[True][3]) > 1000  # the same PNG
    # too late: matplotlib's artists are loaded (this process drew above)
    import matplotlib.artist  # noqa: F401
    assert plotting.lean_matplotlib() is False
