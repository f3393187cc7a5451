"""``make bench`` end to end on its smallest case: the JSON the report reads, the table, and
counts that kinetic theory fixes (so a benchmark of a wrong engine cannot pass)."""

import json
import math
from pathlib import Path

import pytest

import background
from gg_taichi import report
from gg_taichi.bench import cpu as bench
from gg_taichi.theory import collision_time

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

#: the bench's children (cold compiles in a fresh offline cache, by design), run beside the other tests
JOBS = {"bench-elastic-1e3": background.call("gg_taichi.bench.cpu:run", ["elastic-1e3"], 1, 1.0, "{dir}/bench.json",
                                             sbm=False, card_rounds=1),
        "bench-startup": background.call("gg_taichi.bench.cpu:measure_startup", 1),
        "bench-report": background.call("test_bench_cpu:report_case", "{dir}", job_path=background.paths_of(__file__))}


def report_case(folder: str) -> dict:
    """The report case on the start-up's tiny spec (the default experiment's run takes a minute): two timed
    reports after the untimed one."""
    from gg_taichi.bench.report import measure_report

    spec = Path(folder) / "tiny.yaml"
    spec.write_text(bench.STARTUP_SPEC)
    return measure_report(2, spec)


@pytest.mark.background("bench-elastic-1e3")
def test_bench_json_table_and_counts_agree_with_kinetic_theory(tmp_path):
    done = background.result("bench-elastic-1e3", JOBS["bench-elastic-1e3"], tmp_path / "job")
    doc, out = done.value, done.folder / "bench.json"
    assert json.loads(out.read_text()) == doc and not list(out.parent.glob(".bench.json.tmp-*"))
    (r,) = doc["results"]
    for key in ("collisions_per_s", "collisions_per_s_min", "collisions_per_s_max", "events_per_s",
                "ns_per_collision", "bytes_per_particle", "compile_cold_s", "compile_warm_s"):
        assert r[key] > 0, key
    assert r["collisions_per_s_min"] <= r["collisions_per_s"] <= r["collisions_per_s_max"]
    assert r["bytes_per_particle"] < 200  # issue 8: <= 200 B per particle
    assert doc["compile_warm_runs_s"] == [doc["compile_warm_s"]]  # one repeat: one warm compile

    # elastic gas at T = 1: each sub-run spans time for 5e5 collisions at the Enskog
    # rate, N/2 per tau_c, and a particle crosses cell faces at 3 <|v_x|> / w
    n, _, _, _, target = bench.CASES["elastic-1e3"]
    L = bench.PHI_PAPER_L_PER_N13 * n ** (1 / 3)
    (run,) = r["runs"]
    assert abs(run["collisions"] / (target * run["sub_runs"]) - 1) < 0.02
    tau_c = collision_time(n, L, 1.0, 1.0, 1.0)
    width = L / r["cells_per_side"]
    crossings = 2 * 3 * math.sqrt(2 / math.pi) / width * tau_c  # per collision (two partners)
    assert abs(r["crossings_per_collision"] / crossings - 1) < 0.02

    smp = doc["sampling"]  # host cost per sample, beyond the event loop
    assert smp["us_per_sample"] > 0 and 0 < smp["event_loop_share"] <= 1
    card = doc["card_speed"]  # the card's speed around the cases; no report case was asked for
    assert card["start_s"] > 0 and card["end_s"] > 0 and card["rounds"] == 1 and doc["report"] is None

    text = bench.table(doc)
    assert "elastic-1e3" in text and "kernel compile: cold" in text and "us per sample" in text
    # the report's performance page reads the same file
    page, verdict = report.write_report([out], tmp_path / "perf.html", tmp_path / "perf.json")
    assert page.exists() and "data:image/png;base64," in page.read_text()


