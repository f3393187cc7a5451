"""Stability checks of hard cases on synthetic datasets: each broken invariant fails its own check."""

import numpy as np
import pytest
from report_synthetic import elastic_dataset, haff_dataset

from gg_taichi.report import run_checks


def verdicts(ds):
    return {c.name: c for c in run_checks(ds)}


@pytest.fixture(scope="module")
def good():
    return verdicts(elastic_dataset())


@pytest.mark.parametrize("name", ["run-completed", "no-overlap", "momentum-conserved", "energy-conserved",
                                  "pressure-carnahan-starling"])
def test_correct_elastic_dataset_passes(good, name):
    assert good[name].verdict == "pass", good[name]


@pytest.mark.parametrize("change, name", [
    (dict(min_gap=-1e-9), "no-overlap"),
    (dict(momentum_rel=1e-6), "momentum-conserved"),
    (dict(T_drift=1e-6), "energy-conserved"),
    (dict(Z_factor=1.05), "pressure-carnahan-starling"),
])
def test_broken_invariant_fails_its_check(change, name):
    v = verdicts(elastic_dataset(**change))
    assert v[name].verdict == "fail", v[name]
    others = {n: c.verdict for n, c in v.items() if n != name and c.verdict == "fail"}
    assert not others, others


def test_overlap_tolerance_is_a_few_ulp_of_the_box():
    L = float(elastic_dataset().attrs["spec"].split("box_length: ")[1].split()[0].rstrip("}"))
    assert verdicts(elastic_dataset(min_gap=-2 * np.spacing(L)))["no-overlap"].verdict == "pass"
    assert verdicts(elastic_dataset(min_gap=-1e3 * np.spacing(L)))["no-overlap"].verdict == "fail"
    # an f32 run rounds positions 2^29 times more coarsely
    assert verdicts(elastic_dataset(min_gap=-1e3 * np.spacing(L), precision="f32"))["no-overlap"].verdict == "pass"


def test_pressure_not_applicable_past_freezing_and_tolerance_grows_towards_it():
    v = verdicts(elastic_dataset(phi=0.52))
    assert v["pressure-carnahan-starling"].verdict == "not applicable"
    assert "freezing" in v["pressure-carnahan-starling"].reason
    # 1.5 % off: outside the CS accuracy at phi = 0.1, inside it at phi = 0.49
    assert verdicts(elastic_dataset(phi=0.1, Z_factor=1.015))["pressure-carnahan-starling"].verdict == "fail"
    assert verdicts(elastic_dataset(phi=0.49, Z_factor=1.015))["pressure-carnahan-starling"].verdict == "pass"


def test_incomplete_run_is_reported_not_silent():
    v = verdicts(elastic_dataset(complete=False, reason="replica 0: 1e9 events per particle per unit time "
                                                         "(inelastic collapse); regularise"))
    c = v["collapse-detected"]  # detected and stopped cleanly: the engine did its job (exit 3)
    assert c.verdict == "pass" and "collapse" in c.reason and "stopped early" in c.reason, c
    assert "run-completed" not in v
    # the invariants are judged on the samples before the stop
    assert v["energy-conserved"].verdict == "pass" and v["no-overlap"].verdict == "pass"
    # marked incomplete for a collapse, yet samples after the stop: not a clean stop
    ds = elastic_dataset(complete=False, reason="inelastic collapse")
    ds["temperature"][:, -1] = 1.0
    assert verdicts(ds)["collapse-detected"].verdict == "fail"
    v = verdicts(elastic_dataset(complete=False, reason=""))
    assert v["run-completed"].verdict == "fail" and "no reason recorded" in v["run-completed"].reason


def test_haff_local_tau0_passes_on_haff_and_fails_on_another_exponent():
    ds, kp = haff_dataset(tamsd=False)
    assert verdicts(ds)["haff-local-tau0"].verdict == "pass"
    ds, kp = haff_dataset(tamsd=False, T_exponent=-1.5)
    assert verdicts(ds)["haff-local-tau0"].verdict == "fail"
    ds, kp = haff_dataset(tamsd=False, t_end=100.0)  # T falls only to 0.3 T0: not deep cooling
    assert verdicts(ds)["haff-local-tau0"].verdict == "not applicable"


@pytest.mark.parametrize("off, spread, want", [(0.0, 0.0, "pass"), (0.05, 0.005, "inconclusive"),
                                               (0.05, 0.002, "fail")])
def test_haff_local_tau0_shows_the_interval_its_verdict_turns_on(off, spread, want):
    """One sample of a deep-cooling run off by ``off`` in every replica, and by +-``spread`` between them (the
    jackknife's error). The interval shown, its tolerance and the level its reason names are the ones the verdict
    turns on: within tolerance on a pass; outside it at face value on an inconclusive (it once showed the worst
    interval at the Student-t level, within its tolerance, beside "fails at 4 sigma"); outside it at the
    Student-t level on a fail."""
    ds, kp = haff_dataset(tamsd=False, t_end=1e6)
    k = ds.sizes["time"] - 10
    ds["temperature"][:, k] *= (1 + off) * (1 + spread * np.array([1.0, -1.0, 1.0, -1.0]))
    c = verdicts(ds)["haff-local-tau0"]
    assert c.verdict == want, c
    outside = abs(c.measured / c.expected - 1) > c.tolerance / c.expected
    assert outside == (want != "pass"), c
    assert ("normal)" in c.reason) == (want == "inconclusive"), c.reason



# The real hard cases (experiments/hard-cases/*.yaml, run by the engine) are judged by these checks in
# tests/test_hard_case_specs.py: every case must pass the checks it exists for (dense-lattice-0.45:
# Carnahan-Starling; deep-cooling: momentum and haff-local-tau0; collapse-eps0.2: collapse-detected).
