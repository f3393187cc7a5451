"""``make bench``: event-driven engine speed, measured side by side in one run.

Each case runs in its own process (Taichi's thread count is fixed at init),
runs one untimed warm-up repetition (the first after a compile is ~10-30 %
slow), repeats its measurement >= 5 times and reports medians with the spread
(min-max); compile time is measured apart, cold (empty offline cache) and
warm (offline cache filled by the cold run).  Results go to a JSON file and a
table on stdout.

Cases (issue 2): the paper scene (N = 1000, phi = 0.0654, eps = 0.8); elastic
at phi = 0.0654 with N = 1e3, 1e5, 1e6; 64 replicas of the paper scene on 1
and 2 threads.  SBM (issue 17): 10^6 walkers, exact and Euler steps on 2 threads, and the
exact kernel on 1 thread interleaved with the plain NumPy update (:func:`numpy_exact_steps`)
on 1 thread, the baseline a user would write.  Start-up (issue 19): the wall time of a whole
``gg-taichi run`` of a tiny spec (:data:`STARTUP_SPEC`) in a subprocess, cold (an empty offline
cache, a fresh one per run) and warm (the cache the first cold run filled): what every run pays
before its physics (imports, ``ti.init``, Taichi's AST transform and LLVM compile or cache load).
Report (issue 16): a whole ``gg-taichi report`` of the default experiment's dataset (:mod:`.report`). The card's
speed, a fixed pure-Python loop, is timed at the start and at the end (:func:`card_speed`).
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..files import OutputError, atomic_write, check_outputs
from .machine import CARD_SPEED_LOOP, card_speed, cpu_model, timed_cli
from .report import REPORT_CASE, REPORT_SPEC, measure_report
from .report import table_line as report_line

PHI_PAPER_L_PER_N13 = 40.0 / 1000 ** (1 / 3)  # L = 40 for N = 1000: phi = 0.0654

#: every timed repetition lasts at least this long (sub-runs are added until it does)
MIN_WALL_S = 0.3

CASES = {
    # name: (N, eps, replicas, threads, collisions per replica per sub-run)
    "paper-eps0.8": (1000, 0.8, 1, 1, 300_000),
    "elastic-1e3": (1000, 1.0, 1, 1, 500_000),
    "elastic-1e4": (10_000, 1.0, 1, 1, 500_000),
    "elastic-1e5": (100_000, 1.0, 1, 1, 500_000),
    "elastic-1e6": (1_000_000, 1.0, 1, 1, 300_000),
    "ensemble64-1thread": (1000, 0.8, 64, 1, 40_000),
    "ensemble64-2threads": (1000, 0.8, 64, 2, 40_000),
}


#: sampling overhead: the paper scene (4 replicas, 1 thread) sampled at unit time steps
SAMPLING_CASE = ("sampling-paper-R4", 1000, 0.8, 4, 2000)

SBM_CASES = {  # name: (walkers, integrator, threads)
    "sbm-exact-1e6": (1_000_000, "exact", 2),
    "sbm-euler-1e6": (1_000_000, "euler", 2),
}
#: the Taichi exact kernel and the plain NumPy update on one thread each, interleaved in one
#: process (repetition by repetition, so a load change on the shared machine hits both)
SBM_SIDE_BY_SIDE = ("sbm-exact-vs-numpy-1e6", 1_000_000)
#: steps per timed SBM repetition (10^6 walkers: >= 0.3 s even at 10^8 particle-steps/s)
SBM_STEPS = 30

#: warm kernel compiles timed (children on the offline cache the cold one filled), the median reported
WARM_COMPILES = 3

#: the start-up case: a tiny run whose physics takes milliseconds (the paper's scene, N = 1000,
#: L = 40, eps = 0.8, to t = 10 with 5 log samples, one replica, no trajectories)
STARTUP_CASE = "startup"
STARTUP_SPEC = """name: bench-startup
system: {n_particles: 1000, box_length: 40.0}
restitution: {law: constant, value: 0.8}
sampling: {t_end: 10.0, log_samples: 5}
replicas: 1
seed: 1
backend: {arch: cpu}
"""


def _startup_run(spec_path: Path, out_path: Path, cache_dir: str) -> dict:
    """One ``gg-taichi run`` of the start-up spec in a fresh process with its offline cache in
    cache_dir: wall and CPU seconds of the whole process, and the run's collisions."""
    wall, cpu = timed_cli(["run", spec_path, "-o", out_path, "--force", "--no-progress"], STARTUP_CASE,
                          "gg-taichi run", env=dict(TI_OFFLINE_CACHE_FILE_PATH=cache_dir, GG_TAICHI_THREADS=""))
    import netCDF4

    with netCDF4.Dataset(out_path) as ds:
        collisions = int(ds.getncattr("collisions"))
    return dict(wall_s=wall, cpu_s=cpu, collisions=collisions)


