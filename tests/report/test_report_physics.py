"""Report checks on synthetic datasets built from the paper's formulas: viscoelastic bounds, SBM against
EDMD on the same scene, the HCS gate, and the generic study / benchmark pages."""

import json
import math

import numpy as np

import pytest
from report_synthetic import (BENCH, clustered_dataset, haff_dataset, sbm_dataset, study_dataset,
                              visco_dataset)

from gg_taichi import report
from gg_taichi.report.compare import check_sbm_vs_edmd, pairs


def verdicts(ds):
    return {c.name: c for c in report.run_checks(ds)}


@pytest.fixture(scope="module")
def visco():
    return visco_dataset()


def test_viscoelastic_theory_lies_between_the_bounds_and_ages_towards_minus_one(visco):
    v = verdicts(visco)
    assert v["tamsd-visco-bounds"].verdict == "pass", v["tamsd-visco-bounds"]
    assert v["tamsd-visco-aging"].verdict == "pass", v["tamsd-visco-aging"]
    assert v["visco-cooling"].verdict == "pass", v["visco-cooling"]
    assert "haff-law" not in v  # a scene gets the checks it asks for


def test_steeper_than_the_upper_bound_fails_visco_bounds():
    v = verdicts(visco_dataset(lag_exponent=1.5))
    assert v["tamsd-visco-bounds"].verdict == "fail", v["tamsd-visco-bounds"]


def test_visco_bounds_shows_the_half_window_that_fails():
    """A TAMSD that bends up by Delta^0.3 over the last lags of the window: the whole window's exponent (1.12) lies
    within [1, 7/6], the late half's (1.31) does not. The row, its tolerance and the summary show the late half
    (they once showed the whole window's exponent, within the bounds, beside the fail)."""
    from gg_taichi.report.summary import reading

    ds = visco_dataset()
    lag = ds.lag.values
    bend = np.where(lag > 744.0, (lag / 744.0) ** 0.3, 1.0)  # the window is Delta in [420, 1e3]: 464 ... 943
    for name in ("tamsd_replica", "tamsd", "tamsd_sem"):
        ds[name][..., -1, :] *= bend
    c = verdicts(ds)["tamsd-visco-bounds"]
    assert c.verdict == "fail" and c.measured == pytest.approx(1.306, abs=1e-3), c
    assert c.measured - 7 / 6 > c.tolerance and "shown: the late half" in c.reason, c
    assert "(the late half's exponent 1.306" in reading(c), reading(c)
    assert verdicts(visco_dataset())["tamsd-visco-bounds"].reason.startswith("shown: the whole window")


def test_an_undecided_half_window_is_shown_and_named():
    """The same bend, by Delta^(0.3 +- 0.04) between the 4 replicas: the late half lies outside [1, 7/6] at 3 sigma
    of its jackknife error but not at 9.22: inconclusive, with the late half shown at the face-value tolerance,
    and named where the summary quotes the note."""
    from gg_taichi.report.summary import reading

    ds = visco_dataset()
    lag = ds.lag.values
    for r, sign in enumerate([1, -1, 1, -1]):
        ds["tamsd_replica"][r, -1, :] *= np.where(lag > 744.0, (lag / 744.0) ** (0.3 + 0.04 * sign), 1.0)
    ds["tamsd"][-1, :] = ds["tamsd_replica"][:, -1, :].mean("replica")
    c = verdicts(ds)["tamsd-visco-bounds"]
    assert c.verdict == "inconclusive" and c.measured == pytest.approx(1.306, abs=1e-3), c
    assert c.tolerance == pytest.approx(3 * c.error) and c.measured - 7 / 6 > c.tolerance, c
    assert reading(c).endswith("; shown: the late half)."), reading(c)


def test_a_pure_one_over_t_has_no_drift_and_fails_visco_aging():
    v = verdicts(visco_dataset(lag_exponent=1.0))
    assert v["tamsd-visco-aging"].verdict == "fail", v["tamsd-visco-aging"]


