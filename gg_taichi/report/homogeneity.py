"""The homogeneous cooling state (HCS) over time, and the gate it sets for the other checks.

The paper's formulas (Eqs. 1-7, S1-S18) describe the HCS; once shear modes or
clusters grow (:mod:`gg_taichi.analysis.hcs`: long-wavelength kinetic energy
ratio and S(k_min), both ~1 in the HCS) a check whose window reaches past the
breakdown is "not applicable", with the time and the indicator as its reason.
"""

import math
from dataclasses import dataclass

import numpy as np

from ..analysis import hcs_breakdown_time, hcs_indicator
from .common import Check, not_applicable

THRESHOLD = 3.0     # indicator level of a breakdown (analysis.hcs: false alarm ~2e-5 / 6e-3 per sample)
CONSECUTIVE = 3     # samples in a row above it


@dataclass
class Homogeneity:
    """HCS indicators on the log grid (replica, time) and the earliest breakdown (NaN: none seen)."""

    time: np.ndarray
    energy_ratio: np.ndarray | None
    structure_factor: np.ndarray | None
    t_breakdown: float
    measured: bool  # False: the dataset has no positions/velocities to measure it

    def gate(self, name: str, t_needed: float, what: str) -> Check | None:
        """A "not applicable" check if the HCS broke down before ``t_needed``, else None."""
        if self.measured and math.isfinite(self.t_breakdown) and self.t_breakdown < t_needed:
            return not_applicable(name, f"past an HCS breakdown: the gas is inhomogeneous from t = "
                                        f"{self.t_breakdown:.3g} (long-wavelength energy ratio or S(k_min) "
                                        f"> {THRESHOLD:g} for {CONSECUTIVE} samples), but {what} needs the "
                                        f"HCS up to t = {t_needed:.3g}")
        return None

    def limit(self, t_max: float) -> float:
        """``t_max`` cut at the breakdown (for fits whose window can shrink)."""
        return min(t_max, self.t_breakdown) if math.isfinite(self.t_breakdown) else t_max


def homogeneity(ds, spec) -> Homogeneity:
    t = ds.time.values
    if spec.model != "edmd" or "position" not in ds or "velocity" not in ds:
        return Homogeneity(t, None, None, math.nan, False)
    ind = hcs_indicator(ds.position.values, ds.velocity.values, spec.system.box_length)
    # samples after an early stop are NaN: never counted as a breakdown
    e = np.nan_to_num(ind.energy_ratio, nan=0.0)
    s = np.nan_to_num(ind.structure_factor, nan=0.0)
    ind = type(ind)(e, ind.transverse_ratio, ind.longitudinal_ratio, s)
    tb = hcs_breakdown_time(t, ind, threshold=THRESHOLD, consecutive=CONSECUTIVE)
    tb = float(np.nanmin(tb)) if np.any(np.isfinite(tb)) else math.nan
    return Homogeneity(t, e, s, tb, True)


def check_hcs(hom: Homogeneity, spec) -> Check:
    if spec.model != "edmd":
        return not_applicable("hcs-homogeneous", "the SBM model has no spatial structure")
    if not hom.measured:
        return not_applicable("hcs-homogeneous", "needs positions and velocities on the log grid "
                                                 "(output.trajectories: log) to measure the HCS")
    # the level held for CONSECUTIVE samples in a row (what a breakdown is measured on)
    held = [np.min(np.stack([x[..., k:x.shape[-1] - CONSECUTIVE + 1 + k] for k in range(CONSECUTIVE)]), axis=0)
            for x in (hom.energy_ratio, hom.structure_factor)]
    worst = float(max(np.max(h) for h in held))
    if math.isfinite(hom.t_breakdown):
        # measured is a time here: no indicator level beside it
        return Check("hcs-homogeneous", "not applicable", expected=f"indicators < {THRESHOLD:g}",
                     measured=hom.t_breakdown,
                     reason=(f"the HCS broke down at t = {hom.t_breakdown:.3g} (earliest replica): checks "
                             "whose windows reach past it are not applicable; measured = breakdown time"))
    return Check("hcs-homogeneous", "pass", expected=f"indicators < {THRESHOLD:g}", measured=worst,
                 tolerance=THRESHOLD,
                 reason=(f"largest long-wavelength energy ratio or S(k_min) held for {CONSECUTIVE} samples, over all "
                         "samples and replicas; "
                         f"a breakdown is {CONSECUTIVE} samples in a row above {THRESHOLD:g} (HCS fluctuations "
                         "reach it with probability < 1e-2 per sample)"))
