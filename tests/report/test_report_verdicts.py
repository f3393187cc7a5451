"""Verdicts that say what is known: pass, fail, inconclusive, and incomplete runs.

A check decides when its verdict is the same with the error at face value (3 sigma) and at the
Student-t level of an error estimated from R replicas; otherwise it is inconclusive and names
the ensemble that would decide it.  A run that stopped early is incomplete unless its spec
declares the stop.  Each rule is shown both ways: a correct small run must not fail, a
corrupted one must.
"""

import math
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr
from scipy import stats

from report_synthetic import elastic_dataset
from scenes import haff_small, run

from gg_taichi import report, specs
from gg_taichi.report.common import decide
from gg_taichi.report.page import dataset_verdict, worst


# ------------------------------------------------------------------ the rule, on analytic cases
def t_level(R):
    return float(stats.t.ppf(1 - 0.0027 / 2, R - 1))


def test_a_check_decided_at_both_levels_keeps_its_verdict():
    # deviation 2 sigma: passes at 3 and at 236 sigma; 500 sigma: fails at both
    assert decide(lambda k: 2.0 <= k, 2) == ("pass", "")
    assert decide(lambda k: 500.0 <= k, 2) == ("fail", "")
    # an error with no replica spread behind it (None, one replica): never inconclusive
    assert decide(lambda k: 5.0 <= k, None) == ("fail", "")
    assert decide(lambda k: 5.0 <= k, 1) == ("fail", "")


def test_a_verdict_that_hinges_on_the_level_is_inconclusive_and_names_the_ensemble():
    v, note = decide(lambda k: 5.0 <= k, 2)  # a 5-sigma deviation: fails at 3, passes at 236
    assert v == "inconclusive" and "2 give a 236-sigma Student-t level" in note
    # the remedy, computed independently: the first R whose t level, with the error shrunk as
    # 1/sqrt(R), no longer covers the deviation (at 3 sigma it is excluded already)
    need = next(r for r in range(3, 1000) if 5.0 > t_level(r) * math.sqrt(2 / r))
    assert f"about {need} replicas resolve this" in note
    # the other way round (a separation that must exceed the error): passes at 3, fails at 236
    v, note = decide(lambda k: 5.0 > k, 2)
    assert v == "inconclusive" and "passes at 3 sigma but fails at 236" in note


def test_bonferroni_levels_are_shared_over_the_tests():
    # 4 sigma over 100 tests is within the face-value level 4.2 (Bonferroni) but not 3
    assert decide(lambda k: 4.0 <= k, None, n_tests=100) == ("pass", "")
    assert decide(lambda k: 4.0 <= k, None) == ("fail", "")


def test_overall_order():
    assert worst(["pass", "inconclusive", "fail", "incomplete"]) == "fail"
    assert worst(["pass", "inconclusive", "incomplete"]) == "incomplete"
    assert worst(["pass", "not applicable", "inconclusive"]) == "inconclusive"
    assert worst(["pass", "not applicable"]) == "pass"
    assert worst(["not applicable"]) == worst([]) == "not applicable"


# ------------------------------------------------------------------ a real 2-replica run
SCENE = haff_small("haff-small-r2", replicas=2, trajectories=True)


@pytest.fixture(scope="module")
def two_replicas(tmp_path_factory):
    return run(SCENE, tmp_path_factory.mktemp("r2") / "r2.nc")


def checks_of(path_or_ds):
    ds = report.load(path_or_ds) if not isinstance(path_or_ds, xr.Dataset) else path_or_ds
    return {c.name: c for c in report.run_checks(ds)}


