"""Exact SBM transitions (theory/sbm_transition.py) against an independent fine-step reference (computed in
jobs beside the other tests: tests/background.py)."""

import numpy as np
import pytest

import background
from gg_taichi.theory.sbm_transition import Transition, compose, ou_transition, sbm_transition

# (tau0, tau_v0, D0, alpha): the ultraslow law, two power laws, and the from_edmd viscoelastic law
# (alpha = 1/6 with the leading-order tau0 of the fig3-viscoelastic scene, computed in the test)
ULTRA = (25.0, 2.0, 2.0, 0.0)
POWER_SUB = (25.0, 2.0, 2.0, 0.5)
POWER_SUPER = (10.0, 1.0, 0.5, 1.5)


def _visco_law():
    from gg_taichi import sbm as sbm_mod
    from gg_taichi import specs

    spec = specs.load_spec("experiments/fig3-sbm.yaml")
    law = sbm_mod.law_from_spec(spec.sbm)
    return (law.tau0, law.tau_v0, law.D0, law.alpha)


def _substep_edges(t1, t2, law, n):
    """n substeps uniform in sigma = Lambda(t) + log X(t): none longer than a relaxation time
    tau_v / (n / range) nor than (tau0 + t) (n / range); a smooth map, so the error stays even."""
    tau0, tau_v0, _, alpha = law
    beta = tau0 / tau_v0

    def sig(y):  # y = log X: Lambda + y, convex and increasing
        return (beta * y if alpha == 0 else beta / alpha * np.expm1(alpha * y)) + y

    def dsig(y):
        return beta * np.exp(alpha * y) + 1.0

    y1, y2 = np.log1p(t1 / tau0), np.log1p(t2 / tau0)
    target = np.linspace(sig(y1), sig(y2), n + 1)
    y = np.full(n + 1, y2)  # Newton from above converges monotonically for a convex function
    for _ in range(200):
        step = (sig(y) - target) / dsig(y)
        y = y - step
        if np.all(np.abs(step) <= 1e-16 * np.maximum(1.0, np.abs(y))):
            break
    e = tau0 * np.expm1(y)
    e[0], e[-1] = t1, t2
    return e, sig(y2) - sig(y1)


def _midpoint_reference(t1, t2, law, n):
    """The midpoint-frozen OU scheme on n substeps, composed pairwise (n a power of 2)."""
    tau0, tau_v0, D0, alpha = law
    e, _ = _substep_edges(t1, t2, law, n)
    tm = 0.5 * (e[:-1] + e[1:])
    X = 1.0 + tm / tau0
    steps = ou_transition(np.diff(e), D0 * X ** (alpha - 1.0), tau_v0 * X ** (1.0 - alpha))
    while steps.phi_vv.size > 1:
        steps = compose(Transition(*(c[0::2] for c in steps)), Transition(*(c[1::2] for c in steps)))
    return np.array([c[0] for c in steps])


def _richardson(t1, t2, law):
    """Two Richardson levels (the symmetric scheme's error is even in the step: h^2, h^4),
    from n >= 64 substeps per unit of sigma (relaxation times plus e-folds of X)."""
    _, width = _substep_edges(t1, t2, law, 1)
    n = int(2 ** max(11, np.ceil(np.log2(64 * width))))
    a, b, c = (_midpoint_reference(t1, t2, law, m) for m in (n, 2 * n, 4 * n))
    r1, r2 = (4 * b - a) / 3, (4 * c - b) / 3
    return (16 * r2 - r1) / 15, np.abs(r2 - r1)


def _step(law, t1, h):
    """The step named h from t1: "1e-3 tau_v", "1 tau_v" (the local tau_v(t1)), "10 tau0" or "1e3 tau0"."""
    tau0, tau_v0, _, alpha = law
    tv = tau_v0 * (1 + t1 / tau0) ** (1 - alpha)
    return {"1e-3 tau_v": 1e-3 * tv, "1 tau_v": tv, "10 tau0": 10 * tau0, "1e3 tau0": 1e3 * tau0}[h]


def _cases() -> dict:
    """case id -> (law: a tuple, or None for the from_edmd law, t1, h, slow)."""
    cases = {}
    for name, law in (("ultraslow", ULTRA), ("power-0.5", POWER_SUB), ("power-1.5", POWER_SUPER),
                      ("from_edmd-visco", None)):
        for t1 in (0.0, 40.0, 5000.0):
            for h in ("1e-3 tau_v", "1 tau_v", "10 tau0", "1e3 tau0"):
                if name == "power-1.5" and h == "1e3 tau0":
                    continue  # 10^5-10^6 relaxation times in one step: a reference beyond reach
                slow = (name, t1, h) == ("power-1.5", 5000.0, "10 tau0")  # a 10 s reference (2^20 substeps)
                cases[f"{name}-t1={t1:g}-{h.replace(' ', '')}"] = (law, t1, h, slow)
    return cases


CASES = _cases()


