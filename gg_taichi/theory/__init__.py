"""Analytic theory of force-free granular gases (Bodrova, Chechkin, Cherstvy & Metzler).

Pure NumPy/SciPy. Modules: :mod:`.geometry` (volume fraction, fcc lattice), :mod:`.kinetic` (kinetic-theory
parameters of a scene), :mod:`.restitution` (eps(v_n)),
:mod:`.constant` (constant restitution, Eqs. 1-7, S1-S9), :mod:`.viscoelastic`
(Eqs. S10-S18 and the viscoelastic cooling law), :mod:`.sbm` (underdamped scaled
Brownian motion, Eqs. 8-9), :mod:`.sbm_transition` (its exact Gaussian transition over a
finite step), :mod:`.special` (the digamma function of C(beta), without SciPy). Equation
numbers refer to the paper and its Supplement.
"""

from ..lazy import exports

#: public name -> submodule; loaded on first use, so that the spec's validation (geometry,
#: kinetic theory, restitution: NumPy only) does not import SciPy, which the closed forms need
#: (an f32 spec's guard reads Haff's law from `constant`, and does)
_EXPORTS = {
    "constant": ("ballistic_correlation", "c_beta", "diffusivity", "haff_temperature", "haff_temperature_long_time",
                 "msd", "msd_ballistic", "msd_log_slope", "msd_long_time", "rescaled_time", "tamsd",
                 "tamsd_asymptote", "tamsd_sbm_part", "tamsd_sbm_part_asymptote", "tamsd_xi",
                 "velocity_correlation"),
    "geometry": ("PHI_CLOSE_PACKING", "LatticeGeometry", "fcc_cells", "lattice_geometry",
                 "number_density", "volume_fraction"),
    "kinetic": ("TAU_V_FACTORS", "KineticParameters", "carnahan_starling_chi", "carnahan_starling_z",
                "collision_time", "elastic_msd", "haff_time", "initial_diffusivity", "kinetic_parameters",
                "sonine_a2", "tau_v_candidates", "velocity_time", "virial_compressibility"),
    "restitution": ("restitution_coefficient", "viscoelastic_eps_min", "viscoelastic_restitution",
                    "viscoelastic_v_star"),
    "sbm": ("sbm_diffusivity", "sbm_msd", "sbm_tamsd", "sbm_tau_v", "sbm_velocity_correlation",
            "sbm_velocity_variance", "ultraslow_sbm_msd_long_time", "ultraslow_sbm_tamsd_asymptote",
            "ultraslow_velocity_correlation"),
    "sbm_transition": ("Transition", "compose", "ou_transition", "sbm_transition"),
    "special": ("digamma",),
    "viscoelastic": ("VISCO_COOLING_COEFF", "viscoelastic_bound_ballistic", "viscoelastic_bound_sbm", "viscoelastic_clock",
                     "viscoelastic_msd", "viscoelastic_msd_long_time", "viscoelastic_rescaled_time",
                     "viscoelastic_tamsd", "viscoelastic_tamsd_sbm_asymptote",
                     "viscoelastic_tamsd_sbm_part", "viscoelastic_tamsd_xi", "viscoelastic_tau0",
                     "viscoelastic_temperature", "viscoelastic_temperature_long_time",
                     "viscoelastic_velocity_correlation"),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}

__getattr__, __dir__, __all__ = exports(__name__, _HOME)
