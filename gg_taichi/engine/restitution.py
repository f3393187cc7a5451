"""Collision laws: the coefficient of normal restitution eps(v_n).

Each law is a small Python object; the engine compiles in only the branch of
the law it was built with (``ti.static``), and reads the law's parameters from
a field so that changing a value does not change the kernel's code.

Paper: eps = |v'_12 / v_12| for the normal component (main text, before Eq. 1);
viscoelastic series eps(v) = 1 - c1 v^{1/5} + c2 v^{2/5} (main text, after Eq. 2).
The NumPy forms of eps(v) live in :mod:`gg_taichi.theory.restitution`; ``restitution``
below is the kernel form of the same formula (tests/engine/test_restitution.py holds the
two equal).

The kernels read the parameters from one field of ``N_PARAMS`` slots (``State.law_p``),
each read by its name, never by a bare index:

==========  ====  ======================  ===================================================
slot        index law                     meaning
==========  ====  ======================  ===================================================
P_VALUE     0     constant                eps
P_C1        0     viscoelastic            c1 [(time / length)^(1/5)]
P_C2        1     viscoelastic            c2 [(time / length)^(2/5)]
P_X_STAR    2     viscoelastic            v*^(1/5) = c1 / (2 c2), the cap on v^(1/5) (1e300: none)
P_EPS_MIN   3     viscoelastic            eps at and beyond v*: 1 - c1^2 / (4 c2)
P_V_STAR    4     either (v* rule)        eps = 1 below this impact speed [length / time]; 0: off
P_TC        5     either (TC model)       eps = 1 within tc of either partner's last collision [time]; 0: off
==========  ====  ======================  ===================================================

Slots 0-3 are the law's own (``law.params()``), 4-5 the :class:`Regularization`'s;
:func:`law_parameters` fills all six.
"""


from dataclasses import dataclass

import numpy as np

from ..backend import ti
from ..theory.restitution import (viscoelastic_eps_min, viscoelastic_restitution, viscoelastic_v_star,
                                  viscoelastic_x_star)

CONSTANT = 0
VISCOELASTIC = 1

#: the parameter slots of ``State.law_p`` (table in the module docstring)
P_VALUE = 0
P_C1 = 0
P_C2 = 1
P_X_STAR = 2
P_EPS_MIN = 3
P_V_STAR = 4
P_TC = 5
#: slots a law's ``params()`` fills (P_VALUE .. P_EPS_MIN)
N_LAW_PARAMS = 4
N_PARAMS = 6

#: stands for an infinite v*^(1/5) in the field (finite in any precision's arithmetic)
X_STAR_NONE = 1e300


@dataclass(frozen=True)
class ConstantRestitution:
    """Constant eps in [0, 1]; eps = 1 is elastic."""

    value: float
    kind: int = CONSTANT

    def __post_init__(self):
        if not 0.0 <= self.value <= 1.0:
            raise ValueError(f"restitution.value: {self.value} is outside [0, 1]")

    def params(self) -> np.ndarray:
        """(N_LAW_PARAMS,) slots: P_VALUE = eps, the rest unused (0)."""
        p = np.zeros(N_LAW_PARAMS)
        p[P_VALUE] = self.value
        return p

    def __call__(self, v_n):
        return np.full_like(np.asarray(v_n, dtype=float), self.value)


@dataclass(frozen=True)
class ViscoelasticRestitution:
    """eps(v) = 1 - c1 v^{1/5} + c2 v^{2/5}, v the normal impact speed.

    The two-term series of Brilliantov & Poeschel has its minimum at
    v* = (c1 / (2 c2))^5, where eps_min = 1 - c1^2 / (4 c2), and rises beyond
    it, which is unphysical (the full series keeps decreasing).  So for
    v > v* the law is held at eps_min: continuous, non-increasing, in [0, 1]
    when eps_min >= 0.  With c2 = 0 the series decreases for all v and is
    clipped at 0.  Either way the result is clipped into [0, 1].
    """

    c1: float
    c2: float
    kind: int = VISCOELASTIC

    def __post_init__(self):
        if self.c1 < 0 or self.c2 < 0:
            raise ValueError("restitution.c1, c2 must be >= 0")

    @property
    def v_star(self) -> float:
        """Impact speed of the series' minimum, (c1 / (2 c2))^5 (inf when c2 = 0)."""
        return viscoelastic_v_star(self.c1, self.c2)

    @property
    def eps_min(self) -> float:
        return viscoelastic_eps_min(self.c1, self.c2)

    def params(self) -> np.ndarray:
        """(N_LAW_PARAMS,) slots P_C1, P_C2, P_X_STAR (X_STAR_NONE for none), P_EPS_MIN."""
        p = np.zeros(N_LAW_PARAMS)
        p[P_C1] = self.c1
        p[P_C2] = self.c2
        p[P_X_STAR] = min(viscoelastic_x_star(self.c1, self.c2), X_STAR_NONE)
        p[P_EPS_MIN] = self.eps_min
        return p

    def __call__(self, v_n):
        return viscoelastic_restitution(v_n, self.c1, self.c2)


