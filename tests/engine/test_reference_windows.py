"""The engine's collisions equal an independent brute-force reference, in windows.

Hard-sphere dynamics is chaotic, so two codes are compared over windows of 100
collisions started from the same state, repeated along a 1e4-collision run (the three runs in a
job beside the other tests: tests/background.py).  The reference
keeps its pairs' predictions between collisions (~5x faster than searching all pairs every
time); ``test_reference_forms_agree`` holds it to the search of all pairs.
"""

import numpy as np
import pytest

import background
from gg_taichi.engine import Box, ConstantRestitution, ViscoelasticRestitution, pool
from reference_edmd import next_collisions, next_collisions_brute

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

WINDOW = 100


def _same_collisions(w, log, ref, v_tol):
    """The engine's log of window w against the reference's collisions, all at once: the pairs,
    the times to 1e-9 (relative), the velocities after each collision to v_tol."""
    ei, ej = np.asarray(log["i"], dtype=int), np.asarray(log["j"], dtype=int)
    ri, rj = np.array([r[1] for r in ref]), np.array([r[2] for r in ref])
    bad = np.flatnonzero((np.minimum(ei, ej) != ri) | (np.maximum(ei, ej) != rj))
    if bad.size:
        k = bad[0]
        raise AssertionError(f"window {w} collision {k}: engine {tuple(sorted((ei[k], ej[k])))} != "
                             f"reference {(ri[k], rj[k])}")
    tr = np.array([r[0] for r in ref])
    bad = np.flatnonzero(~(np.abs(np.asarray(log["t"]) - tr) <= np.maximum(1e-9 * np.abs(tr), 1e-12)))
    assert not bad.size, (w, bad[0], log["t"][bad[0]], tr[bad[0]])
    swap = (ei != ri)[:, None]  # the engine's i is the reference's j
    ve_i = np.where(swap, log["v_j"], log["v_i"])
    ve_j = np.where(swap, log["v_i"], log["v_j"])
    np.testing.assert_allclose(ve_i, np.array([r[3] for r in ref]), rtol=0, atol=v_tol, err_msg=f"window {w}")
    np.testing.assert_allclose(ve_j, np.array([r[4] for r in ref]), rtol=0, atol=v_tol, err_msg=f"window {w}")


def _windows(box, law, n_windows, seed, window=WINDOW, temperature=1.0):
    eng = pool.edmd(box, law, replicas=1, record_events=window)
    eng.initialize(temperature, "random", seed=seed)
    t = 0.0
    compared = 0
    for w in range(n_windows):
        s = eng.snapshot(t)
        pos, vel = s.position[0], s.velocity[0]
        # velocities agree to round-off amplified by <= 100 chaotic collisions. The worst case is the problem's
        # own conditioning, not either code's: a pair that collides again 3 collisions later (viscoelastic,
        # window 43, on an AMD EPYC) differs by 1.5e-8 v_th, and the reference differs from itself by 0.9-1.5e-8
        # v_th there when its start is moved by 1e-16 (relative); every other collision <= 2e-9. So 1e-7 v_th:
        # a wrong law is ~1e-3 v_th off
        v_tol = 1e-7 * np.sqrt((vel**2).sum(-1).mean())
        ref = next_collisions(pos, vel, box.box_length, box.radius, law, t, window)
        eng.set_state(pos[None], vel[None], t)  # the window starts from this state
        horizon = ref[-1][0]
        eng.advance(horizon * (1 + 1e-9))  # the time tolerance below
        log = eng.event_log()[0]
        assert len(log["t"]) == len(ref) == window, (w, len(log["t"]))
        _same_collisions(w, log, ref, v_tol)
        compared += 1
        t = float(log["t"][-1])
        # move on along the run before the next window
        eng.advance(t)
    return compared


#: the laws of the runs along which windows are compared
ALONG = {"elastic": ConstantRestitution(1.0), "eps0.8": ConstantRestitution(0.8),
         "viscoelastic": ViscoelasticRestitution(0.2, 0.024)}


def windows_along_runs() -> dict:
    """The job (a child process beside the other tests: tests/background.py): law -> the windows compared
    along its run, or the first disagreement's message. N = 64 at the paper's density: L = 16, 8 cells per
    side; 100 windows x 100 collisions."""
    compared = {}
    for name, law in ALONG.items():
        try:
            compared[name] = _windows(Box(64, 16.0), law, n_windows=100, seed=11)
        except AssertionError as exc:
            compared[name] = f"{type(exc).__name__}: {exc}"
    return compared


