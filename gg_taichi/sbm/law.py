"""The SBM's law: D(t) = D0 s^(alpha-1) and tau_v(t) = tau_v0 s^(1-alpha), s = 1 + t/tau0 (Eq. 8),
from a spec's ``sbm:`` block (given, or derived from the EDMD scene's kinetic theory). Pure NumPy:
the report reads it without importing Taichi."""

from dataclasses import dataclass

from ..theory.kinetic import collision_time, initial_diffusivity, kinetic_parameters, velocity_time
from ..theory.sbm import sbm_diffusivity, sbm_tau_v
from ..theory.viscoelastic import viscoelastic_tau0


@dataclass(frozen=True)
class SbmLaw:
    """D(t) = D0 s^(alpha-1), tau_v(t) = tau_v0 s^(1-alpha), s = 1 + t/tau0."""

    D0: float
    tau0: float
    tau_v0: float
    alpha: float = 0.0

    def diffusivity(self, t):
        """D(t) (``theory.sbm.sbm_diffusivity``)."""
        return sbm_diffusivity(t, self.tau0, self.D0, self.alpha)

    def tau_v(self, t):
        """tau_v(t) (``theory.sbm.sbm_tau_v``)."""
        return sbm_tau_v(t, self.tau0, self.tau_v0, self.alpha)


def law_from_spec(sbm) -> SbmLaw:
    """The law of an ``sbm:`` block; ``from_edmd`` derives it from kinetic theory.

    Constant eps: the Haff case, alpha = 0, tau0 from Haff's law (with a2), D0 = T0 tau_v0 / m
    as in the paper, with tau_v0 the kinetic-theory candidate ``sbm.tau_v`` (default
    ``sonine``, 3 tau_c/2 x 4/(1+eps)^2: the one the EDMD gas's velocity correlations
    support, beta = 8.44 +- 0.15 measured against 9.02; the paper's 3 tau_c/2 gives 11.1).  Viscoelastic: alpha = 1/6 (T ~ t^-5/3, D ~ t^-5/6)
    with the leading-order viscoelastic tau0.
    """
    if sbm.law == "ultraslow":
        return SbmLaw(sbm.D0, sbm.tau0, sbm.tau_v0, 0.0)
    if sbm.law == "power":
        return SbmLaw(sbm.D0, sbm.tau0, sbm.tau_v0, sbm.alpha)
    sc = sbm.edmd
    s, r, i = sc.system, sc.restitution, sc.initial
    if r.law == "constant":
        kp = kinetic_parameters(s.n_particles, s.box_length, s.radius, s.mass, i.temperature, r.value,
                                tau_v_factor=sbm.tau_v or "sonine")
        return SbmLaw(kp.D0, kp.tau0, kp.tau_v0, 0.0)
    tau_c = collision_time(s.n_particles, s.box_length, s.radius, s.mass, i.temperature)
    tau_v0 = velocity_time(tau_c)
    return SbmLaw(initial_diffusivity(i.temperature, tau_v0, s.mass),
                  viscoelastic_tau0(s.n_particles, s.box_length, s.radius, s.mass, i.temperature, r.c1),
                  tau_v0, 1.0 / 6.0)
