"""Samples and the momentum drift (gg_taichi/engine/sampling.py): a sample never changes the
event sequence; the round-off drift of the mean velocity is removed past a tolerance."""

import math

import numpy as np
import pytest

from gg_taichi.engine import Box, ConstantRestitution, pool
from gg_taichi.engine.sampling import MOMENTUM_TOLERANCE, drifted_replicas, momentum_tolerance
from gg_taichi.theory import kinetic_parameters


@pytest.mark.slow
def test_sampling_does_not_change_the_event_sequence():
    def run(times):
        eng = pool.edmd(Box(200, 23.4), ConstantRestitution(0.8), replicas=1)
        eng.initialize(1.0, "random", seed=9)
        samples = list(eng.sample(times))
        return samples[-1]

    coarse = run([40.0])
    fine = run(np.linspace(0.0, 40.0, 401))
    assert np.array_equal(coarse.position, fine.position)
    assert np.array_equal(coarse.velocity, fine.velocity)


@pytest.mark.slow
def test_momentum_tolerance_defaults_to_the_precision_and_inf_means_never():
    assert momentum_tolerance("f64") == 1e4 * 2.0**-52 == MOMENTUM_TOLERANCE["f64"]
    assert momentum_tolerance("f32", None) == 1e4 * 2.0**-23
    assert momentum_tolerance("f64", 1e-9) == 1e-9
    assert momentum_tolerance("f64", math.inf) == math.inf
    for bad in (-1e-9, math.nan):
        with pytest.raises(ValueError, match="momentum_tolerance"):
            momentum_tolerance("f64", bad)
    eng = pool.edmd(Box(2, 10.0), ConstantRestitution(1.0))
    assert eng.momentum_tolerance == MOMENTUM_TOLERANCE["f64"]


def test_drift_is_flagged_beyond_the_tolerance_times_the_thermal_speed():
    """moments = (sum of v, sum of |v|^2) over n particles; v_th^2 = <|v|^2> - |<v>|^2."""
    n, tol = 100, 1e-6
    v_drift = np.zeros((3, 3))
    v_th = 2.0
    mean = np.array([[0.0, 0.0, 0.9 * tol * v_th],     # inside the tolerance
                     [0.0, 1.1 * tol * v_th, 0.0],     # beyond it
                     [0.0, 0.0, 0.0]])
    moments = np.concatenate([mean * n, (n * (v_th**2 + (mean**2).sum(-1)))[:, None]], axis=1)
    assert drifted_replicas(moments, v_drift, n, tol).tolist() == [0, 1, 0]
    # a drift measured from the momentum the replica should keep, not from zero
    assert drifted_replicas(moments, mean, n, tol).tolist() == [0, 0, 0]
    assert drifted_replicas(moments, v_drift, n, math.inf).tolist() == [0, 0, 0]


@pytest.mark.slow
def test_deep_cooling_holds_haff_to_1e_minus_40():
    """The paper scene to T/T0 ~ 1e-40 (t = 4e21): local tau0 within 5 % of the fit."""
    kp = kinetic_parameters(1000, 40.0, 1.0, 1.0, 1.0, 0.8)
    eng = pool.edmd(Box(1000, 40.0), ConstantRestitution(0.8), replicas=4)
    eng.initialize(1.0, "random", seed=7)
    times = np.concatenate([[0.0], np.geomspace(1.0, 4e21, 90)])
    T, P = [], []
    for s in eng.sample(times):
        T.append((s.velocity**2).sum(-1).mean(-1) / 3)
        P.append(np.linalg.norm(s.velocity.mean(axis=1), axis=-1) / np.sqrt(T[-1]))
    T, P = np.array(T).mean(1), np.array(P)
    assert T[-1] < 1e-40
    assert eng.stats.drift_removals > 0  # the round-off drift did need removing
    assert P.max() < 1e-10
    x = T ** -0.5  # Haff: T^{-1/2} = 1 + t / tau0
    late = times[1:] > 10 * kp.tau0
    # local tau0 over each pair of samples, pooled into decades (noise of single intervals)
    local = np.diff(times) / np.diff(x)
    decades = np.floor(np.log10(times[1:]))
    per_decade = np.array([np.median(local[(decades == d) & late]) for d in np.unique(decades[late])])
    fit = np.polyfit(times[1:][late], x[1:][late], 1)
    tau0_fit = 1.0 / fit[0]
    assert abs(tau0_fit / kp.tau0 - 1) < 0.05
    assert np.all(np.abs(per_decade / tau0_fit - 1) < 0.05), per_decade