@pytest.mark.parametrize("early, late, want", [
    ((-0.83, 0.01), (-0.99, 0.01), "pass"),  # falls by 11 sigma of the difference, not below -1
    ((-0.85, 0.01), (-0.86, 0.01), "fail"),  # no drift even at 3 sigma: a 1/t law
    ((-0.85, 0.01), (-1.20, 0.01), "fail"),  # below -1 even at 9.2 sigma
    ((-1.02, 0.01), (-1.10, 0.01), "fail"),  # starts below -1
    ((-0.85, 0.01), (-0.90, 0.01), "inconclusive"),  # the drift: 3.5 sigma, resolved at 3 but not at 9.2
    ((-0.92, 0.01), (-1.04, 0.01), "inconclusive"),  # levels 4-8.5 pass both (it once read "fail")
    ((-0.87, 0.03), (-1.08, 0.01), "fail"),  # the drift resolved up to 6.6 sigma, the floor kept from 8: none
])
def test_visco_aging_passes_at_the_levels_where_both_its_tests_pass(early, late, want):
    """The drift must be resolved (harder at a wider level) and the late exponent kept above -1 (easier at a wider
    level): the check passes at the levels between the two bounds. With R = 4 the levels are 3 and 9.2 sigma."""
    from gg_taichi.report.checks import visco_aging_verdict

    v, note = visco_aging_verdict(early, late, 4)
    assert v == want, note
    assert (v == "inconclusive") == note.startswith("inconclusive: "), note
    assert (v == "fail") == note.startswith("fails: "), note  # a fail says which test fails: the row shows late only
    if early == (-0.92, 0.01):
        assert "resolved up to 8.49 sigma and the floor at -1 kept from 4 sigma" in note, note


@pytest.mark.parametrize("offset, want", [(0.0, "pass"), (4.0, "pass"), (7.0, "fail")])
def test_tamsd_full_fit_shares_its_level_over_the_lags(offset, want):
    """One of the 18 lags of a right TAMSD moved by ``offset`` standard errors (over particles: no replica
    spread, so one level): a pull of 3.5 after the fit, which the largest of 18 pulls of a right curve passes
    in ~1 % of runs, is within the 3-sigma level shared over them (3.79; it once failed at 3); 7 SE fails."""
    ds, kp = haff_dataset()
    ds = ds.drop_vars("tamsd_replica")
    j = ds.sizes["lag"] // 2
    ds["tamsd"][-1, j] += offset * ds["tamsd_sem"][-1, j]
    c = verdicts(ds)["tamsd-full-fit"]
    assert c.verdict == want, c
    assert c.tolerance == pytest.approx(3.79, abs=0.01) and c.expected == "max |pull| <= 3.79", c
    assert (c.measured > 3.0) == (offset > 0), c


def test_haff_exponent_in_a_viscoelastic_scene_fails_visco_cooling(visco):
    bad = visco.copy()
    bad["temperature"] = visco.temperature * 0 + (1 + visco.time / 25.0) ** -2.0
    assert verdicts(bad)["visco-cooling"].verdict == "fail"


@pytest.fixture(scope="module")
def pair():
    edmd, kp = haff_dataset()
    return edmd, sbm_dataset()


def test_sbm_and_edmd_of_one_scene_are_paired_and_agree_as_theory_says(pair):
    edmd, sbm = pair
    assert pairs([edmd, sbm], ["e", "s"]) == [(0, 1)]
    v = {c.name: c for c in check_sbm_vs_edmd(edmd, sbm)}
    assert v["sbm-vs-edmd"].verdict == "pass", v["sbm-vs-edmd"]
    assert v["sbm-vs-edmd-tamsd"].verdict == "pass", v["sbm-vs-edmd-tamsd"]
    assert v["sbm-vs-edmd-tamsd"].expected < 0.95  # Xi < 0: the gas's TAMSD lies below the SBM's


def test_gas_tamsd_without_xi_fails_sbm_vs_edmd_tamsd(pair):
    edmd, sbm = pair
    bad = edmd.copy()
    for v in ("tamsd", "tamsd_replica", "tamsd_sem"):
        bad[v] = sbm[v]
    v = {c.name: c for c in check_sbm_vs_edmd(bad, sbm)}
    assert v["sbm-vs-edmd-tamsd"].verdict == "fail", v["sbm-vs-edmd-tamsd"]
    assert v["sbm-vs-edmd"].verdict == "pass"


