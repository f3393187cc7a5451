"""The engine's collisions equal an independent brute-force reference, in windows.

Hard-sphere dynamics is chaotic, so two codes are compared over windows of 100
collisions started from the same state, repeated along a 1e4-collision run.
"""

import numpy as np
import pytest

from gg_taichi.engine import Box, ConstantRestitution, ViscoelasticRestitution, pool
from reference_edmd import next_collisions

pytestmark = pytest.mark.slow  # engine runs, subprocesses or a browser: make test-fast leaves them out

WINDOW = 100


def _windows(box, law, n_windows, seed, window=WINDOW, temperature=1.0):
    eng = pool.edmd(box, law, replicas=1, record_events=window)
    eng.initialize(temperature, "random", seed=seed)
    t = 0.0
    compared = 0
    for w in range(n_windows):
        s = eng.snapshot(t)
        pos, vel = s.position[0], s.velocity[0]
        # velocities agree to round-off amplified by <= 100 chaotic collisions:
        # measured worst case 1.2e-9 v_th (grazing impacts), so 1e-8 v_th
        v_tol = 1e-8 * np.sqrt((vel**2).sum(-1).mean())
        ref = next_collisions(pos, vel, box.box_length, box.radius, law, t, window)
        eng.set_state(pos[None], vel[None], t)  # the window starts from this state
        horizon = ref[-1][0]
        eng.advance(horizon * (1 + 1e-9))  # the time tolerance below
        log = eng.event_log()[0]
        assert len(log["t"]) == len(ref) == window, (w, len(log["t"]))
        for k, (tr, i, j, vi, vj) in enumerate(ref):
            a, b = sorted((int(log["i"][k]), int(log["j"][k])))
            assert (a, b) == (i, j), f"window {w} collision {k}: engine {(a, b)} != reference {(i, j)}"
            assert log["t"][k] == pytest.approx(tr, rel=1e-9), (w, k)
            ve_i, ve_j = (log["v_i"][k], log["v_j"][k]) if log["i"][k] == i else (log["v_j"][k], log["v_i"][k])
            np.testing.assert_allclose(ve_i, vi, rtol=0, atol=v_tol)
            np.testing.assert_allclose(ve_j, vj, rtol=0, atol=v_tol)
        compared += 1
        t = float(log["t"][-1])
        # move on along the run before the next window
        eng.advance(t)
    return compared


@pytest.mark.parametrize("law", [ConstantRestitution(1.0), ConstantRestitution(0.8),
                                 ViscoelasticRestitution(0.2, 0.024)],
                         ids=["elastic", "eps0.8", "viscoelastic"])
def test_windows_along_a_run(law):
    # N = 64 at the paper's density: L = 16, 8 cells per side; 100 windows x 100 collisions
    assert _windows(Box(64, 16.0), law, n_windows=100, seed=11) == 100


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
