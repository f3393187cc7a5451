"""The coefficient of normal restitution eps(v_n), the reference (NumPy) form.

Paper: eps = |v'_12 / v_12| for the normal component (main text, before Eq. 1); the
viscoelastic series eps(v) = 1 - c1 v^{1/5} + c2 v^{2/5} (main text, after Eq. 2;
Brilliantov & Poeschel). The two-term series has its minimum at v* = (c1 / (2 c2))^5,
where eps_min = 1 - c1^2 / (4 c2), and rises beyond it, which is unphysical (the full
series keeps decreasing): past v* the law is held at eps_min. With c2 = 0 the series
decreases for all v. Either way eps is clipped into [0, 1]. The engine's collision kernel
(``engine.restitution.restitution``) is this formula in kernel form; a test holds the two
equal.
"""

from __future__ import annotations

import numpy as np


def viscoelastic_v_star(c1: float, c2: float) -> float:
    """Impact speed v* = (c1 / (2 c2))^5 of the series' minimum (inf when c2 = 0)."""
    return (c1 / (2.0 * c2)) ** 5 if c2 > 0 else np.inf


def viscoelastic_x_star(c1: float, c2: float) -> float:
    """v*^(1/5) = c1 / (2 c2), the cap on v^(1/5) (inf when c2 = 0)."""
    return c1 / (2.0 * c2) if c2 > 0 else np.inf


def viscoelastic_eps_min(c1: float, c2: float) -> float:
    """eps at and beyond v*: 1 - c1^2 / (4 c2); 0 (the clip) when c2 = 0."""
    return 1.0 - c1 ** 2 / (4.0 * c2) if c2 > 0 else 0.0


def viscoelastic_restitution(v_n, c1: float, c2: float):
    """eps(v) = 1 - c1 x + c2 x^2 with x = min(|v|^(1/5), c1/(2 c2)), clipped into [0, 1]."""
    x = np.minimum(np.abs(np.asarray(v_n, dtype=np.float64)) ** 0.2, viscoelastic_x_star(c1, c2))
    return np.clip(1.0 - c1 * x + c2 * x * x, 0.0, 1.0)


def restitution_coefficient(v_n, law: str, value: float | None = None, c1: float | None = None,
                            c2: float | None = None, v_star: float | None = None) -> np.ndarray:
    """eps(v_n) for impact (normal relative) speeds v_n, shape of ``v_n``.

    ``law``: ``constant`` (``value``) or ``viscoelastic`` (``c1``, ``c2``). With ``v_star``
    (a regularisation against inelastic collapse) a collision below that impact speed is
    elastic, eps = 1. The TC model depends on collision history and is not a function of v_n.
    """
    v = np.abs(np.asarray(v_n, dtype=np.float64))
    if law == "constant":
        eps = np.full_like(v, float(value))
    elif law == "viscoelastic":
        eps = viscoelastic_restitution(v, float(c1), float(c2))
    else:
        raise ValueError(f"unknown restitution law {law!r}; use constant or viscoelastic")
    if v_star is not None:
        eps = np.where(v < v_star, 1.0, eps)
    return eps