@dataclass(frozen=True)
class Regularization:
    """Optional cures for inelastic collapse (issue 7), off unless a spec asks.

    tc: the TC model of Luding & McNamara (Granular Matter 1, 1998): a collision
      is elastic when either partner collided less than ``tc`` ago, so the
      collision rate of a particle cannot exceed ~1/tc [time].
    v_star: eps = 1 for a normal impact speed below ``v_star`` [length/time]: the
      restitution tends to 1 at low impact speed, as real materials do.
    Each is compiled into the collision only when set (``ti.static``).
    """

    tc: float | None = None
    v_star: float | None = None

    def __post_init__(self):
        for k in ("tc", "v_star"):
            v = getattr(self, k)
            if v is not None and not v > 0:
                raise ValueError(f"restitution.{k}: {v} must be > 0, or omit it")

    @property
    def active(self) -> bool:
        return self.tc is not None or self.v_star is not None


def law_parameters(law, regularization: Regularization) -> np.ndarray:
    """(N_PARAMS,) float64 contents of ``State.law_p``: the law's slots, then P_V_STAR and
    P_TC (0 where the rule is off: a rule is compiled in only when set, so 0 is never read)."""
    p = np.zeros(N_PARAMS)
    p[:N_LAW_PARAMS] = law.params()
    p[P_V_STAR] = regularization.v_star or 0.0
    p[P_TC] = regularization.tc or 0.0
    return p


def restitution_law(law: str, **kw):
    """Build a law from its spec name: ``constant`` (value) or ``viscoelastic`` (c1, c2)."""
    if law == "constant":
        return ConstantRestitution(float(kw["value"]))
    if law == "viscoelastic":
        return ViscoelasticRestitution(float(kw["c1"]), float(kw["c2"]))
    raise ValueError(f"restitution.law: unknown law {law!r}; use constant or viscoelastic")


@ti.func
def fifth_root(v):
    """v^(1/5) for v >= 0 in v's precision, without a transcendental of that precision.

    SPIR-V backends have no 64-bit pow (GLSL.std.450), so: exact power-of-two scalings
    bring v into [2^-50, 2^50] (2^50 = (2^10)^5), a single-precision pow gives ~1e-7,
    and two Newton steps on x^5 = v (quadratic convergence: 1e-14, then round-off)
    give the working precision's accuracy (CPU f64: within 1 ulp of ``pow``).
    """
    x = v * 0.0
    if v > 0.0:
        w = v
        s = v * 0.0 + 1.0
        for _ in range(22):  # bounded (22 x 50 binades span f64), so an inf cannot hang the loop
            if w < 8.881784197001252e-16:  # 2^-50
                w = w * 1125899906842624.0  # 2^50
                s = s * 0.0009765625  # 2^-10
            elif w > 1125899906842624.0:
                w = w * 8.881784197001252e-16
                s = s * 1024.0
        x = ti.pow(ti.cast(w, ti.f32), ti.f32(0.2))  # widened to v's precision by the assignment
        for _ in ti.static(range(2)):
            x2 = x * x
            x4 = x2 * x2
            x = x - (x4 * x - w) / (5.0 * x4)
        x = x * s
    return x


@ti.func
def restitution(kind: ti.template(), p: ti.template(), v_n):
    """eps for normal impact speed v_n >= 0; ``p`` holds :func:`law_parameters` (or at
    least the law's slots).  The kernel form of ``theory.restitution.restitution_coefficient``."""
    eps = p[P_VALUE]
    if ti.static(kind == VISCOELASTIC):
        x = ti.min(fifth_root(v_n), p[P_X_STAR])
        eps = ti.min(ti.max(1.0 - p[P_C1] * x + p[P_C2] * x * x, 0.0), 1.0)
    return eps


@ti.func
def below_v_star(rule: ti.template(), p: ti.template(), v_n):
    """1 when the v* rule (compiled in if ``rule``) makes this impact elastic (v_n < p[P_V_STAR])."""
    elastic = 0
    if ti.static(rule):
        if v_n < p[P_V_STAR]:
            elastic = 1
    return elastic