JOBS = {"reference-windows": background.call("test_reference_windows:windows_along_runs",
                                             job_path=background.paths_of(__file__))}


@pytest.fixture(scope="module")
def along(tmp_path_factory):
    return background.value("reference-windows", JOBS, tmp_path_factory)


@pytest.mark.background("reference-windows")
@pytest.mark.parametrize("law", list(ALONG))
def test_windows_along_a_run(law, along):
    assert along[law] == 100


def test_windows_with_wider_cells():
    """Cells wider than a diameter (cell_factor 1.3: 6 per side): a layer-scan bug once
    missed collisions only there."""
    box, law = Box(64, 16.0), ConstantRestitution(1.0)
    eng = pool.edmd(box, law, record_events=WINDOW, cell_factor=1.3)
    assert eng.grid.cells_per_side == 6
    eng.initialize(1.0, "random", seed=3)
    s = eng.snapshot(0.0)
    ref = next_collisions(s.position[0], s.velocity[0], 16.0, 1.0, law, 0.0, WINDOW)
    eng.advance(ref[-1][0] * (1 + 1e-9))
    log = eng.event_log()[0]
    pairs = [tuple(sorted((int(a), int(b)))) for a, b in zip(log["i"], log["j"])]
    assert pairs == [(i, j) for _, i, j, _, _ in ref]
    np.testing.assert_allclose(log["t"], [r[0] for r in ref], rtol=1e-9)


@pytest.mark.parametrize("box", [Box(8, 5.9), Box(2, 3.9), Box(27, 9.0)],
                         ids=["M=2", "M=1", "M=4"])
def test_windows_small_boxes(box):
    """Boxes with fewer than 3 cells per side use the image-tracking fallback.

    These boxes are dense for their size (phi up to 0.16, a few particles), so
    round-off grows fast (x5 per collision at N = 2, measured): windows of 2
    collisions per particle.
    """
    window = 2 * box.n_particles
    assert _windows(box, ConstantRestitution(0.9), n_windows=30, seed=3, window=window) == 30


def _random_state(n, L, seed):
    """n non-overlapping unit spheres in a periodic box of side L, zero-momentum Gaussian velocities."""
    g = np.random.default_rng(seed)
    x = []
    while len(x) < n:
        c = g.uniform(0.0, L, 3)
        if all(np.linalg.norm((c - y) - L * np.round((c - y) / L)) > 2.0 for y in x):
            x.append(c)
    v = g.standard_normal((n, 3))
    return np.array(x), v - v.mean(0)


@pytest.mark.parametrize("n, L, window", [(64, 16.0, 100), (8, 5.9, 16), (2, 3.9, 4), (4, 16.0, 6)])
def test_reference_forms_agree(n, L, window):
    """The reference that keeps its pairs' predictions gives the collisions of the one that
    searches all pairs at every collision (same pairs; times and velocities within the windows'
    tolerances), in dense boxes and in a dilute one (4 spheres in L = 16: pairs fly past many
    images between collisions, so predictions go stale and are searched again; a horizon of 2 L
    instead of 1.5 L - sigma fails here).  The windows above compare the engine with the fast form."""
    law = ConstantRestitution(0.9)
    x, v = _random_state(n, L, seed=n)
    fast = next_collisions(x, v, L, 1.0, law, 2.0, window)
    brute = next_collisions_brute(x, v, L, 1.0, law, 2.0, window)
    assert [r[1:3] for r in fast] == [r[1:3] for r in brute]
    np.testing.assert_allclose([r[0] for r in fast], [r[0] for r in brute], rtol=1e-9)
    np.testing.assert_allclose([r[3:] for r in fast], [r[3:] for r in brute], rtol=0, atol=1e-8)


def test_reference_detects_a_wrong_law():
    """The comparison can fail: a reference with another eps disagrees."""
    box = Box(64, 16.0)
    with pytest.raises(AssertionError):
        eng_law, ref_law = ConstantRestitution(0.8), ConstantRestitution(0.79)
        eng = pool.edmd(box, eng_law, record_events=WINDOW)
        eng.initialize(1.0, "random", seed=5)
        s = eng.snapshot(0.0)
        ref = next_collisions(s.position[0], s.velocity[0], 16.0, 1.0, ref_law, 0.0, WINDOW)
        eng.advance(ref[-1][0])
        log = eng.event_log()[0]
        for k in range(WINDOW):
            np.testing.assert_allclose(np.sort([log["v_i"][k][0], log["v_j"][k][0]]),
                                       np.sort([ref[k][3][0], ref[k][4][0]]), rtol=1e-8)
