"""The summary at the top of each dataset's section: what ran, what it cost, what the checks found.

* :func:`scene_line` -- the scene in one line (N, phi, the law and eps or (c1, c2), T0, replicas,
  t_end, backend and precision, seed; for the SBM the walkers and the diffusivity law);
* :func:`cost_line` -- wall time, collisions and the engine's own rate (collisions/s or
  particle-steps/s of the event loop, from the dataset's attributes);
* :func:`reading` -- one plain sentence per check, from the check's own numbers.

The statistical detail stays in the checks table's "why" column.
"""

import math

from ..theory import volume_fraction
from .common import FAILS

#: check name -> what a pass means, in words (the subject is the dataset's gas or walkers)
CLAIMS = {
    "run-completed": "ran to t_end",
    "collapse-detected": "stopped cleanly for the physical reason its spec expects",
    "hcs-homogeneous": "stays in the homogeneous cooling state",
    "haff-law": "cools as Haff's law predicts (Eq. 1)",
    "haff-local-tau0": "keeps Haff's tau0 through deep cooling",
    "tau-v-candidate": "has velocity correlations that pick one kinetic-theory tau_v (Eq. 5)",
    "log-msd": "spreads logarithmically in time, as Eq. 6 predicts",
    "tamsd-delta-over-t": "has a time-averaged MSD growing as Delta/t (Eq. 7)",
    "tamsd-aging": "ages as 1/t at fixed lag (Eq. 7)",
    "tamsd-full-fit": "has a time-averaged MSD that Eqs. S1-S3 describe",
    "nonergodic": "is non-ergodic: time and ensemble averages differ",
    "ergodic-control": "is ergodic: time and ensemble averages agree",
    "visco-cooling": "cools as T ~ t^(-5/3) (viscoelastic)",
    "tamsd-visco-bounds": "has a time-averaged MSD between the bounds Delta^(7/6)/t and Delta/t^(5/6)",
    "tamsd-visco-aging": "ages with an exponent from -5/6 towards -1 (Fig. 3 inset)",
    "no-overlap": "never lets spheres overlap",
    "momentum-conserved": "conserves momentum",
    "energy-conserved": "conserves energy (elastic)",
    "pressure-carnahan-starling": "has the Carnahan-Starling pressure",
    "sbm-msd": "has the exact SBM mean squared displacement",
    "sbm-velocity-variance": "has the exact SBM velocity variance",
    "sbm-tamsd": "has the exact SBM time-averaged MSD",
    "sbm-vs-edmd": "shares its ensemble MSD with the SBM of the same scene",
    "sbm-vs-edmd-tamsd": "differs from the SBM's time-averaged MSD by the gas's ballistic term",
}

#: check name -> the measured quantity's name (and what the expected value is), for the sentence
QUANTITY = {
    "hcs-homogeneous": ("largest HCS indicator", "the breakdown level"),
    "haff-law": ("tau0", "from kinetic theory"),
    "haff-local-tau0": ("the worst interval's tau0", "fitted"),
    "tau-v-candidate": ("beta = tau0/tau_v", "for that candidate"),
    "log-msd": ("slope of <R^2> against ln t", "= 6 D0 tau0"),
    "tamsd-delta-over-t": ("exponent in Delta", ""),
    "tamsd-aging": ("exponent in t", ""),
    "tamsd-full-fit": ("largest pull", "allowed"),
    "nonergodic": ("<delta^2>", "<R^2> ="),
    "ergodic-control": ("<delta^2>", "<R^2> ="),
    "visco-cooling": ("exponent of T(t)", ""),
    "tamsd-visco-bounds": ("exponent in Delta", "bounds"),
    "tamsd-visco-aging": ("late exponent in t", ""),
    "no-overlap": ("smallest gap", ""),
    "momentum-conserved": ("largest |P| drift", ""),
    "energy-conserved": ("largest energy drift", ""),
    "pressure-carnahan-starling": ("Z = PV/NT", "Carnahan-Starling"),
    "sbm-msd": ("<R^2> at t_end", "exact"),
    "sbm-velocity-variance": ("<v^2> at t_end", "exact"),
    "sbm-tamsd": ("<delta^2>", "exact"),
    "sbm-vs-edmd": ("<R^2> ratio EDMD/SBM", "predicted"),
    "sbm-vs-edmd-tamsd": ("<delta^2> ratio EDMD/SBM", "predicted"),
}
#: checks whose sentence is their reason's first clause (no number to quote)
PLAIN = ("run-completed", "collapse-detected")

