"""Work in forked children (report.forked): the same results as in-process, errors re-raised, a dead child
recomputed here, and a whole report the same bytes with its checks forked or not."""

import json
import os
import subprocess
import sys

from gg_taichi.report import forked

#: run in a fresh interpreter: the test session's Taichi runtime (conftest) rules out forking in-process
FORK_CASES = """
import os
from gg_taichi.report.common import ReportError
from gg_taichi.report.forked import Forked, may_fork

parent = os.getpid()
assert may_fork()

def where():
    return os.getpid() != parent

out = {}
out["child"] = Forked(where, True).result()           # True: computed in the child
out["here"] = Forked(where, False).result()           # False: in-process
f = Forked(where, True)
out["twice"] = [f.result(), f.result()]               # one answer, kept

def fails():
    raise ReportError("bad dataset: no time")

try:
    Forked(fails, True).result()
except ReportError as exc:
    out["error"] = str(exc)

def dies_in_the_child():
    if os.getpid() != parent:
        os._exit(1)  # killed before answering
    return "recomputed here"

out["dead"] = Forked(dies_in_the_child, True).result()

def sleeps():
    import time
    time.sleep(60)

f = Forked(sleeps, True)
pid = f._proc.pid
f.cancel()
try:
    os.kill(pid, 0)
    out["cancelled"] = False
except ProcessLookupError:
    out["cancelled"] = True
print(json.dumps(out))
""".replace("import os\n", "import json, os\n", 1)


def test_forked_calls_answer_like_in_process_ones():
    p = subprocess.run([sys.executable, "-c", FORK_CASES], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, GG_TAICHI_REPORT_WORKERS="2"))
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == {"child": True, "here": False, "twice": [True, True],
                                    "error": "bad dataset: no time", "dead": "recomputed here",
                                    "cancelled": True}


#: what the collector sees in each kind of child, and in the parent after the forks (a fresh interpreter, as above)
FROZEN_CASES = """
import gc, json
from gg_taichi.report import plotting
from gg_taichi.report.forked import Forked

before = gc.get_freeze_count()

def frozen_here():
    return (gc.get_freeze_count(),)  # a tuple: a drawing's result splices lists

out = {"before": before}
out["checks_child"] = Forked(frozen_here, True).result()
drawing = plotting.start([frozen_here, frozen_here, frozen_here])  # 3 calls: forked workers
out["workers"] = drawing.result()
out["after"] = gc.get_freeze_count()
print(json.dumps(out))
"""


def test_children_leave_what_they_inherited_out_of_their_collections_and_the_parent_gets_it_back():
    """forked.frozen_heap at both fork points: the checks' child and every figure worker start with the parent's
    objects frozen (gc.freeze: a full pass would otherwise walk and copy every inherited page), and the parent's
    own collector sees its objects again once the children are forked."""
    p = subprocess.run([sys.executable, "-c", FROZEN_CASES], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, GG_TAICHI_REPORT_WORKERS="2"))
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["before"] == 0 and out["after"] == 0
    children = [out["checks_child"], *out["workers"]]
    assert len(children) == 4
    for (count,) in children:
        assert count > 10_000  # the interpreter, NumPy and the report's modules at least


def test_no_fork_in_a_taichi_process_or_when_one_worker_is_asked(monkeypatch):
    assert "taichi" in sys.modules  # the test session's backend (conftest)
    assert not forked.may_fork()
    monkeypatch.delitem(sys.modules, "taichi")
    monkeypatch.setenv("GG_TAICHI_REPORT_WORKERS", "1")
    assert not forked.may_fork()
    monkeypatch.setenv("GG_TAICHI_REPORT_WORKERS", "2")
    assert forked.may_fork()


def test_a_report_is_the_same_bytes_with_its_checks_and_figures_forked_or_not(tmp_path):
    """The whole page and its JSON, from a constant-eps dataset with a TAMSD (the checks' fits included)."""
    from report_synthetic import haff_dataset

    ds, _ = haff_dataset()
    ds.to_netcdf(tmp_path / "haff.nc")
    pages = {}
    for workers in ("1", "2"):
        d = tmp_path / f"w{workers}"
        d.mkdir()
        code = ("from gg_taichi import cli; import sys; "
                f"sys.exit(cli.main(['report', {str(tmp_path / 'haff.nc')!r}, '-o', {str(d / 'r.html')!r}, "
                f"'--json', {str(d / 'r.json')!r}]))")
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                           env=dict(os.environ, GG_TAICHI_REPORT_WORKERS=workers))
        assert p.returncode == 0, p.stderr
        doc = json.loads((d / "r.json").read_text())
        doc.pop("report")  # its own path
        pages[workers] = ((d / "r.html").read_bytes(), doc)
    assert pages["1"][0] == pages["2"][0]
    assert pages["1"][1] == pages["2"][1]
    assert "tamsd-full-fit" in {c["name"] for c in pages["1"][1]["checks"]}
