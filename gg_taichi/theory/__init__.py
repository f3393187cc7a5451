"""Analytic theory of force-free granular gases (Bodrova, Chechkin, Cherstvy & Metzler).

Pure NumPy/SciPy. Modules: :mod:`.kinetic` (kinetic-theory parameters of a scene),
:mod:`.constant` (constant restitution, Eqs. 1-7, S1-S9), :mod:`.viscoelastic`
(Eqs. S10-S18 and the viscoelastic cooling law), :mod:`.sbm` (underdamped scaled
Brownian motion, Eqs. 8-9), :mod:`.sbm_transition` (its exact Gaussian transition over a
finite step). Equation numbers refer to the paper and its Supplement.
"""

from .constant import (
    ballistic_correlation, c_beta, diffusivity, haff_temperature, msd, msd_ballistic,
    msd_long_time, rescaled_time, tamsd, tamsd_asymptote, tamsd_sbm_part,
    tamsd_sbm_part_asymptote, tamsd_xi, velocity_correlation,
)
from .kinetic import (
    TAU_V_FACTORS, KineticParameters, carnahan_starling_chi, collision_time, haff_time,
    kinetic_parameters, number_density, sonine_a2, tau_v_candidates, volume_fraction,
)
from .sbm import (
    sbm_diffusivity, sbm_msd, sbm_tamsd, sbm_tau_v, sbm_velocity_correlation,
    sbm_velocity_variance, ultraslow_sbm_msd_long_time, ultraslow_sbm_tamsd_asymptote,
    ultraslow_velocity_correlation,
)
from .sbm_transition import Transition, compose, ou_transition, sbm_transition
from .viscoelastic import (
    VISCO_COOLING_COEFF, viscoelastic_bound_ballistic, viscoelastic_bound_sbm,
    viscoelastic_msd, viscoelastic_msd_long_time, viscoelastic_rescaled_time,
    viscoelastic_tamsd, viscoelastic_tamsd_sbm_asymptote, viscoelastic_tamsd_sbm_part,
    viscoelastic_tamsd_xi, viscoelastic_tau0, viscoelastic_temperature,
    viscoelastic_temperature_long_time,
)

__all__ = [name for name in dir() if not name.startswith("_")
           and name not in {"constant", "kinetic", "sbm", "sbm_transition", "viscoelastic"}]