LEAD = {"pass": "Yes", "fail": "No", "inconclusive": "Undecided", "not applicable": "Not checked"}


def _num(x) -> str:
    if x is None:
        return ""
    if isinstance(x, str):
        return x
    return "nan" if not math.isfinite(x) else f"{x:.4g}"


def reading(check) -> str:
    """One sentence: does the data show what the check tests, with its numbers, e.g. "Yes: cools as Haff's
    law predicts (Eq. 1): tau0 = 32.1 +- 1.1 against 31.8 from kinetic theory."."""
    claim = CLAIMS.get(check.name, check.name.replace("-", " "))
    lead = LEAD.get(check.verdict, check.verdict)
    first = check.reason.split("; ")[0]
    if check.verdict == "not applicable":
        return f"{lead}: {claim} ({first})."
    # an inconclusive check, or a fail whose numbers do not show why (FAILS), says why in its note
    why = check.verdict == "inconclusive" or (check.verdict == "fail" and check.reason.startswith(FAILS))
    if why:
        first = check.reason.split(". ")[0].removeprefix("inconclusive: ").removeprefix(FAILS)
    numbers = ""
    if check.name in PLAIN:
        numbers = first
    elif isinstance(check.measured, float):
        q, ref = QUANTITY.get(check.name, ("measured", ""))
        numbers = f"{q} = {_num(check.measured)}"
        if isinstance(check.error, float) and math.isfinite(check.error):
            numbers += f" +- {_num(check.error)}"
        if check.expected is not None:
            exp = _num(check.expected).removeprefix("!= ")
            numbers += (f" against {ref} {exp}" if ref.endswith("=") else
                        f" against {exp}" + (f" {ref}" if ref and not isinstance(check.expected, str) else ""))
    tail = f" ({first})" if why and check.name not in PLAIN else ""
    return f"{lead}: {claim}" + (f": {numbers}" if numbers else "") + tail + "."


def _g(x) -> str:
    return f"{x:.4g}"


def scene_line(spec, ds) -> str:
    """The scene in one line."""
    b = f"{ds.attrs.get('arch', spec.backend.arch)}/{ds.attrs.get('precision', spec.backend.precision)}"
    run = (f"{spec.replicas} replica{'s' if spec.replicas != 1 else ''}, t_end = {_g(spec.sampling.t_end)}, "
           f"{b}, seed {spec.seed}")
    if spec.model == "sbm":
        s = spec.sbm
        steps = f"dt = {_g(s.dt)}" if getattr(s, "dt", None) is not None else "steps on the output grid"
        return f"SBM: {s.n_particles} walkers, law {s.law}, integrator {s.integrator} ({steps}); {run}"

    sy, r = spec.system, spec.restitution
    phi = float(volume_fraction(sy.n_particles, sy.box_length, sy.radius))
    if r.law == "constant":
        law = f"constant eps = {_g(r.value)}" + (" (elastic)" if r.value == 1.0 else "")
    else:
        law = f"viscoelastic c1 = {_g(r.c1)}, c2 = {_g(r.c2)}"
    return (f"EDMD: N = {sy.n_particles}, phi = {phi:.4f} (L = {_g(sy.box_length)}, a = {_g(sy.radius)}), "
            f"{law}, T0 = {_g(spec.initial.temperature)}; {run}")


def cost_line(ds) -> str:
    """What the run cost: wall time, work and the engine's own rate (compile and I/O excluded)."""
    a = ds.attrs
    parts = []
    if "wall_time_s" in a:
        parts.append(f"wall time {float(a['wall_time_s']):.3g} s")
    if "event_loop_s" in a:
        parts.append(f"of which the engine's loop {float(a['event_loop_s']):.3g} s")
    if int(a.get("collisions", 0) or 0) > 0:
        parts.append(f"{int(a['collisions']):,} collisions at {float(a.get('collisions_per_s', 0)):.3g} collisions/s")
    elif float(a.get("particle_steps_per_s", 0) or 0) > 0:
        parts.append(f"{float(a['particle_steps_per_s']):.3g} particle-steps/s")
    if str(a.get("complete", "true")).lower() == "false":
        parts.append(f"stopped early: {a.get('incomplete_reason', '')}")
    return "; ".join(parts) if parts else "no cost recorded"