@pytest.mark.background("bench-startup")
def test_startup_case_cold_warm_and_the_runs_physics(tmp_path):
    """The start-up case: whole `gg-taichi run` processes of the tiny spec, cold (empty offline
    cache) at least as long as warm; the run's collisions are kinetic theory's (so a start-up of a
    run that did no physics cannot pass); the CPU model, the table line and the report's row."""
    import numpy as np

    from gg_taichi.theory import haff_temperature, haff_time

    up = background.result("bench-startup", JOBS["bench-startup"], tmp_path / "job").value
    assert up["case"] == bench.STARTUP_CASE and up["repeats"] == 1
    assert len(up["runs_cold"]) == len(up["runs_warm"]) == 1
    assert up["cold_s"] >= up["warm_s"] > 0 and up["cold_cpu_s"] > 0 and up["warm_cpu_s"] > 0
    assert up["cold_s_min"] <= up["cold_s"] <= up["cold_s_max"]
    assert isinstance(up["cpu_model"], str) and up["cpu_model"] and up["cpu_model"] == bench.cpu_model()

    # collisions to t_end = 10: N/2 per tau_c(T(t)), T(t) Haff's law (eps = 0.8, N = 1000, L = 40);
    # about 2300, so 10 % is > 4 sigma of the count's spread
    tau_c0 = collision_time(1000, 40.0, 1.0, 1.0, 1.0)
    t = np.linspace(0.0, 10.0, 2001)
    rate = 500.0 / collision_time(1000, 40.0, 1.0, 1.0, haff_temperature(t, 1.0, haff_time(tau_c0, 0.8)))
    expected = float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t)))
    assert up["collisions"] > 0 and abs(up["collisions"] / expected - 1) < 0.1, (up["collisions"], expected)

    doc = dict(host="h", cpus=2, cpu_model=up["cpu_model"], repeats=1, compile_cold_s=1.0, compile_warm_s=0.5,
               results=[], startup=up)
    assert "start-up: gg-taichi run of N = 1000" in bench.table(doc) and up["cpu_model"] in bench.table(doc)
    from gg_taichi.report.speed import bench_table

    rows = [r for r in bench_table(doc)[1] if r[0].startswith("startup")]
    assert [r[0] for r in rows] == ["startup, cold offline cache", "startup, warm offline cache"]


@pytest.mark.background("bench-report")
def test_report_case_times_whole_reports_of_one_dataset_that_agree(tmp_path):
    """The report case: whole `gg-taichi report` processes of a dataset this code wrote, each the same page and
    JSON (the case fails otherwise), with the checks a paper-scene run gets; its table line and the report's row."""
    rep = background.result("bench-report", JOBS["bench-report"], tmp_path / "job").value
    assert rep["case"] == "report" and rep["repeats"] == 2 and len(rep["runs"]) == 2
    assert rep["wall_s_min"] <= rep["wall_s"] <= rep["wall_s_max"] and rep["cpu_s"] > 0
    assert rep["dataset_bytes"] > 0 and rep["dataset_run_s"] > 0 and rep["cpu_model"] == bench.cpu_model()
    assert rep["verdict"] in ("pass", "inconclusive") and rep["checks"] >= 5 and rep["figures"] >= 2
    line = bench.table(dict(host="h", cpus=2, cpu_model="c", repeats=2, compile_cold_s=1.0, compile_warm_s=0.5,
                            results=[], report=rep, card_speed=dict(start_s=0.5, end_s=0.6, rounds=3)))
    assert "report: gg-taichi report of tiny's dataset" in line and f"{rep['checks']} checks" in line
    assert "card speed: a fixed pure-Python loop took 0.500 s at the start and 0.600 s at the end (medians of 3)" in line
    from gg_taichi.report.speed import bench_table

    rows = bench_table(dict(results=[], report=rep, card_speed=dict(start_s=0.5, end_s=0.6)))[1]
    assert [r[0] for r in rows] == ["report of tiny's dataset", "card speed (pure-Python loop)"]