def measure_startup(repeats: int) -> dict:
    """Wall time of ``gg-taichi run`` of :data:`STARTUP_SPEC`: ``repeats`` cold runs, each with a
    fresh empty offline cache, then ``repeats`` warm runs on the cache the first cold run filled;
    medians with min-max, the CPU model and the load average."""
    with tempfile.TemporaryDirectory(prefix="gg-taichi-startup-") as tmp:
        tmp = Path(tmp)
        spec = tmp / "startup.yaml"
        spec.write_text(STARTUP_SPEC)
        cold = []
        for k in range(repeats):
            cache = tmp / f"cache-cold-{k}"
            cache.mkdir()
            cold.append(_startup_run(spec, tmp / "cold.nc", str(cache)))
        warm_cache = tmp / "cache-cold-0"  # the first cold run filled it (repeats >= 1: the CLI's rule)
        warm = [_startup_run(spec, tmp / "warm.nc", str(warm_cache)) for _ in range(repeats)]
    collisions = {r["collisions"] for r in cold + warm}
    if len(collisions) != 1:  # same spec and seed: the same bits, cold or warm
        raise RuntimeError(f"bench case {STARTUP_CASE}: runs of one spec gave different collision counts "
                           f"{sorted(collisions)}")

    def stats(runs, key):
        values = [r[key] for r in runs]
        return statistics.median(values), min(values), max(values)

    doc = dict(case=STARTUP_CASE, n_particles=1000, restitution=0.8, replicas=1, t_end=10.0,
               collisions=collisions.pop(), repeats=repeats, cpu_model=cpu_model(),
               load_average=os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
               runs_cold=cold, runs_warm=warm)
    for name, runs in (("cold", cold), ("warm", warm)):
        doc[f"{name}_s"], doc[f"{name}_s_min"], doc[f"{name}_s_max"] = stats(runs, "wall_s")
        doc[f"{name}_cpu_s"] = stats(runs, "cpu_s")[0]
    return doc


def numpy_exact_steps(x, v, coef, rng) -> None:
    """The exact SBM update as a user would write it in NumPy (vectorised over walkers).

    x, v: (M, 3) float64, updated in place; coef: (K, 6) from :func:`gg_taichi.sbm.step_constants`;
    rng: ``np.random.default_rng`` (its ziggurat normals).  The baseline of ``make bench``.
    """
    for a, drift, sd_v, c, sd_x, _h in coef:
        zv = rng.standard_normal(x.shape)
        zx = rng.standard_normal(x.shape)
        x += drift * v + c * zv + sd_x * zx
        v *= a
        v += sd_v * zv


def _sbm_setup():
    from ..sbm import SbmLaw, step_schedule

    law = SbmLaw(2.0, 25.0, 2.0, 0.0)
    edges = step_schedule(0.0, SBM_STEPS * 0.05, 0.05)
    return law, edges


