"""The report's modules import one another in one direction: no cycle, and no import hidden in a function."""

import ast
from pathlib import Path

import gg_taichi.report

REPORT = Path(gg_taichi.report.__file__).parent


def _imports(path: Path):
    """(report modules imported at the top, report modules imported inside functions) of one file."""
    tree = ast.parse(path.read_text())
    top, hidden = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            mods = {node.module} if node.module else {a.name for a in node.names}
            (top if node in tree.body else hidden).update(mods)
    return top, hidden


def _graph():
    return {p.stem: _imports(p) for p in REPORT.glob("*.py") if p.stem != "__init__"}


def test_no_report_module_imports_another_inside_a_function():
    hidden = {m: sorted(h) for m, (_, h) in _graph().items() if h}
    assert not hidden, f"function-local imports of report modules (a hidden cycle?): {hidden}"


def test_report_imports_have_no_cycle():
    edges = {m: t | h for m, (t, h) in _graph().items()}  # a function-local import closes a cycle too
    state = {}

    def visit(m, path):
        if state.get(m) == "done":
            return
        assert state.get(m) != "open", "import cycle: " + " -> ".join(path + [m])
        state[m] = "open"
        for n in sorted(edges.get(m, ())):
            visit(n, path + [m])
        state[m] = "done"

    for m in sorted(edges):
        visit(m, [])


def test_the_dispatcher_is_imported_by_no_module_it_dispatches_to():
    users = sorted(m for m, (t, h) in _graph().items() if "dispatch" in t | h)
    assert users == ["page"]


def test_a_report_of_a_dataset_never_imports_taichi(tmp_path):
    """`gg-taichi report` reads datasets: Taichi (seconds to import, and runtime threads that forbid the forked
    figure workers) must not load, through any import of the report, its figures or the SBM's law."""
    import json

    out = _report_in_a_fresh_interpreter(
        tmp_path, "sorted(m for m in sys.modules if m == 'taichi' or m.startswith('taichi.'))")
    rc, loaded = out.split(" ", 1)
    assert rc == "0" and json.loads(loaded.replace("'", '"')) == [], out


def test_a_report_of_a_run_dataset_imports_neither_xarray_nor_dask(tmp_path):
    """A run's dataset is read through netCDF4 (report.netcdf): xarray and pandas (~0.45 s to import) and Dask
    (~0.3 s, which xarray imports to decode a string coordinate) must not load for it."""
    out = _report_in_a_fresh_interpreter(
        tmp_path, "*sorted({m.split('.')[0] for m in sys.modules} & {'xarray', 'pandas', 'dask'})")
    assert out.split() == ["0"], out


def test_a_report_of_a_constant_eps_dataset_imports_no_scipy(tmp_path):
    """Xi of Eq. (S3), which the tamsd-full-fit check evaluates at every step of its fit, is a vectorised
    Gauss-Legendre sum (theory.constant._log_time_average); the fit itself is analysis.least_squares, the
    checks' levels analysis.distributions and C(beta)'s digamma theory.special: SciPy (its integrate ~0.7 s
    to import, optimize ~0.7 s, special ~0.4 s) must not load for a constant-eps report."""
    out = _report_in_a_fresh_interpreter(tmp_path, "sorted({m for m in sys.modules if m.split('.')[0] == 'scipy'})")
    assert out.split() == ["0", "[]"], out


def test_a_report_draws_without_pyplot(tmp_path):
    """The figures are drawn on Agg canvases of their own (plotting.new_figure): pyplot, its figure manager and
    the style library it reads at import (~0.1-0.2 s) must not load, and the user's backend is never switched."""
    for workers in ("1", "2"):  # one process draws every figure itself; or forked workers draw them
        out = _report_in_a_fresh_interpreter(tmp_path, "'matplotlib.pyplot' in sys.modules, 'matplotlib' in sys.modules",
                                             GG_TAICHI_REPORT_WORKERS=workers)
        assert out.split() == ["0", "False", "True"], (workers, out)


def _report_in_a_fresh_interpreter(tmp_path, printed: str, **env) -> str:
    """stdout of ``print(rc, <printed>)`` after ``gg-taichi report`` of a synthetic Haff dataset, in a new
    interpreter (so that no module of this test process counts); ``env``: variables set for it. By default the
    report works in that one process (GG_TAICHI_REPORT_WORKERS=1), so that the imports of its checks and
    figures count too: forked children's would not be seen."""
    env = {"GG_TAICHI_REPORT_WORKERS": "1", **env}
    import os
    import subprocess
    import sys

    from report_synthetic import haff_dataset

    ds, _ = haff_dataset()
    path = tmp_path / "haff.nc"
    ds.to_netcdf(path)
    code = ("import sys; from gg_taichi import cli; "
            f"rc = cli.main(['report', {str(path)!r}, '-o', {str(tmp_path / 'r.html')!r}]); "
            f"print(rc, {printed})")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, **env))
    assert p.returncode == 0, p.stderr
    return p.stdout
