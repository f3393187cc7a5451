"""Collision laws: the coefficient of normal restitution eps(v_n).

Each law is a small Python object; the engine compiles in only the branch of
the law it was built with (``ti.static``), and reads the law's parameters from
a field so that changing a value does not change the kernel's code.

Paper: eps = |v'_12 / v_12| for the normal component (main text, before Eq. 1);
viscoelastic series eps(v) = 1 - c1 v^{1/5} + c2 v^{2/5} (main text, after Eq. 2).
"""


from dataclasses import dataclass

import numpy as np

from ..backend import ti

CONSTANT = 0
VISCOELASTIC = 1


@dataclass(frozen=True)
class ConstantRestitution:
    """Constant eps in [0, 1]; eps = 1 is elastic."""

    value: float
    kind: int = CONSTANT

    def __post_init__(self):
        if not 0.0 <= self.value <= 1.0:
            raise ValueError(f"restitution.value: {self.value} is outside [0, 1]")

    def params(self) -> np.ndarray:
        return np.array([self.value, 0.0, 0.0, 0.0])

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
        return (self.c1 / (2.0 * self.c2)) ** 5 if self.c2 > 0 else np.inf

    @property
    def eps_min(self) -> float:
        return 1.0 - self.c1**2 / (4.0 * self.c2) if self.c2 > 0 else 0.0

    def params(self) -> np.ndarray:
        x_star = self.c1 / (2.0 * self.c2) if self.c2 > 0 else np.inf
        return np.array([self.c1, self.c2, min(x_star, 1e300), self.eps_min])

    def __call__(self, v_n):
        x = np.minimum(np.abs(np.asarray(v_n, dtype=float)) ** 0.2, self.params()[2])
        return np.clip(1.0 - self.c1 * x + self.c2 * x * x, 0.0, 1.0)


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
    """eps for normal impact speed v_n >= 0; ``p`` holds ``law.params()``."""
    eps = p[0]
    if ti.static(kind == VISCOELASTIC):
        x = ti.min(fifth_root(v_n), p[2])
        eps = ti.min(ti.max(1.0 - p[0] * x + p[1] * x * x, 0.0), 1.0)
    return eps


@ti.func
def below_v_star(rule: ti.template(), p: ti.template(), v_n):
    """1 when the v* rule (compiled in if ``rule``) makes this impact elastic (p[4] = v_star)."""
    elastic = 0
    if ti.static(rule):
        if v_n < p[4]:
            elastic = 1
    return elastic