def _measure_sbm(name: str, repeats: int) -> dict:
    """Particle-steps per second of the SBM integrators (paper Eq. 8), 2 threads."""
    from .. import backend

    m_walkers, integrator, threads = SBM_CASES[name]
    info = backend.init("cpu", "f64", threads=threads)
    from ..sbm import SBM, step_constants

    law, edges = _sbm_setup()
    t0 = time.perf_counter()
    model = SBM(1, m_walkers, integrator)
    model.start(law, 0)
    coef = step_constants(law, edges[:-1], edges[1:], integrator)
    model.run(coef[:1])
    model.positions()
    compile_s = time.perf_counter() - t0
    model.run(coef)  # untimed warm-up repetition
    rates = []
    for _ in range(repeats):
        w0 = time.perf_counter()
        model.run(coef)
        model.positions()
        rates.append(len(coef) * m_walkers / (time.perf_counter() - w0))
    return dict(case=name, walkers=m_walkers, integrator=integrator, threads=threads, compile_s=compile_s,
                particle_steps_per_s=statistics.median(rates), particle_steps_per_s_min=min(rates),
                particle_steps_per_s_max=max(rates), repeats=repeats, arch=info.arch)


def _measure_sbm_side_by_side(repeats: int) -> dict:
    """The Taichi exact kernel on 1 thread against :func:`numpy_exact_steps` on 1 thread,
    alternating repetitions in one process; the speed-up is the median of the per-pair ratios."""
    from .. import backend

    name, m_walkers = SBM_SIDE_BY_SIDE
    info = backend.init("cpu", "f64", threads=1)
    from ..sbm import SBM, step_constants

    law, edges = _sbm_setup()
    coef = step_constants(law, edges[:-1], edges[1:], "exact")
    model = SBM(1, m_walkers, "exact")
    model.start(law, 0)
    model.run(coef)  # compile and warm up
    rng = np.random.default_rng(0)
    x, v = model.positions()[0], model.velocities()[0]
    numpy_exact_steps(x, v, coef[:2], rng)  # warm-up (page faults of the temporaries)
    tai, npy = [], []
    for _ in range(repeats):
        w0 = time.perf_counter()
        model.run(coef)
        model.positions()
        tai.append(len(coef) * m_walkers / (time.perf_counter() - w0))
        w0 = time.perf_counter()
        numpy_exact_steps(x, v, coef, rng)
        npy.append(len(coef) * m_walkers / (time.perf_counter() - w0))
    ratios = [a / b for a, b in zip(tai, npy)]

    def entry(label, rates):
        return dict(case=f"{name}:{label}", walkers=m_walkers, integrator=label, threads=1,
                    particle_steps_per_s=statistics.median(rates), particle_steps_per_s_min=min(rates),
                    particle_steps_per_s_max=max(rates), repeats=repeats, arch=info.arch)

    return dict(case=name, entries=[entry("exact-1thread", tai), entry("numpy-exact", npy)],
                speedup_per_core=statistics.median(ratios), speedup_min=min(ratios), speedup_max=max(ratios),
                load_average=os.getloadavg()[0] if hasattr(os, "getloadavg") else None)