def references(ids: list) -> dict:
    """The job (a child process beside the other tests: tests/background.py): case id -> the Richardson
    reference and its spread (lists of phi and Sigma's entries)."""
    out = {}
    for case in ids:
        law, t1, h, _ = CASES[case]
        law = law or _visco_law()
        ref, spread = _richardson(t1, t1 + _step(law, t1, h), law)
        out[case] = [ref.tolist(), spread.tolist()]
    return out


#: the references, in two jobs: the slow case's own, so that make test-fast does not wait for it
JOBS = {f"sbm-transition-references{'-slow' if slow else ''}":
        background.call("test_sbm_transition:references", [c for c, v in CASES.items() if v[3] == slow],
                        job_path=background.paths_of(__file__)) for slow in (False, True)}


def _job(case):
    return f"sbm-transition-references{'-slow' if CASES[case][3] else ''}"


@pytest.mark.parametrize("case", [pytest.param(c, id=c, marks=[pytest.mark.background(_job(c))]
                                               + ([pytest.mark.slow] if v[3] else [])) for c, v in CASES.items()])
def test_transition_against_fine_step_reference(case, tmp_path_factory):
    """phi and Sigma to 1e-10 relative for steps from 1e-3 tau_v(t1) to 1e3 tau0."""
    law, t1, h, _ = CASES[case]
    law = law or _visco_law()
    step = _step(law, t1, h)
    ref, spread = (np.array(a) for a in background.value(_job(case), JOBS, tmp_path_factory)[case])
    got = np.array(sbm_transition(t1, t1 + step, *law))
    # a reference that is not converged would make the comparison meaningless: the first
    # Richardson level already agrees between n and 2n (the second removes h^4 on top)
    assert np.all(spread <= 1e-9 * np.abs(ref)), (spread / np.abs(ref))
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=0)
    if law[3] == 0.0:  # the closed form and the quadrature agree to round-off
        num = np.array(sbm_transition(t1, t1 + step, *law, method="numeric"))
        np.testing.assert_allclose(got, num, rtol=1e-12, atol=0)


@pytest.mark.parametrize("h", [1e-4, 0.3, 2.0, 50.0])
@pytest.mark.parametrize("t1", [0.0, 7.0])
def test_constant_coefficients_reduce_to_the_ou_step(h, t1):
    """alpha = 1 (D = D0, tau_v = tau_v0): the quadrature equals the closed OU transition;
    and the ultraslow closed form tends to it for tau0 -> infinity at fixed tau_v0."""
    ou = np.array(ou_transition((t1 + h) - t1, 1.5, 2.0))  # the step the times represent
    np.testing.assert_allclose(np.array(sbm_transition(t1, t1 + h, 3.0, 2.0, 1.5, 1.0)), ou, rtol=2e-13)
    # ultraslow with tau0 = 1e9 tau_v0: coefficients change by h/tau0 over the step
    big = np.array(sbm_transition(t1, t1 + h, 2e9, 2.0, 1.5, 0.0))
    np.testing.assert_allclose(big, ou, rtol=1e-6 * max(1.0, h))


def test_transition_composes_and_matches_the_moments():
    """Two half steps compose to the whole step; <v^2>(t) from the transition is the theory's."""
    from gg_taichi.theory import sbm_msd, sbm_velocity_variance

    law = ULTRA
    whole = np.array(sbm_transition(10.0, 300.0, *law))
    halves = np.array(compose(sbm_transition(10.0, 77.0, *law), sbm_transition(77.0, 300.0, *law)))
    np.testing.assert_allclose(halves, whole, rtol=1e-13)
    # from a thermal start at t = 0: <v^2>(t) = phi_vv^2 v0^2 + Sigma_vv, MSD/3 = phi_xv^2 v0^2 + Sigma_xx
    tau0, tau_v0, D0, _ = law
    w0 = D0 / tau_v0
    tr = sbm_transition(0.0, np.array([1.0, 50.0, 2000.0]), *law)
    np.testing.assert_allclose(tr.phi_vv**2 * w0 + tr.var_v, sbm_velocity_variance([1.0, 50.0, 2000.0], *law[:3]),
                               rtol=1e-13)
    np.testing.assert_allclose(3 * (tr.phi_xv**2 * w0 + tr.var_x), sbm_msd([1.0, 50.0, 2000.0], *law[:3]),
                               rtol=1e-12)


def test_beta_one_is_regular_and_errors():
    tr = np.array(sbm_transition(1.0, 9.0, 2.0, 2.0, 1.0))  # beta = 1
    num = np.array(sbm_transition(1.0, 9.0, 2.0, 2.0, 1.0, method="numeric"))
    assert np.all(np.isfinite(tr))
    np.testing.assert_allclose(tr, num, rtol=1e-13)
    for method in ("analytic", "numeric"):  # no steps: empty arrays
        assert sbm_transition(np.zeros(0), np.zeros(0), 2.0, 2.0, 1.0, method=method).var_x.shape == (0,)
    with pytest.raises(ValueError, match="alpha = 0 only"):
        sbm_transition(0.0, 1.0, 2.0, 2.0, 1.0, alpha=0.5, method="analytic")
    with pytest.raises(ValueError, match="0 <= t1 <= t2"):
        sbm_transition(2.0, 1.0, 2.0, 2.0, 1.0)