def test_sbm_of_another_scene_is_not_paired(pair):
    edmd, _ = pair
    assert pairs([edmd, sbm_dataset(eps=0.9)], ["e", "s"]) == []


def test_past_an_hcs_breakdown_later_checks_are_not_applicable():
    v = verdicts(clustered_dataset(t_break=300.0))
    hcs = v["hcs-homogeneous"]
    assert hcs.verdict == "not applicable" and 300 <= hcs.measured <= 400, hcs  # first sample past 300
    for name in ("log-msd", "tamsd-delta-over-t", "tamsd-full-fit", "nonergodic"):
        assert v[name].verdict == "not applicable" and "HCS breakdown" in v[name].reason, v[name]
    # Haff's fit only shrinks its window to the homogeneous part
    assert v["haff-law"].verdict == "pass" and "337]" in v["haff-law"].reason, v["haff-law"]


def test_homogeneous_gas_passes_the_hcs_monitor():
    v = verdicts(clustered_dataset(t_break=math.inf))
    assert v["hcs-homogeneous"].verdict == "pass", v["hcs-homogeneous"]
    assert v["log-msd"].verdict != "not applicable"


def test_generic_study_and_bench_render_with_the_default_marked(tmp_path):
    from gg_taichi.report.speed import default_mask

    for how in ("attr", "variable"):
        ds = study_dataset(default=how)
        mask = default_mask(ds)
        assert mask.sum() == 1 and mask[1, 1], how
    st = tmp_path / "study.nc"
    study_dataset().to_netcdf(st)
    bench = tmp_path / "bench.json"
    bench.write_text(json.dumps(BENCH))
    out, verdict = report.write_report([st], tmp_path / "speed.html", tmp_path / "speed.json", bench=bench)
    page = out.read_text()
    assert "Speed against error" in page and "Performance" in page and "ensemble64-2threads" in page
    assert page.count("data:image/png;base64,") == 4  # study + 3 bench figures
    assert json.loads((tmp_path / "speed.json").read_text())["bench"] == [str(bench)]


def test_cli_bench_option_and_bad_bench_json(tmp_path, capsys):
    from gg_taichi import cli

    st = tmp_path / "study.nc"
    study_dataset(default="variable").to_netcdf(st)
    bench = tmp_path / "bench.json"
    bench.write_text(json.dumps(BENCH))
    assert cli.main(["report", str(st), "-o", str(tmp_path / "p.html"), "--bench", str(bench), "--strict"]) == 0
    assert "id='performance'" in (tmp_path / "p.html").read_text()
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"results": "not a list"}))
    capsys.readouterr()
    assert cli.main(["report", str(st), "-o", str(tmp_path / "q.html"), "--bench", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a benchmark JSON" in err and not (tmp_path / "q.html").exists()


def test_a_combined_sweep_dataset_reports_its_runs(tmp_path):
    import xarray as xr

    runs = []
    for eps in (0.8, 0.9):
        ds, _ = haff_dataset(eps=eps, tamsd=False)
        runs.append(tmp_path / f"sweep--eps{eps}.nc")
        ds.to_netcdf(runs[-1])
    combined = xr.Dataset({"temperature": (("run", "time"), [[1.0], [1.0]])},
                          attrs={"sweep": "restitution.value", "runs": ", ".join(str(r) for r in runs)})
    combined.to_netcdf(tmp_path / "sweep.nc")
    out, _ = report.write_report([tmp_path / "sweep.nc"], tmp_path / "sweep.html", tmp_path / "sweep.json")
    assert [d["dataset"] for d in json.loads((tmp_path / "sweep.json").read_text())["datasets"]] == [
        "sweep--eps0.8", "sweep--eps0.9"]
    runs[1].unlink()
    with pytest.raises(report.ReportError, match="missing"):
        report.write_report([tmp_path / "sweep.nc"], tmp_path / "sweep2.html")
