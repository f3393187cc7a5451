"""What every part of the report shares: the check record, the error type, the scene.

A :class:`Check` is one verdict of the report (and one row of its JSON):
``expected`` is the theory (a number or a statement), ``measured`` +- ``error``
the data, ``tolerance`` the allowed deviation and ``reason`` how both were
obtained and why the tolerance is what it is.  Tolerances are built from the
measured uncertainties (the 3-sigma level: a Student-t quantile for errors estimated
from R replicas, see :func:`gg_taichi.analysis.resampling.sigma_level`) plus, where a formula is itself approximate,
its stated accuracy -- never from constants chosen to make a verdict pass.
"""

import math
from dataclasses import dataclass

import numpy as np

from .. import specs as specs_mod
from ..analysis.resampling import sigma_level, student_t_levels
from ..theory import collision_time, initial_diffusivity, kinetic_parameters, velocity_time, viscoelastic_tau0

#: a check's verdicts; "inconclusive": the data are valid but too few replicas or samples to decide
VERDICTS = ("pass", "fail", "inconclusive", "not applicable")


class ReportError(ValueError):
    """A file that cannot be reported on (one line, exit code 2)."""


@dataclass
class Check:
    name: str
    verdict: str  # "pass" | "fail" | "inconclusive" | "not applicable"
    expected: float | str | None = None
    measured: float | None = None
    error: float | None = None
    tolerance: float | str | None = None
    reason: str = ""

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {self.verdict!r}")
        for key in ("expected", "measured", "error", "tolerance"):
            value = getattr(self, key)
            if isinstance(value, (np.floating, np.integer)):
                setattr(self, key, float(value))


def not_applicable(name: str, reason: str) -> Check:
    return Check(name, "not applicable", reason=reason)


def verdict(ok: bool) -> str:
    return "pass" if ok else "fail"


def scene(ds):
    """The spec a dataset was run from (its ``spec`` attribute, YAML)."""
    return specs_mod.parse_spec(ds.attrs["spec"])


def is_constant_cooling(spec) -> bool:
    """EDMD with a constant eps < 1: Haff's law and Eqs. 1-7, S1-S9 apply."""
    r = spec.restitution
    return spec.model == "edmd" and r.law == "constant" and r.value < 1.0


def is_elastic(spec) -> bool:
    r = spec.restitution
    return spec.model == "edmd" and r.law == "constant" and r.value == 1.0


def is_viscoelastic(spec) -> bool:
    return spec.model == "edmd" and spec.restitution.law == "viscoelastic"


def kinetic(spec):
    """Kinetic-theory numbers (tau_c, tau0 with a2, tau_v candidates, D0) for constant eps < 1."""
    if not is_constant_cooling(spec):
        return None
    s, r = spec.system, spec.restitution
    return kinetic_parameters(s.n_particles, s.box_length, s.radius, s.mass, spec.initial.temperature, r.value)


@dataclass(frozen=True)
class ViscoParameters:
    """Viscoelastic scene: tau_c(0), the leading-order cooling time tau0 of T ~ (1+t/tau0)^(-5/3),
    tau_v(0) = 3 tau_c(0)/2 and D0 = T0 tau_v(0)/m (paper's main text and Eqs. S10-S11)."""

    tau_c0: float
    tau0: float
    tau_v0: float
    D0: float


def visco(spec):
    if not is_viscoelastic(spec):
        return None
    s, T0 = spec.system, spec.initial.temperature
    tau_c = float(collision_time(s.n_particles, s.box_length, s.radius, s.mass, T0))
    tau0 = float(viscoelastic_tau0(s.n_particles, s.box_length, s.radius, s.mass, T0, spec.restitution.c1))
    tau_v = velocity_time(tau_c)
    return ViscoParameters(tau_c, tau0, tau_v, initial_diffusivity(T0, tau_v, s.mass))


MAX_REPLICAS_ADVISED = 4096


