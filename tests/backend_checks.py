"""The engine and the SBM on one backend, in a process of their own: every check of
``tests/test_backends.py`` in one run (Taichi serves one backend per process, and a
SPIR-V compile costs seconds, so the checks are batched into a few subprocesses).

    python tests/backend_checks.py ARCH PRECISION OUT.json [reference]

writes one JSON object of raw results (event logs, fitted times, invariants); the tests
judge them, against the O(N^2) reference and against the CPU's results.  Small scenes:
lavapipe runs compute shaders on the CPU cores.
"""

import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "engine"))

#: every small scene: 64 spheres at the paper's density (L = 16), 2 replicas, the first 100
#: collisions recorded -- one compiled configuration per collision law (a compile costs ~16 s
#: on a CPU, seconds on lavapipe; the offline cache serves the second instance)
SAME_STATE_N, SAME_STATE_L, RECORD, REPLICAS = 64, 16.0, 100, 2


def same_state():
    """(R = 2, N, 3) positions (fcc sites) and velocities, from NumPy alone: identical
    input on every backend."""
    from gg_taichi.engine.edmd import Box
    from gg_taichi.engine.placement import fcc_positions

    box = Box(SAME_STATE_N, SAME_STATE_L)
    g = np.random.default_rng(2026)
    pos = np.stack([fcc_positions(box, 5, r) for r in range(2)])
    vel = g.standard_normal(pos.shape)
    vel -= vel.mean(axis=1, keepdims=True)
    return pos, vel


def _log(eng, r=0):
    log = eng.event_log()[r]
    pairs = [sorted((int(a), int(b))) for a, b in zip(log["i"], log["j"])]
    return pairs, [float(t) for t in log["t"]]


def reference_windows(law_name, law, windows, size, fp):
    """Windows of ``size`` collisions from states along a run: the engine's log and the
    O(N^2) reference's (in f64, from the same state rounded to the working precision)."""
    from gg_taichi.engine import EDMD, Box
    from reference_edmd import next_collisions

    box = Box(SAME_STATE_N, SAME_STATE_L)
    eng = EDMD(box, law, replicas=REPLICAS, record_events=RECORD)
    eng.initialize(1.0, "random", seed=11)
    out = []
    t = 0.0
    for _ in range(windows):
        s = eng.snapshot(t)
        pos, vel = s.position[0].astype(fp), s.velocity[0].astype(fp)
        ref = next_collisions(pos.astype(float), vel.astype(float), box.box_length, box.radius, law, t, size)
        eng.set_state(pos[None], vel[None], t)  # both replicas from it; replica 0 compared
        eng.advance(ref[-1][0] * (1 + 1e-6))
        pairs, times = _log(eng)
        out.append(dict(engine_pairs=pairs, engine_t=times, ref_pairs=[[i, j] for _, i, j, _, _ in ref],
                        ref_t=[float(r[0]) for r in ref]))
        t = times[-1] if times else ref[-1][0]
        eng.advance(t)
    return out


def block_sampling(fp) -> dict:
    """EDMD.advance_samples in blocks of 7 against EDMD.sample: bit-identical positions, velocities, counts."""
    from gg_taichi.engine import EDMD, Box, ConstantRestitution
    from gg_taichi.engine.edmd import SampleBlock

    def make():
        e = EDMD(Box(SAME_STATE_N, SAME_STATE_L), ConstantRestitution(0.8), replicas=REPLICAS)
        e.initialize(1.0, "random", seed=9)
        return e

    grid = np.concatenate([[0.0], np.geomspace(0.05, 40.0, 20)])
    uni = np.arange(grid.size) % 2 == 0
    ref = list(make().sample(grid))
    eng = make()
    same = True
    rows = SampleBlock.uniform_rows(REPLICAS, 7, SAME_STATE_N, fp)
    for k0 in range(0, grid.size, 7):
        sl = slice(k0, k0 + 7)
        us = np.where(uni[sl], np.cumsum(uni[sl]) - 1, -1)
        ls = np.arange(grid[sl].size)
        blk = SampleBlock.allocate(REPLICAS, SAME_STATE_N, us, ls, fp, upos=rows)
        eng.advance_samples(grid[sl], blk)
        u_rows = blk.upos.to_numpy()
        for k, s in enumerate(ref[sl]):
            same &= bool(np.array_equal(blk.lpos[:, k], s.position.astype(fp))
                         and np.array_equal(blk.lvel[:, k], s.velocity.astype(fp))
                         and np.array_equal(blk.lcounts[:, k, 0], s.n_collisions)
                         and (us[k] < 0 or np.array_equal(u_rows[:, us[k]], s.position.astype(fp))))
    return dict(same_bits=same, collisions=int(ref[-1].n_collisions.sum()))


