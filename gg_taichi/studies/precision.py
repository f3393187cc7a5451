"""``edmd-precision``: f32 against f64 -- cost and the invariants each precision holds.

Every case (the scene with its ``set`` overrides, e.g. the paper scene at eps = 0.8 and
the same box at eps = 1) runs once per precision, each in a child process of its own
(Taichi's precision is fixed when the backend starts: one backend per process).  The child
advances the engine over the scene's log grid and at every sample records, per replica:

* T = m <v^2> / 3;
* the minimum gap min_ij (|r_ij| - 2a) / 2a over all pairs (periodic images; negative =
  overlap), from a k-d tree of the wrapped positions;
* the momentum per particle |P| / N relative to the thermal speed sqrt(T/m).

The engine's own drift removal (``momentum_tolerance``, a Galilean shift once |P|/N
exceeds 1e4 ulp of the thermal speed) is switched off here so the round-off is seen.

Errors: err_energy = max |T/T0 - 1| over samples and replicas (elastic cases only: energy
is conserved); err_overlap = max(0, -min gap / 2a); err_momentum = max |P|/N / sqrt(T/m);
err_tau0 = |tau0 / tau0_f64 - 1| (inelastic cases, f32 only: the same case in f64 is the
reference) with floor_tau0 = the jackknife SEs of both, combined, relative.  wall_s = the
event-loop time of the child (compile excluded).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from typing import Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, conint, conlist

from .. import specs
from ..harness import tasks
from .common import StudyError, StudySpec, canonical, scene_with, write_dataset

NAME = "edmd-precision"


class Case(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    label: str = Field(description="readable name of the case, e.g. eps=1")
    set: dict = Field(default_factory=dict, description="dotted-path overrides of the scene")


class Spec(StudySpec):
    study: Literal["edmd-precision"]
    precisions: conlist(Literal["f64", "f32"], min_length=1) = ["f64", "f32"]
    cases: conlist(Case, min_length=1) = Field(description="scene variants, each run in every precision")
    threads: Optional[conint(ge=1)] = Field(None, description="CPU threads per child (default: all)")
    haff_t_min_tau_c: float = Field(2.0, gt=0)
    haff_t_max_tau0: float = Field(3.0, gt=0)
    timeout_s: float = Field(3600.0, gt=0, description="limit per child process")


# ------------------------------------------------------------------ child side
def min_gap(position: np.ndarray, box_length: float, radius: float) -> np.ndarray:
    """Per replica: min over pairs of (|r_ij| - 2a) / 2a, position (R, N, 3) any image; inf for N = 1."""
    gap, _ = tasks.invariants(position, position, box_length, radius)
    return np.where(np.isnan(gap), np.inf, gap / (2 * radius))


def measure(spec_yaml: str, threads: Optional[int]) -> dict:
    """Run the spec's replicas in this process (its backend precision) and record invariants."""
    from .. import backend

    spec = specs.parse_spec(spec_yaml)
    info = backend.init(spec.backend.arch, spec.backend.precision, threads=threads)
    from ..engine import CollapseError

    s = spec.system
    # the drift correction off: this study measures the round-off it would hide
    eng = tasks.engine_for(spec, spec.replicas, momentum_tolerance=math.inf)
    eng.initialize(spec.initial.temperature, spec.initial.placement, spec.seed)
    eng.advance(0.0)  # compiles
    eng.stats.wall_s = 0.0
    times = specs.log_times(spec)
    T, gap, mom, coll = [], [], [], []
    stopped = ""
    w0 = time.perf_counter()
    try:
        for smp in eng.sample(times):
            v = smp.velocity
            Tr = s.mass * (v**2).sum(-1).mean(-1) / 3.0
            T.append(Tr.tolist())
            mom.append((np.linalg.norm(v.mean(axis=1), axis=-1) / np.sqrt(Tr / s.mass)).tolist())
            gap.append(min_gap(smp.position, s.box_length, s.radius).tolist())
            coll.append(int(smp.n_collisions.sum()))
    except CollapseError as exc:
        stopped = str(exc)
    return dict(precision=info.precision, arch=info.arch, event_loop_s=eng.stats.wall_s,
                sampling_s=time.perf_counter() - w0, time=times[:len(T)].tolist(), temperature=T,
                min_gap=gap, momentum=mom, collisions=coll[-1] if coll else 0, stopped=stopped,
                taichi_version=info.taichi_version)