def _measure_sampling(repeats: int, cell_factor: float) -> dict:
    """Host time per sample beyond the event loop: what closely spaced samples cost
    (the uniform grid of the TAMSD takes 10^4 of them)."""
    from .. import backend

    name, n, eps, replicas, samples = SAMPLING_CASE
    info = backend.init("cpu", "f64", threads=1)
    from ..engine import EDMD, Box, ConstantRestitution

    eng = EDMD(Box(n, PHI_PAPER_L_PER_N13 * n ** (1 / 3)), ConstantRestitution(eps), replicas=replicas,
               cell_factor=cell_factor)
    from ..engine.edmd import SampleBlock

    grid = np.arange(1.0, samples + 1.0)
    rows = None
    per_sample, loop_share, per_sample_block = [], [], []
    for rep in range(repeats):
        eng.initialize(1.0, "random", seed=1 + rep)
        list(eng.sample([0.0]))  # compiles the sampling kernels
        loop0 = eng.stats.wall_s
        w0 = time.perf_counter()
        for _ in eng.sample(grid):
            pass
        wall = time.perf_counter() - w0
        loop = eng.stats.wall_s - loop0
        per_sample.append((wall - loop) / samples)
        loop_share.append(loop / wall)
        # the same events with no sample (the event loop alone), then sampled in blocks inside the loop
        # (EDMD.advance_samples: 256 uniform samples a launch, as the harness takes them)
        eng.initialize(1.0, "random", seed=1 + rep)
        eng.advance(0.0)
        w0 = time.perf_counter()
        eng.advance(float(grid[-1]))
        bare = time.perf_counter() - w0
        eng.initialize(1.0, "random", seed=1 + rep)
        eng.advance(0.0)  # the rebuild's predictions, untimed, as for the bare loop above
        rows = rows if rep else SampleBlock.uniform_rows(replicas, 256, n, np.float64)  # one device field, reused
        blocks = [SampleBlock.allocate(replicas, n, np.arange(min(256, samples - k0)), -np.ones(min(256, samples - k0)),
                                       np.float64, upos=rows) for k0 in range(0, samples, 256)]
        eng.advance_samples(grid[:0], blocks[0])  # compiles
        w0 = time.perf_counter()
        for k0, blk in zip(range(0, samples, 256), blocks):
            eng.advance_samples(grid[k0:k0 + 256], blk)
        per_sample_block.append((time.perf_counter() - w0 - bare) / samples)
    return dict(case=name, n_particles=n, restitution=eps, replicas=replicas, samples=samples,
                us_per_sample=1e6 * statistics.median(per_sample), us_per_sample_min=1e6 * min(per_sample),
                us_per_sample_max=1e6 * max(per_sample), event_loop_share=statistics.median(loop_share),
                us_per_sample_block=1e6 * statistics.median(per_sample_block),
                us_per_sample_block_min=1e6 * min(per_sample_block),
                us_per_sample_block_max=1e6 * max(per_sample_block),
                repeats=repeats, arch=info.arch)


def _measure(name: str, repeats: int, cell_factor: float) -> dict:
    """Run one case in this process (called in a child process)."""
    from .. import backend

    if name in SBM_CASES:
        return _measure_sbm(name, repeats)
    if name == SBM_SIDE_BY_SIDE[0]:
        return _measure_sbm_side_by_side(repeats)
    if name == SAMPLING_CASE[0]:
        return _measure_sampling(repeats, cell_factor)

    n, eps, replicas, threads, target = CASES[name]
    info = backend.init("cpu", "f64", threads=threads)
    from ..engine import EDMD, Box, ConstantRestitution
    from ..theory import collision_time

    box = Box(n, PHI_PAPER_L_PER_N13 * n ** (1 / 3))
    t0 = time.perf_counter()
    eng = EDMD(box, ConstantRestitution(eps), replicas=replicas, cell_factor=cell_factor)
    eng.initialize(1.0, "random", seed=0)
    eng.advance(1e-9)  # compiles the event loop
    compile_s = time.perf_counter() - t0
    tau_c = collision_time(n, box.box_length, box.radius, box.mass, 1.0)
    runs = []
    # one untimed repetition first: the first after a compile runs 10-30 % slow (warm-up)
    for rep in range(-1, repeats):
        # eps = 0.8 cools, so its collision rate falls: a sub-run is a fixed span of
        # time that holds ~target collisions at the initial rate, capped at 2 tau0;
        # fresh sub-runs (new seeds, set-up untimed) are added until the repetition
        # has run for MIN_WALL_S.
        span = target / (n / 2 / tau_c)
        if eps < 1.0:
            span = min(span, 2.0 * 31.8)
        wall = cpu = 0.0
        coll = cross = sub = 0
        while wall < MIN_WALL_S:
            eng.initialize(1.0, "random", seed=1 + rep + 1000 * sub)
            eng.advance(0.0)  # the rebuild's predictions (the event loop makes them), untimed: set-up
            s0 = eng.snapshot(0.0)
            w0, c0 = time.perf_counter(), time.process_time()
            eng.advance(span)
            wall += time.perf_counter() - w0
            cpu += time.process_time() - c0
            s1 = eng.snapshot(span)
            coll += int((s1.n_collisions - s0.n_collisions).sum())
            cross += int((s1.n_crossings - s0.n_crossings).sum())
            sub += 1
        if rep < 0:
            continue
        runs.append(dict(wall_s=wall, cpu_s=cpu, sub_runs=sub, collisions=coll, crossings=cross,
                         collisions_per_s=coll / wall, events_per_s=(coll + cross) / wall,
                         collisions_per_cpu_s=coll / cpu))
    med = {k: statistics.median(r[k] for r in runs)
           for k in ("collisions_per_s", "events_per_s", "collisions_per_cpu_s")}
    return dict(case=name, n_particles=n, restitution=eps, replicas=replicas, threads=threads,
                cells_per_side=eng.grid.cells_per_side, cell_factor=cell_factor,
                bytes_per_particle=eng.bytes_per_particle, compile_s=compile_s,
                collisions_per_s=med["collisions_per_s"], events_per_s=med["events_per_s"],
                # process CPU time (all threads): robust when other jobs share the cores
                collisions_per_cpu_s=med["collisions_per_cpu_s"],
                collisions_per_s_min=min(r["collisions_per_s"] for r in runs),
                collisions_per_s_max=max(r["collisions_per_s"] for r in runs),
                crossings_per_collision=sum(r["crossings"] for r in runs) / max(1, sum(r["collisions"] for r in runs)),
                ns_per_collision=1e9 / med["collisions_per_s"] * threads / max(1, min(threads, replicas)),
                repeats=repeats, runs=runs, arch=info.arch, taichi=info.taichi_version)