def tamsd_stream(fp) -> dict:
    """The streaming TAMSD of a random walk (2 x 64 walkers, 513 samples, window 64: levels 0-3) against
    analysis.tamsd: the largest relative difference at the exact lags and at the coarse ones."""
    from gg_taichi.analysis.tamsd import lag_levels, tamsd, tamsd_from_traces
    from gg_taichi.engine.tamsd_stream import TamsdStream

    x = np.cumsum(np.random.default_rng(5).normal(size=(2, 513, 64, 3)), axis=1)
    ref = tamsd(x, 1.0, keep_per_particle=True)
    levels = lag_levels(ref.lag_steps, 64)
    st = TamsdStream(2, 64, 513, ref.lag_steps, ref.length_steps, levels, 64, dtype=fp)
    for j0 in range(0, 513, 100):
        st.add(x[:, j0:j0 + 100].astype(fp))
    v = st.values()
    exact = levels == 0
    rel = np.abs(v - ref.per_particle) / np.abs(ref.per_particle)
    got = tamsd_from_traces(v, 1.0, ref.lag_steps, ref.length_steps)
    ok = np.isfinite(ref.mean)
    return dict(exact_rel=float(np.nanmax(rel[..., exact])), nan_same=bool(np.array_equal(np.isnan(v), np.isnan(ref.per_particle))),
                coarse_se=float(np.max(np.abs(got.mean - ref.mean)[ok] / ref.sem[ok])), levels=int(levels.max()))