def _child(spec_yaml: str, threads: Optional[int], timeout: float, source: str) -> dict:
    env = dict(os.environ)
    env.pop("GG_TAICHI_THREADS", None)
    try:
        out = subprocess.run([sys.executable, "-m", "gg_taichi.studies.precision"],
                             input=json.dumps({"spec": spec_yaml, "threads": threads}),
                             capture_output=True, text=True, env=env, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        raise StudyError(f"{source}: a precision child ran past timeout_s = {timeout:g} s; shorten the "
                         "cases or raise timeout_s") from None
    if out.returncode != 0:
        tail = [l for l in out.stderr.strip().splitlines() if l.strip()][-1:] or ["no output"]
        raise StudyError(f"{source}: a precision child failed ({tail[0][:300]})")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------ parent side
def run(study: "Spec", scene: specs.Spec, out, log=print, source: str = "<study>"):
    from ..analysis import fit_haff
    from ..theory import kinetic_parameters

    if scene.model != "edmd":
        raise StudyError(f"{source}: scene: the {NAME} study needs an EDMD scene (model: edmd)")
    labels, rows = [], []
    for case in study.cases:
        base = scene_with(scene.to_dict(), case.set, source, where=f"case {case.label!r}")
        if base.restitution.law != "constant":
            raise StudyError(f"{source}: case {case.label!r}: restitution.law must be constant here")
        eps = float(base.restitution.value)
        kp = None
        if eps < 1.0:
            s = base.system
            kp = kinetic_parameters(s.n_particles, s.box_length, s.radius, s.mass,
                                    base.initial.temperature, eps)
        ref = None
        for prec in study.precisions:
            run_spec = scene_with(base.to_dict(), {"backend.precision": prec}, source,
                                  where=f"case {case.label!r} in {prec}")
            m = _child(run_spec.to_yaml(), study.threads, study.timeout_s, source)
            T = np.asarray(m["temperature"], float)          # (n_samples, R)
            T0 = float(base.initial.temperature)
            row = dict(precision=prec, case=case.label, restitution=eps,
                       wall_s=m["event_loop_s"], sampling_s=m["sampling_s"], collisions=m["collisions"],
                       min_gap=float(np.min(m["min_gap"])),
                       err_momentum=float(np.max(m["momentum"][1:] if len(m["momentum"]) > 1 else m["momentum"])),
                       err_energy=float(np.max(np.abs(T / T0 - 1))) if eps == 1.0 else np.nan,
                       t_reached=float(m["time"][-1]) if m["time"] else 0.0, stopped=m["stopped"],
                       tau0=np.nan, tau0_se=np.nan, err_tau0=np.nan, floor_tau0=np.nan)
            row["err_overlap"] = max(0.0, -row["min_gap"])
            over = np.flatnonzero(np.min(np.asarray(m["min_gap"], float).reshape(len(m["time"]), -1), axis=1) < 0)
            row["t_first_overlap"] = float(m["time"][over[0]]) if over.size else np.nan
            if kp is not None and len(m["time"]) > 3:
                fit = fit_haff(np.asarray(m["time"]), T.T, t_min=study.haff_t_min_tau_c * kp.tau_c0,
                               t_max=study.haff_t_max_tau0 * kp.tau0)
                row["tau0"], row["tau0_se"] = float(fit["tau0"]), float(fit.error("tau0"))
                if ref is None and prec == "f64":
                    ref = row
                    row["floor_tau0"] = row["tau0_se"] / row["tau0"]
                elif ref is not None:
                    row["err_tau0"] = abs(row["tau0"] / ref["tau0"] - 1)
                    row["floor_tau0"] = float(np.hypot(row["tau0_se"], ref["tau0_se"]) / ref["tau0"])
            rows.append(row)
            labels.append(f"{prec} {case.label}")
            log(f"{prec} {case.label:10} {row['wall_s']:7.2f} s  min gap {row['min_gap']:+.2e}  "
                f"|T/T0-1| {row['err_energy']:.2e}  |P|/N/v_th {row['err_momentum']:.2e}  "
                f"tau0 {row['tau0']:.3f} +- {row['tau0_se']:.3f}" + (f"  STOPPED: {row['stopped']}" if row["stopped"] else ""))
    col = {k: [r[k] for r in rows] for k in rows[0]}
    default = f"f64 {study.cases[0].label}"
    summary = summarize(rows)
    log(summary)
    data = {
        "wall_s": (col["wall_s"], "s", "event-loop time of the child (compile excluded)"),
        "sampling_s": (col["sampling_s"], "s", "sampling loop with the invariant checks"),
        "collisions": (col["collisions"], "1", "collisions, all replicas"),
        "err_energy": (col["err_energy"], "1", "max |T/T0 - 1| over samples and replicas (elastic cases)"),
        "err_overlap": (col["err_overlap"], "1", "max overlap depth / 2a over samples (0: none)"),
        "min_gap": (col["min_gap"], "1", "min over samples and pairs of (|r_ij| - 2a) / 2a (negative: overlap)"),
        "err_momentum": (col["err_momentum"], "1", "max |P|/N / sqrt(T/m) over samples (t > 0)"),
        "err_tau0": (col["err_tau0"], "1", "|tau0 / tau0_f64 - 1| (inelastic cases, not f64)"),
        "floor_tau0": (col["floor_tau0"], "1", "jackknife SE of the tau0 difference (f64: of tau0), relative"),
        "tau0": (col["tau0"], "time", "Haff time tau0 (fit)"),
        "tau0_se": (col["tau0_se"], "time", "jackknife SE of tau0"),
        "t_reached": (col["t_reached"], "time", "last sampled time"),
        "t_first_overlap": (col["t_first_overlap"], "time", "first sample with an overlap (NaN: none)"),
        "stopped": (col["stopped"], "1", "why the run stopped early ('' if it did not)"),
    }
    coords = {"precision": (col["precision"], "1", "floating-point precision of the kernels"),
              "case": (col["case"], "1", "scene variant"),
              "restitution": (col["restitution"], "1", "constant eps")}
    spec_yaml, spec_hash = canonical(study, scene)
    return write_dataset(
        out, study=NAME, spec_yaml=spec_yaml, spec_hash=spec_hash,
        title=f"EDMD precision: f32 against f64 ({study.title_name})",
        comment=(
            f"Scene {scene.name}: each case in each precision in a child process (one Taichi backend per "
            "process), the engine's momentum drift removal off. At every log-grid sample: T = m<v^2>/3, "
            "the min pair gap (|r_ij| - 2a)/2a (k-d tree, periodic), |P|/N / sqrt(T/m). err_energy = max "
            "|T/T0 - 1| (elastic cases), err_overlap = max(0, -min gap), err_momentum = max |P|/N/sqrt(T/m), "
            f"err_tau0 = |tau0/tau0_f64 - 1| with tau0 from OLS of T^-1/2 vs t over [{study.haff_t_min_tau_c:g} "
            f"tau_c(0), {study.haff_t_max_tau0:g} tau0] (floor: jackknife SEs combined). wall_s = event loop."),
        default=default, labels=labels, coords=coords, data=data, attrs={"summary": summary})


def summarize(rows) -> str:
    """One line per case: what f32 holds against f64 (and what it does not)."""
    by = {(r["case"], r["precision"]): r for r in rows}
    lines = []
    for case in dict.fromkeys(r["case"] for r in rows):
        a, b = by.get((case, "f64")), by.get((case, "f32"))
        if a is None or b is None:
            continue
        bits = []
        if np.isfinite(a["err_energy"]):
            bits.append(f"max |T/T0 - 1| {b['err_energy']:.1e} (f32) vs {a['err_energy']:.1e} (f64)")
        bits.append(f"max |P|/N/sqrt(T/m) {b['err_momentum']:.1e} vs {a['err_momentum']:.1e}")
        over = [f"{p} overlaps by up to {r['err_overlap']:.1e} x 2a from t = {r['t_first_overlap']:.3g}"
                for p, r in (("f32", b), ("f64", a)) if r["err_overlap"] > 0]
        bits.append("; ".join(over) if over else
                    f"no overlap (min gap {b['min_gap']:.1e} vs {a['min_gap']:.1e} x 2a)")
        if np.isfinite(b["err_tau0"]):
            z = b["err_tau0"] / b["floor_tau0"]
            bits.append(f"tau0 {b['tau0']:.4g} vs {a['tau0']:.4g} ({b['err_tau0']:.2%}, {z:.1f} sigma)")
        bits.append(f"event loop {b['wall_s']:.3g} s vs {a['wall_s']:.3g} s")
        if b["stopped"]:
            bits.append(f"f32 stopped at t = {b['t_reached']:.4g}: {b['stopped']}")
        lines.append(f"{case}: " + ", ".join(bits))
    return " | ".join(lines)


def main() -> int:
    req = json.loads(sys.stdin.read())
    print(json.dumps(measure(req["spec"], req.get("threads"))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