def _child(name: str, repeats: int, cell_factor: float, cache_dir: str) -> dict:
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=cache_dir, GG_TAICHI_THREADS="")
    out = subprocess.run([sys.executable, "-m", "gg_taichi.bench.cpu", "--child", name,
                          "--repeats", str(repeats), "--cell-factor", str(cell_factor)],
                         capture_output=True, text=True, env=env, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"bench case {name} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def run(cases, repeats: int, cell_factor: float, out_path: Path, sbm: bool = True,
        report_spec: Path = REPORT_SPEC, card_rounds: int = 3) -> dict:
    """Every case in its own process, then the SBM cases (unless ``sbm`` is false), the sampling
    case, and the start-up and report cases when ``cases`` names them (the report's of ``report_spec``'s
    dataset); the card's speed before and after (:func:`card_speed`, medians of ``card_rounds``); JSON to
    out_path."""
    startup = STARTUP_CASE in cases
    report = REPORT_CASE in cases
    cases = [c for c in cases if c not in (STARTUP_CASE, REPORT_CASE)]
    card_start = card_speed(card_rounds)
    results = []
    with tempfile.TemporaryDirectory(prefix="gg-taichi-cache-") as cache:
        # compile time: cold (empty offline cache) then warm, same kernels; warm as a median of up to
        # WARM_COMPILES children (one child's figure moves with the card's minute)
        cold = _child("paper-eps0.8", 1, cell_factor, cache)
        warm_s = [_child("paper-eps0.8", 1, cell_factor, cache)["compile_s"]
                  for _ in range(max(1, min(WARM_COMPILES, repeats)))]
        warm_median = statistics.median(warm_s)
        for name in cases:
            results.append(_child(name, repeats, cell_factor, cache))
        side = None
        if sbm:
            sbm = [_child(name, repeats, cell_factor, cache) for name in SBM_CASES]
            side = _child(SBM_SIDE_BY_SIDE[0], repeats, cell_factor, cache)
            sbm += side.pop("entries")
        else:
            sbm = []
        sampling = _child(SAMPLING_CASE[0], repeats, cell_factor, cache)
    startup = measure_startup(repeats) if startup else None
    report = measure_report(repeats, report_spec) if report else None
    card = dict(start_s=card_start, end_s=card_speed(card_rounds), rounds=card_rounds,
                loop=CARD_SPEED_LOOP)
    for r in results:  # the report reads every figure from the results list
        r["compile_cold_s"] = cold["compile_s"]
        r["compile_warm_s"] = warm_median
    doc = dict(host=platform.node(), machine=platform.machine(), cpu_model=cpu_model(), cpus=os.cpu_count(),
               python=platform.python_version(), date=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
               compile_cold_s=cold["compile_s"], compile_warm_s=warm_median, compile_warm_runs_s=warm_s,
               repeats=repeats, results=results, sbm=sbm, sbm_side_by_side=side, sampling=sampling,
               startup=startup, report=report, card_speed=card)
    atomic_write(out_path, json.dumps(doc, indent=2))
    return doc