def test_report_case_refuses_reports_that_differ(tmp_path, monkeypatch):
    """Reports of one dataset that differ (here the third of three, faked) fail the case instead of being timed;
    the same three are timed."""
    from gg_taichi.bench import report as rb

    reports = []

    def fake_cli(args, case, what, differ_at):
        if args[0] == "run":  # run SPEC -o DATASET --no-progress
            Path(args[3]).write_bytes(b"a dataset")
        else:  # report DATASET -o PAGE --json JSON
            reports.append(args)
            Path(args[3]).write_text("<html>the same page</html>")
            Path(args[5]).write_text(json.dumps({"report": str(args[3]), "verdict": "pass", "checks": [],
                                                 "differs": len(reports) == differ_at}))
        return 1.0, 1.0

    monkeypatch.setattr(rb, "timed_cli", lambda args, case, what: fake_cli(args, case, what, differ_at=3))
    with pytest.raises(RuntimeError, match="3 reports of one dataset gave 2 different pages or JSON documents"):
        rb.measure_report(2, tmp_path / "s.yaml")
    reports.clear()
    monkeypatch.setattr(rb, "timed_cli", lambda args, case, what: fake_cli(args, case, what, differ_at=0))
    rep = rb.measure_report(2, tmp_path / "s.yaml")
    assert rep["wall_s"] == 1.0 and rep["verdict"] == "pass" and len(reports) == 3


def test_bench_refuses_a_missing_report_spec_in_one_line(tmp_path, capsys):
    assert bench.main(["--cases", "report", "--report-spec", str(tmp_path / "none.yaml"),
                       "-o", str(tmp_path / "b.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--report-spec" in err and "none.yaml" in err
    assert not (tmp_path / "b.json").exists()


def test_a_failed_case_ends_the_bench_with_what_it_said_and_no_traceback(tmp_path, capsys, monkeypatch):
    def fails(*args, **kwargs):
        raise RuntimeError("bench case report: gg-taichi report failed (exit 1):\nthe child's last words")

    monkeypatch.setattr(bench, "run", fails)
    assert bench.main(["--cases", "elastic-1e3", "-o", str(tmp_path / "b.json")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("gg-taichi bench: bench case report: gg-taichi report failed (exit 1):")
    assert "the child's last words" in err and "Traceback" not in err and not (tmp_path / "b.json").exists()


def test_bench_rejects_zero_repeats(capsys):
    assert bench.main(["--repeats", "0", "-o", "/nonexistent/never-written.json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--repeats" in err


def test_numpy_baseline_is_the_same_update():
    """The NumPy baseline of the SBM case takes the same exact steps: <v^2> and <R^2> after
    5 steps of the ultraslow law from a thermal start are the theory's (4 sigma, M = 2e5)."""
    import numpy as np

    from gg_taichi.sbm import SbmLaw, step_constants
    from gg_taichi.theory import sbm_msd, sbm_velocity_variance

    law = SbmLaw(2.0, 25.0, 2.0, 0.0)
    edges = np.array([0.0, 0.5, 3.0, 10.0, 40.0, 100.0])
    rng = np.random.default_rng(3)
    M = 200_000
    x = np.zeros((M, 3))
    v = rng.standard_normal((M, 3)) * np.sqrt(law.D0 / law.tau_v0)
    bench.numpy_exact_steps(x, v, step_constants(law, edges[:-1], edges[1:], "exact"), rng)
    v2, r2 = (v**2).mean(-1), (x**2).sum(-1)
    assert abs(v2.mean() - sbm_velocity_variance(100.0, 25.0, 2.0, 2.0)) < 4 * v2.std() / np.sqrt(M)
    assert abs(r2.mean() - sbm_msd(100.0, 25.0, 2.0, 2.0)) < 4 * r2.std() / np.sqrt(M)


def test_the_warm_compile_is_a_median_and_its_table_line_says_of_how_many():
    doc = dict(host="h", cpus=2, cpu_model="c", repeats=5, compile_cold_s=3.0, compile_warm_s=0.9,
               compile_warm_runs_s=[1.4, 0.9, 0.8], results=[])
    assert "warm (offline cache) 0.90 s (median of 3: 0.80-1.40) (includes" in bench.table(doc)
    doc.update(compile_warm_runs_s=[0.9])
    assert "warm (offline cache) 0.90 s (includes" in bench.table(doc)
    assert bench.WARM_COMPILES == 3
