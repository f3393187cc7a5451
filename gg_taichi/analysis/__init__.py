"""Analysis of granular-gas trajectories (NumPy and the standard library: no SciPy, no Taichi).

Modules
-------
observables
    Temperature ``T = m<v^2>/3``, ensemble MSD ``<R^2(t)>`` and the velocity
    correlator ``<v(t1).v(t2)>`` (paper Eqs. 1, 5, 6) on the log grid.
tamsd
    Time-averaged MSD (paper Eq. 3) on a (length, lag) grid, ergodicity
    breaking parameter, amplitude scatter and aging.
fitting
    Generic fits with covariances: weighted linear least squares, ``fit_curve``,
    power-law and log-law fits.
laws
    The paper's laws fitted: Haff's law, slope of ``<R^2>`` vs ``ln t``, local
    exponents with bootstrap, the velocity correlation's decay, the full TAMSD.
resampling
    Errors from replicas: mean and SE, delete-one jackknife, Student-t levels.
hcs
    Homogeneous-cooling-state monitor (long-wavelength kinetic energy and
    density structure factor at ``k = 2 pi / L``).

Error convention: per-replica particle averages; SE over replicas when
``R >= 2``, over particles when ``R == 1`` (see :mod:`.observables`).
"""

from .observables import (
    Estimate,
    kinetic_energy_per_particle,
    mean_and_sem,
    msd,
    nearest_index,
    split_particles,
    temperature,
    velocity_correlation,
)
from .resampling import jackknife, mean_sem, sigma_level, slope_jackknife, student_t_levels, t_quantile
from .tamsd import (
    TamsdResult,
    aging,
    amplitude_scatter,
    eb_parameter,
    ergodicity_breaking,
    lag_levels,
    log_spaced_steps,
    stream_window,
    tamsd,
    tamsd_from_traces,
)

from ..lazy import exports

#: the fits and the HCS monitor load on first use: a run reads only the TAMSD's grids and statistics, and
#: does not pay for them; the other modules load now. All of it is NumPy and the standard library (no SciPy)
_LAZY = {
    "fitting": ("FitResult", "fit_curve", "fit_log_law", "fit_power_law", "weighted_linear_fit"),
    "laws": ("BootstrapExponent", "fit_haff", "fit_tamsd_model", "fit_velocity_decay", "local_exponent",
             "log_msd_slope", "tamsd_exponent"),
    "hcs": ("HcsIndicator", "first_exceedance", "hcs_breakdown_time", "hcs_indicator",
            "long_wavelength_energy_ratio", "structure_factor_kmin"),
}
__getattr__, __dir__, _lazy_all = exports(__name__, {n: m for m, names in _LAZY.items() for n in names})

__all__ = [
    # observables
    "Estimate", "kinetic_energy_per_particle", "mean_and_sem", "msd", "nearest_index",
    "split_particles", "temperature", "velocity_correlation",
    # tamsd
    "TamsdResult", "aging", "amplitude_scatter", "eb_parameter", "ergodicity_breaking",
    "lag_levels", "log_spaced_steps", "stream_window", "tamsd", "tamsd_from_traces",
    # fitting (generic)
    "FitResult", "fit_curve", "fit_log_law", "fit_power_law", "weighted_linear_fit",
    # laws (the paper's fits)
    "BootstrapExponent", "fit_haff", "fit_tamsd_model", "fit_velocity_decay", "local_exponent",
    "log_msd_slope", "tamsd_exponent",
    # resampling (errors from replicas)
    "jackknife", "mean_sem", "sigma_level", "slope_jackknife", "student_t_levels", "t_quantile",
    # hcs
    "HcsIndicator", "first_exceedance", "hcs_breakdown_time", "hcs_indicator",
    "long_wavelength_energy_ratio", "structure_factor_kmin",
]
