"""Reports: a correct dataset passes, a wrong one fails the right check; errors are one line."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from fresh_interpreter import POOL_THREAD_LATE
from processes import alive, children
from scenes import haff_small, run

from gg_taichi import report

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

SCENE = haff_small()


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    return run(SCENE, tmp_path_factory.mktemp("rep") / "good.nc")


def verdicts(path):
    return {c.name: c for c in report.run_checks(report.load(path))}


def test_correct_dataset_passes(good):
    v = verdicts(good)
    assert v["haff-law"].verdict == "pass", v["haff-law"]
    assert v["tamsd-delta-over-t"].verdict == "pass", v["tamsd-delta-over-t"]
    assert v["nonergodic"].verdict == "pass"


def _altered(good, tmp_path, **changes):
    ds = xr.open_dataset(good).load()
    for name, fn in changes.items():
        ds[name] = fn(ds)
    out = tmp_path / "bad.nc"
    ds.to_netcdf(out)
    return out


def test_wrong_temperature_exponent_fails_haff(good, tmp_path):
    tau0 = 31.81
    bad = _altered(good, tmp_path, temperature=lambda ds: ds.temperature * 0 + (1 + ds.time / tau0) ** -1.5)
    assert verdicts(bad)["haff-law"].verdict == "fail"


def test_tau0_off_by_ten_percent_fails_haff(good, tmp_path):
    bad = _altered(good, tmp_path, temperature=lambda ds: ds.temperature * 0 + (1 + ds.time / (1.1 * 31.81)) ** -2.0)
    assert verdicts(bad)["haff-law"].verdict == "fail"


def test_msd_growing_linearly_in_t_fails_log_msd(good, tmp_path):
    v = verdicts(good)
    assert v["log-msd"].verdict == "pass", v["log-msd"]
    # <R^2> = 6 D t (Brownian with the initial diffusivity): a power law, not the logarithm of Eq. 6
    bad = _altered(good, tmp_path, msd=lambda ds: ds.msd * 0 + 6 * 2.857 * ds.time)
    c = verdicts(bad)["log-msd"]
    assert c.verdict == "fail" and "power law fits better" in c.reason, c
    # its slope may still agree: the reason opens with why it fails, which the summary quotes
    assert c.reason.startswith("fails: not logarithmic: a power law fits <R^2> better (chi2/dof "), c.reason


def test_tamsd_equal_to_msd_fails_nonergodic(good, tmp_path):
    def as_msd(ds):
        R2 = ds.msd.mean("replica").values
        return ds.tamsd * 0 + np.interp(ds.lag.values, ds.time.values, R2)[None, :]

    bad = _altered(good, tmp_path, tamsd=as_msd)
    assert verdicts(bad)["nonergodic"].verdict == "fail"


def test_cli_report_html_json_index_strict(good, tmp_path):
    out = tmp_path / "r" / "good.html"
    p = subprocess.run([sys.executable, "-m", "gg_taichi.cli", "report", str(good), "-o", str(out),
                        "--json", str(tmp_path / "r" / "good.json"), "--strict"], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    # the command ends without the interpreter's teardown (cli._leave): its line is out, its exit code kept
    assert p.stderr.strip().splitlines()[-1].startswith(f"wrote: {out} (verdict: "), p.stderr
    page = out.read_text()
    assert page.count("data:image/png;base64,") >= 3 and "haff-law" in page
    doc = json.loads((tmp_path / "r" / "good.json").read_text())
    assert {"name", "verdict", "expected", "measured", "error", "tolerance", "reason"} <= set(doc["checks"][0])
    assert "good.html" in (tmp_path / "r" / "index.html").read_text()
    bad = _altered(good, tmp_path, temperature=lambda ds: ds.temperature * 0 + (1 + ds.time / 31.81) ** -1.5)
    p = subprocess.run([sys.executable, "-m", "gg_taichi.cli", "report", str(bad), "-o",
                        str(tmp_path / "r" / "bad.html"), "--strict"], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 4


def test_the_report_command_is_lean_and_ends_without_teardown_but_main_called_from_code_returns(good, tmp_path):
    """The command's own process (argv None) imports matplotlib lean and ends by os._exit once its files are
    written (no atexit handler runs); main() called with its own argv returns its code and changes nothing."""
    probe = ("import atexit, sys; from gg_taichi import cli; "
             "docs = lambda: 'Properties:' in (__import__('matplotlib.lines').lines.Line2D.set.__doc__ or ''); "
             "atexit.register(lambda: print('teardown', docs())); {patch}"
             "sys.argv = ['gg-taichi', 'report', {ds!r}, '-o', {out!r}]; "
             "rc = cli.main({argv}); print('returned', rc)")
    seen = ("cli._leave = lambda code: (print('leave', code, docs()), sys.stdout.flush(), "
            "__import__('os')._exit(code)); ")
    for i, (patch, argv, expected) in enumerate((("", "None", []),  # atexit skipped: nothing printed
                                                (seen, "None", ["leave 0 False"]),  # lean, then it leaves
                                                ("", "sys.argv[1:]", ["returned 0", "teardown True"]))):
        out = tmp_path / f"lean-{i}.html"
        p = subprocess.run([sys.executable, "-c", probe.format(patch=patch, ds=str(good), out=str(out), argv=argv)],
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0 and out.exists(), p.stderr
        assert p.stdout.split("\n")[:-1] == expected, (argv, p.stdout)


#: the report command as the process itself, the pool's thread late to end the figure workers (a busy machine)
LATE_POOL_THREAD = POOL_THREAD_LATE + ("import sys; from gg_taichi import cli; "
                                       "sys.argv = ['gg-taichi', 'report', {ds!r}, '-o', {out!r}]; cli.main()")


def test_the_report_command_leaves_no_process_holding_its_output_when_it_ends(good, tmp_path):
    """The command ends without the interpreter's teardown (cli._leave): before it does, every figure worker has
    exited. An orphaned worker kept the caller's pipes open, and the caller waited until CI's time ran out."""
    out = tmp_path / "late.html"
    p = subprocess.Popen([sys.executable, "-c", LATE_POOL_THREAD.format(ds=str(good), out=str(out))],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                         start_new_session=True)
    try:
        _, err = p.communicate(timeout=120)  # returns once every holder of the pipes has closed them
    except subprocess.TimeoutExpired:
        err = "the pipes were still open after 120 s"
    finally:
        try:
            os.killpg(p.pid, signal.SIGKILL)  # whatever is left of the process group
        except ProcessLookupError:
            pass
        p.wait()
    assert p.returncode == 0 and out.exists(), err
    assert err.strip().splitlines()[-1].startswith(f"wrote: {out} (verdict: "), err


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG and /proc are Linux's")
def test_a_report_killed_while_its_workers_draw_leaves_no_worker_behind(good, tmp_path):
    """SIGKILL to the report command while its forked children work: they end with it (forked.end_with_parent),
    instead of waiting on their queue forever."""
    p = subprocess.Popen([sys.executable, "-m", "gg_taichi.cli", "report", str(good), "-o", str(tmp_path / "k.html")],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                         start_new_session=True)
    seen, deadline = set(), time.monotonic() + 120
    try:
        while p.poll() is None and time.monotonic() < deadline:
            now = children(p.pid)
            seen |= now
            if len(now) >= 2:  # a figure worker at least (the checks' child, or the other worker, beside it)
                break
            time.sleep(0.005)
        assert p.poll() is None and len(seen) >= 2, "the report ended before its workers could be seen"
        p.kill()
        p.wait()
        deadline = time.monotonic() + 20
        while any(alive(c) for c in seen) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [c for c in seen if alive(c)], "children left behind the killed report"
    finally:
        for c in seen:
            try:
                os.kill(c, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_not_a_dataset_is_one_line_exit_2(tmp_path):
    f = tmp_path / "x.nc"
    f.write_text("hello")
    p = subprocess.run([sys.executable, "-m", "gg_taichi.cli", "report", str(f), "-o", str(tmp_path / "x.html")],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "not a netCDF dataset" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "x.html").exists()


def test_full_tamsd_fit_passes_then_fails_on_a_distorted_curve(good, tmp_path):
    assert verdicts(good)["tamsd-full-fit"].verdict == "pass"
    # a TAMSD growing like Delta^1.3 or Delta^1.6 instead of ~Delta is not an S1-S3 curve: never a pass. On
    # this small scene its pulls (errors from 4 replicas) lie between the 3-sigma and the 9.2-sigma Student-t
    # levels, so the check cannot call it a failure either: inconclusive (on the paper scene, fail)
    for p, allowed in ((0.3, ("fail", "inconclusive")), (0.6, ("fail", "inconclusive"))):
        bad = _altered(good, tmp_path, tamsd=lambda ds: ds.tamsd * (ds.lag / ds.lag.max()) ** p,
                       tamsd_sem=lambda ds: ds.tamsd_sem * (ds.lag / ds.lag.max()) ** p)
        assert verdicts(bad)["tamsd-full-fit"].verdict in allowed, (p, verdicts(bad)["tamsd-full-fit"])