def _spread(runs) -> str:
    """' (median of k: min-max)' for a figure measured k > 1 times, else nothing."""
    return f" (median of {len(runs)}: {min(runs):.2f}-{max(runs):.2f})" if runs and len(runs) > 1 else ""


def table(doc: dict) -> str:
    lines = [f"gg_taichi EDMD benchmark on {doc['host']} ({doc.get('cpu_model', 'CPU')}, {doc['cpus']} CPUs), medians of "
             f"{doc['repeats']} runs (min-max), f64, CPU",
             f"kernel compile: cold {doc['compile_cold_s']:.2f} s, warm (offline cache) "
             f"{doc['compile_warm_s']:.2f} s{_spread(doc.get('compile_warm_runs_s'))} "
             "(includes initial placement and first prediction)",
             "",
             f"{'case':22} {'N':>8} {'R':>3} {'thr':>3} {'coll/s':>10} {'(min-max)':>21} "
             f"{'events/s':>10} {'cross/coll':>10} {'ns/coll':>8} {'B/part':>7} {'coll/cpu-s':>10}"]
    for r in doc["results"]:
        lines.append(
            f"{r['case']:22} {r['n_particles']:>8} {r['replicas']:>3} {r['threads']:>3} "
            f"{r['collisions_per_s']:>10.3g} ({r['collisions_per_s_min']:>9.3g}-{r['collisions_per_s_max']:<9.3g}) "
            f"{r['events_per_s']:>10.3g} {r['crossings_per_collision']:>10.2f} "
            f"{r['ns_per_collision']:>8.0f} {r['bytes_per_particle']:>7.0f} "
            f"{r.get('collisions_per_cpu_s', float('nan')):>10.3g}")
    if doc.get("sbm"):
        lines.append("")
        lines.append("SBM (paper Eq. 8), 10^6 walkers, f64: particle-steps/s (min-max)")
        for r in doc["sbm"]:
            lines.append(f"  {r['integrator']:14} {r.get('threads', 2)} thr. {r['particle_steps_per_s']:.3g} "
                         f"({r['particle_steps_per_s_min']:.3g}-{r['particle_steps_per_s_max']:.3g})")
        side = doc.get("sbm_side_by_side")
        if side:
            lines.append(f"  Taichi exact / NumPy exact, 1 thread each, interleaved: {side['speedup_per_core']:.2f}x "
                         f"per core ({side['speedup_min']:.2f}-{side['speedup_max']:.2f}; load average "
                         f"{side['load_average']:.2f})")
    smp = doc.get("sampling")
    if smp:
        lines.append("")
        lines.append(f"sampling ({smp['replicas']} replicas of N = {smp['n_particles']}, {smp['samples']} samples at "
                     f"unit steps, 1 thread): {smp['us_per_sample']:.0f} us per sample beyond the event loop "
                     f"({smp['us_per_sample_min']:.0f}-{smp['us_per_sample_max']:.0f}); event loop "
                     f"{100 * smp['event_loop_share']:.0f} % of the wall time")
        if "us_per_sample_block" in smp:
            lines.append(f"  sampled inside the event loop (blocks of 256 samples a launch): "
                         f"{smp['us_per_sample_block']:.1f} us per sample beyond the bare event loop "
                         f"({smp['us_per_sample_block_min']:.1f}-{smp['us_per_sample_block_max']:.1f})")
    up = doc.get("startup")
    if up:
        lines.append("")
        lines.append(f"start-up: gg-taichi run of N = {up['n_particles']}, t_end = {up['t_end']:g}, "
                     f"{up['replicas']} replica ({up['collisions']} collisions), whole process, medians of "
                     f"{up['repeats']}: cold (empty offline cache) {up['cold_s']:.2f} s "
                     f"({up['cold_s_min']:.2f}-{up['cold_s_max']:.2f}), warm {up['warm_s']:.2f} s "
                     f"({up['warm_s_min']:.2f}-{up['warm_s_max']:.2f})"
                     + (f"; load average {up['load_average']:.2f}" if up.get("load_average") is not None else ""))
    rep = doc.get("report")
    if rep:
        lines.append("")
        lines.append(report_line(rep))
    card = doc.get("card_speed")
    if card:
        lines.append("")
        lines.append(f"card speed: a fixed pure-Python loop took {card['start_s']:.3f} s at the start and "
                     f"{card['end_s']:.3f} s at the end (medians of {card.get('rounds', 3)}): compare two benches "
                     "only where these agree")
    by = {r["case"]: r for r in doc["results"]}
    sizes = [by[c] for c in ("elastic-1e3", "elastic-1e4", "elastic-1e5", "elastic-1e6") if c in by]
    if len(sizes) > 1:
        lines.append("")
        lines.append("cost per collision against N (elastic, 1 thread), relative to N = "
                     f"{sizes[0]['n_particles']:.0e}: "
                     + ", ".join(f"{r['n_particles']:.0e}: {r['ns_per_collision'] / sizes[0]['ns_per_collision']:.2f}x"
                                 for r in sizes))
    if "ensemble64-1thread" in by and "ensemble64-2threads" in by:
        lines.append("")
        lines.append(f"ensemble speed-up, 2 threads / 1 thread: "
                     f"{by['ensemble64-2threads']['collisions_per_s'] / by['ensemble64-1thread']['collisions_per_s']:.2f}x")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gg-taichi bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="*", default=[*CASES, STARTUP_CASE, REPORT_CASE],
                   choices=[*CASES, STARTUP_CASE, REPORT_CASE], help="cases to run (default: all)")
    p.add_argument("--report-spec", default=str(REPORT_SPEC),
                   help=f"the spec whose dataset the {REPORT_CASE} case reports on (default: the default experiment's)")
    p.add_argument("--repeats", type=int, default=5, help="repetitions per case (median reported)")
    p.add_argument("--cell-factor", type=float, default=None, help="cell edge in diameters (>= 1)")
    p.add_argument("-o", "--out", default="bench-results/bench.json", help="JSON results file")
    p.add_argument("--child", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    from ..engine.edmd import DEFAULT_CELL_FACTOR

    cell_factor = a.cell_factor if a.cell_factor is not None else DEFAULT_CELL_FACTOR
    if a.child:
        print(json.dumps(_measure(a.child, a.repeats, cell_factor)))
        return 0
    if a.repeats < 1:
        print("gg-taichi bench: --repeats must be >= 1", file=sys.stderr)
        return 2
    try:  # before minutes of measuring: the JSON may replace only an earlier bench JSON
        check_outputs([("-o", a.out, "bench")])
    except OutputError as exc:
        print(f"gg-taichi bench: {exc}", file=sys.stderr)
        return 2
    if REPORT_CASE in a.cases and not Path(a.report_spec).is_file():
        print(f"gg-taichi bench: --report-spec {a.report_spec}: no such file; name the default experiment's spec "
              f"(experiments/fig2-constant-eps.yaml of the repository) or leave the {REPORT_CASE} case out (--cases)",
              file=sys.stderr)
        return 2
    try:
        doc = run(a.cases, a.repeats, cell_factor, Path(a.out), report_spec=Path(a.report_spec))
    except (RuntimeError, subprocess.SubprocessError) as exc:  # a case failed: what it said, no traceback
        print(f"gg-taichi bench: {exc}", file=sys.stderr)
        return 1
    print(table(doc))
    print(f"\nwritten: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
