"""The report in a real browser: Debian's chromium, headless, opening the page from disk.

Checks: no console message at all (the page has no scripts, so any message is an error: a
script error, a resource that failed to load), every figure's image decodes to a non-empty
bitmap (naturalWidth/Height > 0, read back through --dump-dom from a copy of the page with a
probe script appended), and a screenshot is not blank (pixel variance). Negative controls
make sure each probe can fail. Skipped only when chromium is missing outside CI (CI=true:
its absence fails).
"""

import base64
import io
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from report_synthetic import BENCH, clustered_dataset, sbm_dataset, study_dataset, visco_dataset

from gg_taichi import report

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

CHROMIUM = shutil.which("chromium")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run",
         "--disable-dev-shm-usage", "--hide-scrollbars"]
PROBE = ("<script>window.addEventListener('load', () => { document.body.setAttribute('data-probe', "
         "JSON.stringify([...document.querySelectorAll('figure img')].map(i => [i.naturalWidth, i.naturalHeight])))"
         "});</script>")


@pytest.fixture(scope="module")
def chromium():
    if CHROMIUM is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is not installed (CI=true: .ci/run installs it with apt-get)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return CHROMIUM


def run_chromium(chromium, tmp_path, page, *args):
    profile = tmp_path / f"profile-{len(list(tmp_path.glob('profile-*')))}"  # a fresh user-data-dir each run
    p = subprocess.run([chromium, *FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
                        *args, page.resolve().as_uri()], capture_output=True, text=True, timeout=120)
    console = [line for line in p.stderr.splitlines() if ":CONSOLE" in line]
    return p, console


def probe(chromium, tmp_path, page):
    """(image sizes of every figure, console lines) from a copy of ``page`` with the probe appended."""
    copy = page.with_name(page.stem + "-probe.html")
    copy.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    p, console = run_chromium(chromium, tmp_path, copy, "--dump-dom", "--virtual-time-budget=5000")
    m = re.search(r"data-probe=\"([^\"]*)\"", p.stdout)
    assert m, f"no probe result in the DOM (chromium exit {p.returncode}): {p.stderr[-2000:]}"
    return json.loads(m.group(1).replace("&quot;", '"')), console


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    d = tmp_path_factory.mktemp("browser")
    paths = []
    # the clustered gas (Haff figures, velocities, HCS monitor) pairs with the SBM of its scene
    for name, ds in (("clustered", clustered_dataset(t_break=3000.0)), ("sbm", sbm_dataset(N=200, L=23.7)),
                     ("visco", visco_dataset()), ("study", study_dataset())):
        ds.to_netcdf(d / f"{name}.nc")
        paths.append(d / f"{name}.nc")
    (d / "bench.json").write_text(json.dumps(BENCH))
    out, _ = report.write_report(paths + [d / "bench.json"], d / "all.html", d / "all.json")
    return out


def test_page_loads_without_console_messages_and_every_figure_decodes(chromium, page, tmp_path):
    html = page.read_text()
    n_fig = html.count("<figure>")
    assert n_fig >= 15 and "EDMD against SBM" in html and "Performance" in html
    p, console = run_chromium(chromium, tmp_path, page, "--dump-dom", "--virtual-time-budget=5000")
    assert p.returncode == 0 and "gg_taichi validation report" in p.stdout, p.stderr[-2000:]
    assert console == [], console
    sizes, console = probe(chromium, tmp_path, page)
    assert console == [], console
    assert len(sizes) == n_fig and all(w > 100 and h > 100 for w, h in sizes), sizes
    # and every embedded PNG has content (not one flat colour)
    from PIL import Image

    for b64 in re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", html):
        img = np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))).convert("L"), dtype=float)
        assert img.std() > 5, "a blank figure"


def test_screenshot_is_not_blank(chromium, page, tmp_path):
    from PIL import Image

    shot = tmp_path / "shot.png"
    p, console = run_chromium(chromium, tmp_path, page, f"--screenshot={shot}", "--window-size=1280,2400")
    assert shot.exists(), p.stderr[-2000:]
    px = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert px.shape[0] >= 2000 and px.std() > 10 and (px < 200).mean() > 0.01, (px.shape, px.std())
    assert console == []


def test_probes_catch_a_script_error_a_broken_image_and_a_blank_page(chromium, tmp_path):
    from PIL import Image

    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><head><meta charset='utf-8'></head><body><figure><img "
                   "src='data:image/png;base64,AAAA'></figure><script>undefined_function();</script></body></html>")
    sizes, console = probe(chromium, tmp_path, bad)
    assert sizes == [[0, 0]] and any("undefined_function" in c for c in console), (sizes, console)
    blank = tmp_path / "blank.html"
    blank.write_text("<!DOCTYPE html><html><body></body></html>")
    shot = tmp_path / "blank.png"
    run_chromium(chromium, tmp_path, blank, f"--screenshot={shot}", "--window-size=800,600")
    assert np.asarray(Image.open(shot).convert("L"), dtype=float).std() < 1


SUMMARY_RGB, PASS_RGB = (247, 249, 252), (204, 255, 204)  # page.CSS: .summary background, a pass cell


def first_row_with(px, rgb, min_pixels=50):
    """The first screenshot row with at least ``min_pixels`` pixels of colour ``rgb`` (None if none)."""
    hits = (np.abs(px[:, :, :3].astype(int) - np.array(rgb)).sum(axis=2) <= 3).sum(axis=1)
    rows = np.nonzero(hits >= min_pixels)[0]
    return int(rows[0]) if rows.size else None


def test_screenshot_shows_the_summary_above_the_checks(chromium, tmp_path):
    from PIL import Image

    ds = visco_dataset()
    ds.to_netcdf(tmp_path / "visco.nc")
    out, _ = report.write_report([tmp_path / "visco.nc"], tmp_path / "one.html")
    html = out.read_text()
    assert "<b>Scene.</b> EDMD: N = 1000" in html and "<b>Cost.</b>" in html

    def rows(page):
        shot = tmp_path / f"{page.stem}.png"
        run_chromium(chromium, tmp_path, page, f"--screenshot={shot}", "--window-size=1280,2000")
        px = np.asarray(Image.open(shot).convert("RGB"))
        return first_row_with(px, SUMMARY_RGB), first_row_with(px, PASS_RGB)

    summary, checks = rows(out)
    assert summary is not None and checks is not None and summary < checks, (summary, checks)
    # negative control: the same page with the summary moved below the checks table
    start, end = html.index("<div class='summary'>"), html.index("<h3>Checks</h3>")
    table_end = html.index("</table>", end) + len("</table>")
    moved = html[:start] + html[end:table_end] + html[start:end] + html[table_end:]
    swapped = tmp_path / "swapped.html"
    swapped.write_text(moved)
    summary, checks = rows(swapped)
    assert summary is not None and checks is not None and summary > checks, (summary, checks)
