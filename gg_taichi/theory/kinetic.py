"""Kinetic theory of the homogeneous cooling state for the paper's scene.

Conventions (see ``notes/kinetic-theory.md``): d = 3, hard spheres of radius ``a``
(diameter sigma = 2a), mass ``m``; temperature T = m<v^2>/3 (energy units);
number density n = N/L^3.

* volume fraction          phi = n pi sigma^3 / 6
* Carnahan-Starling        chi = (1 - phi/2) / (1 - phi)^3
* Enskog collision time    1/tau_c = 4 sqrt(pi) n sigma^2 chi sqrt(T/m)
* Haff time (Eq. 1)        1/tau0  = (1 - eps^2) / (6 tau_c(0)) * (1 + 3 a2 / 16)
* Sonine coefficient       a2 = 16 (1-eps)(1-2 eps^2) / (81 - 17 eps + 30 eps^2 (1-eps))
                           (van Noije & Ernst, d = 3)
* velocity time (Eq. 2)    tau_v(0) = 3 tau_c(0) / 2 * factor  (factor: see TAU_V_FACTORS)
* diffusivity (Eq. 2)      D0 = T0 tau_v(0) / m,    beta = tau0 / tau_v(0)

All times are in the simulation's time unit, lengths in its length unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .geometry import number_density, volume_fraction  # noqa: F401 (re-exported: kinetic theory's n, phi)

#: Candidate multipliers of the paper's tau_v(0) = 3 tau_c(0)/2, as functions of eps.
#:
#: * ``"paper"``: 1 (elastic Enskog velocity-relaxation time, as the paper uses).
#: * ``"enskog-inelastic"``: 2/(1+eps). A collision transfers the fraction (1+eps)/2
#:   of the elastic momentum, so the tagged particle's velocity relaxes (1+eps)/2 times
#:   slower.
#: * ``"sonine"``: 4/(1+eps)^2. First-Sonine Chapman-Enskog self-diffusion of the
#:   cooling state, D = T / (m (nu_v - zeta/2)) with nu_v = (1+eps)/(2 tau_v,el) and
#:   cooling rate zeta = (1-eps^2)/(3 tau_c). It is also the decay time, in the
#:   rescaled time tau of Eq. (5), of the rescaled velocity v sqrt(T0/T).
TAU_V_FACTORS = MappingProxyType({
    "paper": lambda eps: 1.0,
    "enskog-inelastic": lambda eps: 2.0 / (1.0 + eps),
    "sonine": lambda eps: 4.0 / (1.0 + eps) ** 2,
})


def carnahan_starling_chi(phi):
    """Pair correlation at contact, chi = (1 - phi/2)/(1 - phi)^3 (Carnahan-Starling); scalars or arrays."""
    return (1.0 - phi / 2.0) / (1.0 - phi) ** 3


def carnahan_starling_z(phi):
    """Compressibility of the hard-sphere fluid, Z_CS = (1 + phi + phi^2 - phi^3) / (1 - phi)^3 (Carnahan-Starling)."""
    return (1 + phi + phi ** 2 - phi ** 3) / (1 - phi) ** 3


def collision_time(n_particles, box_length, radius, mass, temperature):
    """Enskog mean free time tau_c, 1/tau_c = 4 sqrt(pi) n sigma^2 chi sqrt(T/m).

    ``temperature`` is T = m<v^2>/3 (may be an array; tau_c scales as T^{-1/2}); inf at
    T = 0. n sigma^2 = 4 N (a/L)^2 / L, written so that no power of L can overflow. The
    spec's default first log time is tau_c(0)/100, so this arithmetic fixes the datasets'
    time grids: change it only knowing that.
    """
    chi = carnahan_starling_chi(volume_fraction(n_particles, box_length, radius))
    ratio = radius / box_length
    n_sigma2 = 4.0 * n_particles * ratio * ratio / box_length
    omega = 4.0 * math.sqrt(math.pi) * n_sigma2 * chi * np.sqrt(temperature / mass)
    with np.errstate(divide="ignore"):
        return np.divide(1.0, omega)


def virial_compressibility(virial, n_particles, temperature, duration):
    """Compressibility Z = PV/(N T) = 1 + W / (3 N T dt) of hard spheres from the collision virial
    W = sum m r_ij . dv_i over an interval dt of mean temperature T (virial theorem; compared with
    Carnahan-Starling's Z(phi) in the report). Scalars or arrays."""
    return 1.0 + virial / (3.0 * n_particles * temperature * duration)


def sonine_a2(restitution):
    """Second Sonine coefficient of the homogeneous cooling state (van Noije & Ernst, d = 3)."""
    e = np.asarray(restitution, dtype=float)
    return 16.0 * (1.0 - e) * (1.0 - 2.0 * e ** 2) / (81.0 - 17.0 * e + 30.0 * e ** 2 * (1.0 - e))


def haff_time(tau_c0, restitution, sonine=True):
    """Haff time tau0 of Eq. (1): 1/tau0 = (1-eps^2)/(6 tau_c(0)), times (1 + 3 a2/16) if ``sonine``."""
    e = np.asarray(restitution, dtype=float)
    rate = (1.0 - e ** 2) / (6.0 * tau_c0)
    if sonine:
        rate = rate * (1.0 + 3.0 * sonine_a2(e) / 16.0)
    return 1.0 / rate


def velocity_time(tau_c0):
    """The paper's velocity-correlation time, Eq. (2): tau_v(0) = 3 tau_c(0) / 2 (elastic Enskog)."""
    return 1.5 * tau_c0


def initial_diffusivity(temperature, tau_v0, mass):
    """Eq. (2) at t = 0: D0 = T0 tau_v(0) / m (length^2/time)."""
    return temperature * tau_v0 / mass


def elastic_msd(t, tau_v, diffusivity):
    """MSD of a tagged particle of the elastic gas (Ornstein-Uhlenbeck velocity, constant T):
    <R^2(t)> = 6 D [t - tau_v (1 - e^(-t/tau_v))]; ballistic (3T/m) t^2, then 6 D t."""
    t = np.asarray(t, dtype=float)
    return 6 * diffusivity * (t - tau_v * -np.expm1(-t / tau_v))


def tau_v_candidates(tau_c0, restitution):
    """All candidate velocity-correlation times tau_v(0) = 3 tau_c(0)/2 * factor (dict name -> value)."""
    base = velocity_time(tau_c0)
    return {name: base * f(restitution) for name, f in TAU_V_FACTORS.items()}


@dataclass(frozen=True)
class KineticParameters:
    """Kinetic-theory numbers of one scene (times in simulation units, T in energy units).

    ``tau0`` includes the Sonine a2 correction, ``tau0_maxwell`` does not; ``tau_v0``,
    ``D0`` and ``beta = tau0 / tau_v0`` use the candidate named ``tau_v_factor``.
    """

    phi: float
    chi: float
    tau_c0: float
    tau0: float
    tau0_maxwell: float
    a2: float
    tau_v0: float
    D0: float
    beta: float
    tau_v_factor: str
    tau_v0_paper: float
    tau_v0_enskog_inelastic: float
    tau_v0_sonine: float

    @property
    def tau_v_candidates(self):
        """Dict name -> tau_v(0) of all candidates (see :data:`TAU_V_FACTORS`)."""
        return {"paper": self.tau_v0_paper, "enskog-inelastic": self.tau_v0_enskog_inelastic,
                "sonine": self.tau_v0_sonine}


def kinetic_parameters(n_particles, box_length, radius, mass, temperature, restitution,
                       tau_v_factor="paper"):
    """Build :class:`KineticParameters` for a constant restitution coefficient (float).

    ``temperature`` is the initial T0 = m<v^2>/3; ``tau_v_factor`` is a key of
    :data:`TAU_V_FACTORS` ("paper", "enskog-inelastic" or "sonine").
    """
    if tau_v_factor not in TAU_V_FACTORS:
        raise ValueError(f"tau_v_factor must be one of {sorted(TAU_V_FACTORS)}, got {tau_v_factor!r}")
    eps = float(restitution)
    if not 0.0 <= eps < 1.0:
        raise ValueError("restitution must lie in [0, 1) for a cooling gas")
    phi = float(volume_fraction(n_particles, box_length, radius))
    tau_c0 = float(collision_time(n_particles, box_length, radius, mass, temperature))
    tau0 = float(haff_time(tau_c0, eps, sonine=True))
    cands = tau_v_candidates(tau_c0, eps)
    tau_v0 = float(cands[tau_v_factor])
    return KineticParameters(
        phi=phi, chi=float(carnahan_starling_chi(phi)), tau_c0=tau_c0, tau0=tau0,
        tau0_maxwell=float(haff_time(tau_c0, eps, sonine=False)), a2=float(sonine_a2(eps)),
        tau_v0=tau_v0, D0=initial_diffusivity(float(temperature), tau_v0, mass), beta=tau0 / tau_v0,
        tau_v_factor=tau_v_factor, tau_v0_paper=float(cands["paper"]),
        tau_v0_enskog_inelastic=float(cands["enskog-inelastic"]),
        tau_v0_sonine=float(cands["sonine"]),
    )