def main(arch, precision, out_path, only=None):
    """Every check; ``only="reference"``: just what a GPU backend is compared against (the events from one
    state, Haff's tau0, the design flags) -- the CPU's own checks run in-process in tests/engine."""
    from gg_taichi import backend

    t_start = time.perf_counter()
    info = backend.init(arch, precision)
    from gg_taichi.harness import tasks
    from gg_taichi.engine import EDMD, Box, ConstantRestitution, ViscoelasticRestitution
    from gg_taichi.sbm import SBM, SbmLaw, step_constants, step_schedule
    from gg_taichi.theory import kinetic_parameters

    fp = np.float64 if precision == "f64" else np.float32
    res = dict(arch=info.arch, precision=info.precision, loop_limit=info.loop_limit)

    res.setdefault('section_s', []).append(time.perf_counter() - t_start)
    # 1. the O(N^2) reference, eps = 1, 0.8 and the viscoelastic law
    laws = {"elastic": ConstantRestitution(1.0), "eps0.8": ConstantRestitution(0.8),
            "viscoelastic": ViscoelasticRestitution(0.2, 0.024)}
    # the dynamics is chaotic: from the same state two correct codes drift apart by round-off
    # amplified per collision; 50 collisions keep f64 within 1e-9 on these windows (100 reach
    # 5e-6 on the third window, on the CPU as on Vulkan), 20 keep f32 within 2e-4
    size = 50 if precision == "f64" else 20
    full = only != "reference"
    if full:
        res["windows"] = {k: reference_windows(k, law, 3, size, fp) for k, law in laws.items()}

    res.setdefault('section_s', []).append(time.perf_counter() - t_start)
    # 2. events from one given state (compared across backends by the tests)
    pos, vel = same_state()
    eng2 = EDMD(Box(SAME_STATE_N, SAME_STATE_L), ConstantRestitution(0.8), replicas=REPLICAS,
                record_events=RECORD)
    eng2.set_state(pos, vel, 0.0)
    res["design"] = dict(gather=bool(eng2._gather), pad=int(eng2._pad), serial=bool(eng2._serial),
                         records=bool(eng2.st.records))
    res["same_state"] = []
    t_end = 15.0
    eng2.advance(t_end)
    for r in range(2):
        pairs, times = _log(eng2, r)
        res["same_state"].append(dict(pairs=pairs, t=times))

    res.setdefault('section_s', []).append(time.perf_counter() - t_start)
    if full:
        # 3. invariants at eps = 1: no overlap, momentum, energy
        box = Box(SAME_STATE_N, SAME_STATE_L)
        eng = EDMD(box, ConstantRestitution(1.0), replicas=REPLICAS, record_events=RECORD)
        eng.initialize(1.0, "random", seed=4)
        gaps, moms, energies = [], [], []
        for s in eng.sample([0.0, 5.0, 20.0, 40.0]):
            g, p = tasks.invariants(s.position, s.velocity, box.box_length, box.radius)
            gaps.append(g.tolist())
            moms.append(p.tolist())
            energies.append((0.5 * (s.velocity**2).sum(-1).sum(-1)).tolist())
        res["invariants"] = dict(min_gap=gaps, momentum=moms, energy=energies,
                                 collisions=s.n_collisions.tolist())

    res.setdefault('section_s', []).append(time.perf_counter() - t_start)
    # 4. Haff's law: N = 1000, 8 replicas, eps = 0.8 at phi ~ 0.065
    n, eps = 1000, 0.8
    L = (n * 4.0 / 3.0 * math.pi / 0.065) ** (1 / 3)
    kp = kinetic_parameters(n, L, 1.0, 1.0, 1.0, eps)
    eng = EDMD(Box(n, L), ConstantRestitution(eps), replicas=8)
    eng.initialize(1.0, "random", seed=7)
    times = np.linspace(0.0, 0.5 * kp.tau0, 9)
    temps = np.array([(s.velocity**2).sum(-1).mean(-1) / 3.0 for s in eng.sample(times)])  # (time, R)
    # T^(-1/2) = 1 + t / tau0 (Eq. 1): the slope per replica
    slopes = [np.polyfit(times, temps[:, r] ** -0.5, 1)[0] for r in range(8)]
    res["haff"] = dict(tau0_replicas=[1.0 / s for s in slopes], tau0_theory=kp.tau0,
                       tau0_maxwell=kp.tau0_maxwell)

    res.setdefault('section_s', []).append(time.perf_counter() - t_start)
    if full:
        # 5. determinism: the same spec, seed and backend give the same bits
        runs = []
        for _ in range(2):
            eng = EDMD(Box(SAME_STATE_N, SAME_STATE_L), ViscoelasticRestitution(0.2, 0.024), replicas=REPLICAS,
                       record_events=RECORD)
            eng.initialize(1.0, "random", seed=3)
            eng.advance(5.0)
            s = eng.snapshot(5.0)
            runs.append(np.concatenate([s.position.ravel(), s.velocity.ravel()]))
        res["deterministic"] = bool(np.array_equal(runs[0], runs[1]))

        res.setdefault('section_s', []).append(time.perf_counter() - t_start)
        # 6. the SBM's exact MSD (ultraslow law), 10^4 walkers x 2 replicas; exact steps growing 1 % a step
        # from 0.05 (~300, not 2000 uniform ones: 8.8 s -> 2.5 s on lavapipe, the walkers set the power)
        law = SbmLaw(D0=2.0, tau0=25.0, tau_v0=2.0, alpha=0.0)
        m = SBM(2, 10_000, "exact")
        m.start(law, 1)
        t_prev, msd = 0.0, []
        t_sbm = [0.5, 5.0, 20.0, 100.0]
        for t in t_sbm:
            e = step_schedule(t_prev, t, 0.05, 1.01)
            m.run(step_constants(law, e[:-1], e[1:], "exact"))
            r2 = (m.positions() ** 2).sum(-1).ravel()
            msd.append([float(r2.mean()), float(r2.std() / np.sqrt(r2.size))])
            t_prev = t
        res["sbm"] = dict(t=t_sbm, msd=msd)
    res.setdefault('section_s', []).append(time.perf_counter() - t_start)
    # 7. sampling inside the event loop (one launch a block; capped backends: a launch a sample) against
    # EDMD.sample, and the streaming TAMSD against the full-history oracle (on every backend and precision)
    if full or precision == "f32":  # the CPU's f64 runs them in-process (tests/engine)
        res["block_sampling"] = block_sampling(fp)
        res["tamsd_stream"] = tamsd_stream(fp)
    res["wall_s"] = time.perf_counter() - t_start
    with open(out_path, "w") as f:
        json.dump(res, f, default=lambda x: x.item() if hasattr(x, "item") else float(x))


if __name__ == "__main__":
    from fresh_interpreter import exit_without_teardown

    main(*sys.argv[1:5])
    exit_without_teardown()  # Taichi 1.7.4's teardown crashes now and then (fresh_interpreter.py)