@pytest.mark.slow
def test_a_correct_two_replica_run_is_inconclusive_not_failed(two_replicas, tmp_path):
    checks = checks_of(two_replicas)
    assert not [c for c in checks.values() if c.verdict == "fail"], checks
    undecided = [c for c in checks.values() if c.verdict == "inconclusive"]
    assert undecided, "a 2-replica run leaves some check undecided"
    for c in undecided:  # each names its remedy
        assert "replicas resolve this" in c.reason, c
    # the page and --strict: inconclusive is not a failure
    proc = subprocess.run([sys.executable, "-m", "gg_taichi.cli", "report", str(two_replicas), "-o",
                           str(tmp_path / "r.html"), "--strict"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "(verdict: inconclusive)" in proc.stderr, proc.stderr


def _corrupt(path, tmp_path, **changes):
    with xr.open_dataset(path) as src:
        ds = src.load()
    for name, fn in changes.items():
        ds[name] = fn(ds)
    out = tmp_path / "bad.nc"
    ds.to_netcdf(out)
    return out


@pytest.mark.slow
def test_a_corrupted_two_replica_run_still_fails(two_replicas, tmp_path):
    # T ~ t^-0.2 instead of Haff's t^-2 (a gas that hardly cools): tau0 ~ 150 times theory's with a replica
    # spread that shrinks with it, some 3000 sigma off, far beyond even the 236-sigma level of R = 2.  A milder
    # T ~ t^-1 is only ~100 sigma off (1 % spread over 2 replicas): inconclusive, rightly, at R = 2
    bad = _corrupt(two_replicas, tmp_path, temperature=lambda ds: ds.temperature ** 0.1)
    assert checks_of(bad)["haff-law"].verdict == "fail"
    # an ergodic gas would have <delta^2> = <R^2>: give the TAMSD the ensemble MSD's value
    with xr.open_dataset(two_replicas) as good:
        lag = good.lag.values
        r2 = np.array([np.interp(lag, good.time.values, r) for r in good.msd.values]).mean(0)
    bad = _corrupt(two_replicas, tmp_path, tamsd=lambda ds: ds.tamsd * 0 + r2[None, :])
    assert checks_of(bad)["nonergodic"].verdict == "fail"


@pytest.mark.slow
def test_velocity_correlations_far_from_every_candidate_never_pass(two_replicas, tmp_path):
    # the decay of <v(0).v(t)> sets beta: stretch the time axis of the velocities by 3 (beta / 3)
    good = checks_of(two_replicas)["tau-v-candidate"]
    assert good.verdict in ("pass", "inconclusive"), good
    with xr.open_dataset(two_replicas) as src:
        ds = src.load()
    v = ds.velocity.values
    t = ds.time.values
    # v(t) of a slower decay: sample the measured velocities at t/3 (per replica, particle, component)
    slow = np.empty_like(v)
    for r in range(v.shape[0]):
        flat = v[r].reshape(len(t), -1)
        slow[r] = np.stack([np.interp(t / 3, t, col) for col in flat.T], axis=1).reshape(v[r].shape)
    ds["velocity"] = (ds.velocity.dims, slow)
    out = tmp_path / "slow.nc"
    ds.to_netcdf(out)
    bad = checks_of(out)["tau-v-candidate"]
    # beta / 3 is tens of face-value sigma from every candidate, but 2 replicas give a 236-sigma level
    # that no beta in [0, 11] can exceed: the check cannot fail at R = 2, and must not pass
    assert bad.verdict == "inconclusive" and "fails at 3 sigma" in bad.reason, bad
    # with the same beta and error from 8 replicas the deviation is decisive: fail
    from gg_taichi.report.checks import TAU_V_MODEL_ACCURACY

    dev, err = abs(bad.measured - bad.expected), bad.error
    v, _ = decide(lambda k: dev <= math.hypot(k * err, TAU_V_MODEL_ACCURACY * bad.expected), 8)
    assert v == "fail"


# ------------------------------------------------------------------ incomplete runs
COLLAPSE = "replica 0: simulated time stalls while events run (inelastic collapse); set restitution.tc"


def _with_expect(ds, expect=True):
    text = ds.attrs["spec"] + ("expect:\n  stop: collapse\n" if expect else "")
    ds.attrs["spec"] = specs.parse_spec(text).to_yaml()
    return ds


@pytest.mark.slow
def test_a_stopped_run_is_incomplete_and_fails_strict(tmp_path):
    ds = elastic_dataset(complete=False, reason=COLLAPSE)
    checks = list(report.run_checks(ds))
    assert not [c for c in checks if c.verdict == "fail"]  # the samples before the stop are fine
    assert dataset_verdict(ds, checks) == "incomplete"
    path = tmp_path / "stopped.nc"
    ds.to_netcdf(path)
    proc = subprocess.run([sys.executable, "-m", "gg_taichi.cli", "report", str(path), "-o", str(tmp_path / "s.html"),
                           "--strict"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 4 and "(verdict: incomplete)" in proc.stderr, proc.stderr


def test_a_declared_stop_passes_when_detected_and_fails_when_missing():
    ds = _with_expect(elastic_dataset(complete=False, reason=COLLAPSE))
    checks = list(report.run_checks(ds))
    assert {c.name: c.verdict for c in checks}["collapse-detected"] == "pass"
    assert dataset_verdict(ds, checks) == "pass"
    # declared, but the run reached t_end: the collapse the case exists for was not detected
    ds = _with_expect(elastic_dataset())
    checks = {c.name: c for c in report.run_checks(ds)}
    assert checks["collapse-detected"].verdict == "fail" and "reached t_end" in checks["collapse-detected"].reason
    # declared, stopped, but not cleanly (samples after the stop): fail, not pass
    ds = _with_expect(elastic_dataset(complete=False, reason=COLLAPSE))
    ds["temperature"][:, -1] = 1.0
    assert dataset_verdict(ds, list(report.run_checks(ds))) == "fail"


class _BetaFit(dict):
    """What check_tau_v reads of a velocity-decay fit: beta, its error, the window."""

    def __init__(self, beta, err):
        super().__init__(beta=beta)
        self.err, self.window = err, (1.0, 100.0)

    def error(self, key):
        return self.err


class _Homogeneous:
    def gate(self, *args):
        return None


@pytest.mark.parametrize("offset, err, R, want, says", [
    (0.0, 0.05, 4, "inconclusive", "telling '"),  # beta agrees; the next candidate is undecided at R = 4
    (0.5, 0.01, 4, "fail", "fails: beta is"),  # far from every candidate
    (0.5, 0.0, 1, "fail", "% accuracy (+) 3 sigma of its error"),  # one replica, no error: no 1e298 sigma
])
def test_tau_v_notes_say_which_question_is_open(monkeypatch, offset, err, R, want, says):
    """The agreement with a candidate and the telling of it from the next are two questions: the note of an
    inconclusive check names the second, so "passes at 3 sigma but fails at 9.22" is not read as the first; a fail
    gives the relative distance beyond the kinetic theory's accuracy."""
    from report_synthetic import haff_dataset

    from gg_taichi.report import checks

    ds, kp = haff_dataset(tamsd=False, R=R)
    betas = {n: kp.tau0 / v for n, v in kp.tau_v_candidates.items()}
    name = min(betas, key=betas.get)
    gap = min(abs(b - betas[name]) for n, b in betas.items() if n != name)
    # inconclusive case: the next candidate 5 errors away (resolved at 3 sigma, not at 9.22)
    e = gap / 5 if want == "inconclusive" else err
    beta = betas[name] * (1 + offset)
    monkeypatch.setattr(checks, "supported_tau_v", lambda ds, kp: (name, _BetaFit(beta, e)))
    ds["velocity"] = (("replica", "time"), np.zeros((R, ds.sizes["time"])))
    c = checks.check_tau_v(ds, None, kp, _Homogeneous())
    assert c.verdict == want and says in c.reason, c


@pytest.mark.parametrize("deviation, want, level", [(0.1, "pass", "t"), (0.8, "inconclusive", "face"),
                                                    (3.0, "fail", "t")])
def test_agree_shows_the_tolerance_its_verdict_turns_on(deviation, want, level):
    """err 0.2 and a model accuracy 0.3 at R = 4: the tolerance is 0.67 at face value (3 sigma) and 1.87 at the
    Student-t level (9.22). An inconclusive deviation of 0.8 lies outside the tolerance shown (it once showed 1.87
    beside "fails at 3 sigma"); a pass lies within the Student-t one, a fail outside it."""
    from gg_taichi.report.common import agree

    from gg_taichi.report.common import level_text

    v, tol, note = agree(deviation, 0.2, 0.3, 4)
    k = 3.0 if level == "face" else t_level(4)
    assert v == want and tol == pytest.approx(math.hypot(k * 0.2, 0.3)), (v, tol, note)
    assert (deviation > tol) == (want != "pass")
    # the reason's words name the same level
    assert level_text(4, v).startswith("3 sigma at face value" if level == "face" else "9.22 sigma"), level_text(4, v)