def decide(passes, replicas=None, *, face: float = 3.0, n_tests: int = 1) -> tuple[str, str]:
    """The verdict of a check whose statistical error was estimated from ``replicas`` replicas.

    ``passes(k)`` says whether the check passes with its statistical error counted at ``k`` sigma.
    The check decides (pass or fail) when its verdict is the same with the error at face value
    (``face`` sigma of a normal, Bonferroni-shared over ``n_tests``) and at the Student-t level of
    the same coverage for an error estimated from R replicas (R - 1 degrees of freedom: 236 sigma
    for 3-sigma coverage at R = 2, 9.2 at R = 4).  When the two differ, the verdict hinges on how well R
    replicas know their own scatter: the check is ``inconclusive``, and the note names the
    ensemble that would decide it (the error taken to fall as 1/sqrt(R)).

    Returns (verdict, note); the note is empty unless inconclusive.
    """
    k_face, k_t = student_t_levels(replicas, face, n_tests)
    at_face, at_t = bool(passes(k_face)), bool(passes(k_t))
    if at_face == at_t:
        return verdict(at_face), ""
    need = replicas_until(lambda kf, kt: bool(passes(kf)) == bool(passes(kt)), replicas, face=face, n_tests=n_tests)
    return "inconclusive", (f"inconclusive: {remedy_text(need)}; {replicas} give a {k_t:.3g}-sigma Student-t level, "
                            f"and the check {'passes' if at_face else 'fails'} at {k_face:.3g} sigma but "
                            f"{'passes' if at_t else 'fails'} at {k_t:.3g}")


def replicas_until(condition, replicas, *, face: float = 3.0, n_tests: int = 1):
    """The smallest ensemble R' > R at which ``condition(face level, Student-t level)`` holds, both levels
    scaled by sqrt(R/R') (an error from replicas falls as 1/sqrt(R)); None up to :data:`MAX_REPLICAS_ADVISED`."""
    if replicas is None or replicas < 1:
        return None
    for r in range(replicas + 1, MAX_REPLICAS_ADVISED + 1):
        shrink = math.sqrt(replicas / r)
        kf, kt = student_t_levels(r, face, n_tests)
        if condition(kf * shrink, kt * shrink):
            return r
    return None


def remedy_text(need) -> str:
    return f"about {need} replicas resolve this" if need else f"more than {MAX_REPLICAS_ADVISED} replicas are needed"


def agree(deviation, err, model=0.0, replicas=None, *, face: float = 3.0, n_tests: int = 1):
    """|deviation| within the statistical error at the 3-sigma level (+) a model accuracy, decided as
    :func:`decide`: (verdict, tolerance, note). The tolerance is the one the verdict turns on: at face value for
    an inconclusive check (where it fails), else at the Student-t level."""
    e = 0.0 if err is None or not math.isfinite(err) else err
    v, note = decide(lambda k: abs(deviation) <= math.hypot(k * e, model), replicas, face=face, n_tests=n_tests)
    return v, math.hypot(shown_level(v, replicas, n_tests, face=face) * e, model), note


def shown_level(verdict, replicas=None, n_tests: int = 1, *, face: float = 3.0) -> float:
    """The level (in sigma) of the tolerance a row shows beside ``verdict``: face value for an inconclusive check,
    else the Student-t level (:func:`decide`'s two levels)."""
    k_face, k_t = student_t_levels(replicas, face, n_tests)
    return k_face if verdict == "inconclusive" else k_t


#: the note that opens a fail's reason where the row's numbers alone do not show why it fails (the summary quotes it)
FAILS = "fails: "


def with_note(reason: str, note: str) -> str:
    return f"{note}. {reason}" if note else reason


def level_text(replicas=None, verdict=None) -> str:
    """The level a row's tolerance is at, in words: the Student-t level of R replicas, or for an inconclusive
    verdict the face value (the tolerance :func:`agree` shows then)."""
    k = sigma_level(replicas)
    if replicas is None or replicas < 2:
        return "3 sigma"
    if verdict == "inconclusive":
        return f"3 sigma at face value (the 3-sigma level of Student t, R = {replicas}, is {k:.3g} sigma)"
    return f"{k:.3g} sigma (3-sigma level, Student t, R = {replicas})"


def hypot3(err, model=0.0, replicas=None):
    """The 3-sigma level of ``err`` combined in quadrature with a model accuracy (NaN sigma counts as 0)."""
    err = 0.0 if err is None or not math.isfinite(err) else err
    return math.hypot(sigma_level(replicas) * err, model)


def finite_times(ds):
    """Index of the last log-grid sample with a finite temperature in every replica.

    A run stopped early (``complete = "false"``) keeps NaN after the stop.
    """
    T = ds.temperature.values
    ok = np.all(np.isfinite(T), axis=0)
    return int(np.nonzero(ok)[0].max()) if ok.any() else -1


def sampled_temperature(ds):
    """(t (n,), T (R, n)) on the log grid up to the last sample finite in every replica, t = 0 included."""
    k = finite_times(ds) + 1
    return ds.time.values[:k], ds.temperature.values[:, :k]
