"""``make bench-gpu``: issue 8's GPU check -- a large ensemble of the paper scene on an
accelerator against one CPU thread, in f64 and f32, with the f32 error measured.

Three child processes (Taichi's arch and precision are fixed per process):

1. the baseline: ``--baseline-replicas`` replicas (default 64) on one CPU thread, f64;
2. ``--replicas`` replicas (default 4096) on ``--arch`` (default auto: CUDA, then Vulkan, then Metal;
   on a CPU-emulated Vulkan device, lavapipe, a dry run of 16 replicas to t = 10), f64;
3. the same in f32.

Each runs the paper scene (N = 1000, L = 40, eps = 0.8, T0 = 1; seeds keyed by replica, so
replica r is the same start in every child) from t = 0 to ``--t-end`` (default 100, about 3
Haff times), samples the temperature at log-spaced times, and reports collisions per second
of the event loop (compile excluded).  The speed-up is collisions/s against the baseline's.

f32 error: at each sample time the ensemble means T_f32 and T_f64 are compared,
d(t) = T_f32 / T_f64 - 1, against the statistical floor s(t) = sqrt(SE_f32^2 + SE_f64^2) /
T_f64 (the standard errors of the two ensemble means).  The trajectories decorrelate
chaotically within a few collisions, so the two ensembles are statistically independent
samples of the same law: ``max |d| / s`` of order 1 means f32 costs nothing measurable at
this ensemble size; much larger means it does.  Results go to JSON and a table.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ..files import OutputError, atomic_write, check_outputs

SCENE = dict(n=1000, box_length=40.0, restitution=0.8, temperature=1.0, seed=2015)


def _child(arch: str, precision: str, replicas: int, t_end: float, samples: int) -> dict:
    """One ensemble in this process; temperatures per replica at log-spaced times."""
    from .. import backend

    info = backend.init(arch, precision, threads=1 if arch == "cpu" else None)
    from ..engine import EDMD, Box, ConstantRestitution

    box = Box(SCENE["n"], SCENE["box_length"])
    t0 = time.perf_counter()
    eng = EDMD(box, ConstantRestitution(SCENE["restitution"]), replicas=replicas)
    eng.initialize(SCENE["temperature"], "random", seed=SCENE["seed"])
    eng.advance(1e-9)  # compiles the event loop
    compile_s = time.perf_counter() - t0
    times = np.geomspace(t_end / 10**2, t_end, samples)
    loop0 = eng.stats.wall_s
    T = []
    for s in eng.sample(times):
        T.append((s.velocity**2).sum(-1).mean(-1) / 3.0)  # m = 1
    loop = eng.stats.wall_s - loop0
    coll = int(s.n_collisions.sum())
    return dict(arch=info.arch, precision=info.precision, replicas=replicas, compile_s=compile_s,
                event_loop_s=loop, collisions=coll, collisions_per_s=coll / loop, times=times.tolist(),
                temperature=np.array(T).T.tolist())  # (replicas, samples)


def _run_child(arch, precision, replicas, t_end, samples, timeout) -> dict:
    cmd = [sys.executable, "-m", "gg_taichi.bench.gpu", "--child", arch, precision, str(replicas),
           str(t_end), str(samples)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False,
                         env=dict(os.environ, GG_TAICHI_THREADS=""))
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(f"the {arch}/{precision} child failed: {last}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def f32_error(f64: dict, f32: dict) -> dict:
    """d(t) = <T>_f32 / <T>_f64 - 1 against the combined standard error of the two means."""
    a, b = np.asarray(f64["temperature"]), np.asarray(f32["temperature"])
    ma, mb = a.mean(0), b.mean(0)
    se = np.sqrt(a.var(0, ddof=1) / a.shape[0] + b.var(0, ddof=1) / b.shape[0])
    d = mb / ma - 1.0
    s = se / ma
    return dict(max_abs_rel_diff=float(np.abs(d).max()), max_sigma=float((np.abs(d) / s).max()),
                rel_floor_median=float(statistics.median(s)), rel_diff=d.tolist(), rel_floor=s.tolist())


def run(arch: str, replicas: int, baseline_replicas: int, t_end: float, samples: int, out_path: Path,
        timeout: float = 1200.0) -> dict:
    base = _run_child("cpu", "f64", baseline_replicas, t_end, samples, timeout)
    f64 = _run_child(arch, "f64", replicas, t_end, samples, timeout)
    f32 = _run_child(arch, "f32", replicas, t_end, samples, timeout)
    doc = dict(scene=SCENE, t_end=t_end, baseline=base, f64=f64, f32=f32,
               speedup_f64=f64["collisions_per_s"] / base["collisions_per_s"],
               speedup_f32=f32["collisions_per_s"] / base["collisions_per_s"],
               f32_error=f32_error(f64, f32), date=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    atomic_write(out_path, json.dumps(doc))
    return doc


def table(doc: dict) -> str:
    rows = [f"paper scene (N = {doc['scene']['n']}, eps = {doc['scene']['restitution']}) to t = {doc['t_end']:g}"]
    for key in ("baseline", "f64", "f32"):
        r = doc[key]
        rows.append(f"  {key:8} {r['arch']:5} {r['precision']} {r['replicas']:>5} replicas: "
                    f"{r['collisions_per_s']:.3g} collisions/s ({r['collisions']} in {r['event_loop_s']:.2f} s; "
                    f"compile {r['compile_s']:.1f} s)")
    e = doc["f32_error"]
    rows.append(f"  speed-up against one CPU thread: f64 {doc['speedup_f64']:.1f}x, f32 {doc['speedup_f32']:.1f}x")
    rows.append(f"  f32 against f64, ensemble-mean T: max |rel. diff| {e['max_abs_rel_diff']:.2e}, "
                f"{e['max_sigma']:.1f} sigma at most (statistical floor {e['rel_floor_median']:.1e} relative)")
    return "\n".join(rows)


#: sizes of a dry run on a device that is really the CPU (lavapipe), where 4096 replicas would take hours
DRY_RUN = dict(replicas=16, baseline_replicas=8, t_end=10.0)
FULL = dict(replicas=4096, baseline_replicas=64, t_end=100.0)


def _starts(arch: str) -> bool:
    """Taichi starts on ``arch`` here (asked in a child: one backend per process)."""
    code = ("from gg_taichi import backend\ntry:\n    print(backend.init(%r, 'f32').arch)\n"
            "except backend.BackendError:\n    print('none')\n" % arch)
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    except subprocess.TimeoutExpired:
        return False
    return out.stdout.strip().endswith(arch)


def software_vulkan() -> bool:
    """Every Vulkan device is a CPU implementation (Mesa's lavapipe): vulkaninfo's device types."""
    try:
        out = subprocess.run(["vulkaninfo", "--summary"], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.TimeoutExpired):
        return False
    kinds = [line.split("=")[-1].strip() for line in out.splitlines() if "deviceType" in line]
    return bool(kinds) and all(k == "PHYSICAL_DEVICE_TYPE_CPU" for k in kinds)


def resolve_arch(arch: str) -> tuple[str, bool]:
    """(arch to measure, whether it is a CPU-emulated device): ``auto`` takes CUDA, then Vulkan, then Metal."""
    if arch != "auto":
        return arch, arch == "vulkan" and software_vulkan()
    for name in ("cuda", "vulkan", "metal"):
        if _starts(name):
            return name, name == "vulkan" and software_vulkan()
    raise RuntimeError("no GPU backend starts here (tried cuda, vulkan, metal); use --arch cpu for a dry run")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="gg-taichi bench-gpu", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arch", default="auto",
                   help="accelerator arch: auto (cuda, then vulkan, then metal), cuda, vulkan, metal; cpu for a "
                        "dry run. On a CPU-emulated Vulkan device (lavapipe) the default sizes shrink to a dry run")
    p.add_argument("--replicas", type=int, default=None, help=f"default {FULL['replicas']}")
    p.add_argument("--baseline-replicas", type=int, default=None, help=f"default {FULL['baseline_replicas']}")
    p.add_argument("--t-end", type=float, default=None, help=f"default {FULL['t_end']:g}")
    p.add_argument("--samples", type=int, default=12)
    p.add_argument("-o", "--out", default="bench-results/gpu.json")
    p.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        from ..backend import BackendError

        arch, prec, r, t_end, n = a.child
        try:
            print(json.dumps(_child(arch, prec, int(r), float(t_end), int(n))))
        except BackendError as exc:  # e.g. no such device here: one line for the parent
            print(exc, file=sys.stderr)
            return 2
        return 0
    try:
        arch, emulated = resolve_arch(a.arch)
    except RuntimeError as exc:
        print(f"gg-taichi bench-gpu: {exc}", file=sys.stderr)
        return 2
    sizes = DRY_RUN if emulated else FULL
    for key, value in sizes.items():
        if getattr(a, key) is None:
            setattr(a, key, value)
    if emulated:
        print(f"gg-taichi bench-gpu: {arch} runs on a CPU-emulated device (lavapipe): a dry run at "
              f"{a.replicas} replicas to t = {a.t_end:g}; its speed is not a GPU's", file=sys.stderr)
    if min(a.replicas, a.baseline_replicas) < 2 or a.t_end <= 0 or a.samples < 2:
        print("gg-taichi bench-gpu: --replicas and --baseline-replicas must be >= 2, --t-end > 0, "
              "--samples >= 2", file=sys.stderr)
        return 2
    try:  # before minutes of measuring: the JSON may replace only an earlier bench-gpu JSON
        check_outputs([("-o", a.out, "bench-gpu")])
    except OutputError as exc:
        print(f"gg-taichi bench-gpu: {exc}", file=sys.stderr)
        return 2
    try:
        doc = run(arch, a.replicas, a.baseline_replicas, a.t_end, a.samples, Path(a.out))
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        print(f"gg-taichi bench-gpu: {exc}", file=sys.stderr)
        return 2
    print(table(doc))
    print(f"\nwritten: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
