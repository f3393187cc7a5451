"""HTML validation reports: the paper's figures with theory, checks with verdicts, speed against error.

``gg-taichi report DATASET... -o OUT.html [--json OUT.json] [--strict] [--bench BENCH.json]``.
The page is self-contained (figures inline as PNG), opens from disk, and
``index.html`` next to OUT links every report with its verdict.

Modules, one concept each:

* :mod:`.common`      the check record, the error type, the scene and its kinetic theory
* :mod:`.io`          reading datasets, study datasets and benchmark JSON; atomic writes; the index
* :mod:`.homogeneity` the HCS monitor and the gate it sets for later checks
* :mod:`.checks`      physics checks of an EDMD dataset against the paper
* :mod:`.stability`   hard cases: overlaps, momentum, energy, Carnahan-Starling pressure, early stops
* :mod:`.compare`     SBM datasets against their exact theory; SBM against EDMD on the same scene
* :mod:`.speed`       study datasets (error against cost) and the benchmark (performance page)
* :mod:`.forked`      work in forked children while the report goes on (the checks in one, figures in a pool)
* :mod:`.plotting`    matplotlib for files, PNG encoding, error bars; drawing in forked workers while the checks run
* :mod:`.figures`     the figures with captions
* :mod:`.summary`     the scene line, the cost line and a plain sentence per check
* :mod:`.dispatch`    which checks and figures a dataset gets (imported by no module it dispatches to)
* :mod:`.page`        the HTML page and its JSON twin

Imports run one way (no cycle; tests/report/test_report_imports.py): common, io, forked, plotting -> the check
and figure modules -> dispatch -> page.
"""

from .common import Check, ReportError, scene
from .dispatch import figures, run_checks
from .io import load, load_bench, sha256
from .page import overall, render, write_report

__all__ = ["Check", "ReportError", "figures", "load", "load_bench", "overall", "render", "run_checks", "scene",
           "sha256", "write_report"]
