"""Exact transition of the underdamped SBM (Eq. 8) over a finite interval [t1, t2].

Per Cartesian component the model is linear and Gaussian: with A(t) = [[0, 1], [0, -1/tau_v(t)]]
and Q(t) = diag(0, 2 D(t)/tau_v(t)^2), (x, v) at t2 given (x1, v1) at t1 is Gaussian with

* mean  x2 = x1 + phi_xv v1,  v2 = phi_vv v1   (dPhi/dt = A Phi, Phi(t1) = 1),
* covariance Sigma(t1, t2)                     (dSigma/dt = A Sigma + Sigma A^T + Q, Sigma(t1) = 0).

With Lambda(t) = int_0^t ds/tau_v(s), E(s) = exp(-[Lambda(t2) - Lambda(s)]),
G(s) = int_s^t2 exp(-[Lambda(u) - Lambda(s)]) du and g(s)^2 = 2 D(s)/tau_v(s)^2:

    phi_vv = E(t1),  phi_xv = G(t1),
    Var v = int g^2 E^2 ds,  Cov(x, v) = int g^2 E G ds,  Var x = int g^2 G^2 ds   (s in [t1, t2]).

The law (``tau0``, ``tau_v0``, ``D0``, ``alpha``) is that of :mod:`gg_taichi.theory.sbm`:
D = D0 X^(alpha-1), tau_v = tau_v0 X^(1-alpha), X = 1 + t/tau0, beta = tau0/tau_v0.
Units: times in time, phi_xv in time, Var v in length^2/time^2, Cov in length^2/time,
Var x in length^2 (one Cartesian component).

* alpha = 0 (the ultraslow law): closed forms, derived here (:func:`_ultraslow`);
* any alpha: Gauss-Legendre quadrature on panels no longer than tau_v and than half the
  distance to the law's singularity at t = -tau0, composed exactly (:func:`compose`);
  relative accuracy ~1e-14 (tests: against the midpoint-frozen scheme at dt -> 0,
  Richardson-extrapolated, and against the closed forms).

For constant coefficients (alpha = 1) both reduce to the Ornstein-Uhlenbeck step
:func:`ou_transition`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Gauss-Legendre nodes per panel (outer and inner quadrature)
GL_NODES = 16
#: panel length <= PANEL_TAU_V * tau_v(start) and <= PANEL_SINGULARITY * (tau0 + start)
PANEL_TAU_V = 1.0
PANEL_SINGULARITY = 0.5
#: panels evaluated at once (memory ~ CHUNK * GL_NODES^2 * 8 bytes per array)
CHUNK = 4096

_XI, _W = np.polynomial.legendre.leggauss(GL_NODES)


class Transition(NamedTuple):
    """The transition of one Cartesian component over [t1, t2] (arrays of one shape)."""

    phi_vv: np.ndarray  # v2 = phi_vv v1 (+ noise), dimensionless
    phi_xv: np.ndarray  # x2 = x1 + phi_xv v1 (+ noise), time
    var_v: np.ndarray   # Sigma_vv, length^2/time^2
    cov_xv: np.ndarray  # Sigma_xv, length^2/time
    var_x: np.ndarray   # Sigma_xx, length^2


def ou_transition(h, D, tau_v) -> Transition:
    """Constant coefficients D, tau_v over a step h: the Ornstein-Uhlenbeck transition.

    E = exp(-u), u = h/tau_v: phi_vv = E, phi_xv = tau_v (1 - E), Var v = (D/tau_v)(1 - E^2),
    Cov = D (1 - E)^2, Var x = 2 D tau_v f(u), f(u) = u - 2(1 - e^-u) + (1 - e^-2u)/2.
    """
    h, D, tau_v = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (h, D, tau_v)))
    u = h / tau_v
    one_minus_e = -np.expm1(-u)
    return Transition(np.exp(-u), tau_v * one_minus_e, (D / tau_v) * one_minus_e * (2.0 - one_minus_e),
                      D * one_minus_e**2, 2.0 * D * tau_v * u**3 * _f3(u))


def compose(first: Transition, second: Transition) -> Transition:
    """The transition over [t1, t3] from those over [t1, t2] (first) and [t2, t3] (second).

    Phi13 = Phi23 Phi12, Sigma13 = Phi23 Sigma12 Phi23^T + Sigma23 (all terms of Var x and
    Cov are sums of non-negative numbers for positive phi: no cancellation).
    """
    e, p = second.phi_vv, second.phi_xv
    return Transition(e * first.phi_vv, first.phi_xv + p * first.phi_vv,
                      e * e * first.var_v + second.var_v,
                      e * (first.cov_xv + p * first.var_v) + second.cov_xv,
                      first.var_x + 2.0 * p * first.cov_xv + p * p * first.var_v + second.var_x)


def sbm_transition(t1, t2, tau0, tau_v0, D0, alpha=0.0, method="auto") -> Transition:
    """Exact transition (phi, Sigma) of Eq. (8) over [t1, t2], t2 >= t1 >= 0 (broadcast).

    ``method``: "analytic" (alpha = 0, closed form, any beta), "numeric" (any alpha,
    panel quadrature) or "auto" (analytic for alpha = 0).
    """
    t1, t2 = np.broadcast_arrays(np.asarray(t1, dtype=float), np.asarray(t2, dtype=float))
    if np.any(t2 < t1) or np.any(t1 < 0):
        raise ValueError("sbm_transition needs 0 <= t1 <= t2")
    if method == "auto":
        method = "analytic" if alpha == 0.0 else "numeric"
    if method == "analytic":
        if alpha != 0.0:
            raise ValueError("the closed-form transition exists for alpha = 0 only")
        return _ultraslow(t1, t2, float(tau0), float(tau_v0), float(D0))
    if method != "numeric":
        raise ValueError("method must be 'auto', 'analytic' or 'numeric'")
    return _numeric(t1, t2, float(tau0), float(tau_v0), float(D0), float(alpha))


# --------------------------------------------------------------------------- closed form
def _e1(u):
    """(1 - e^-u)/u, 1 at u = 0 (any sign of u)."""
    safe = np.where(u == 0.0, 1.0, u)
    return np.where(u == 0.0, 1.0, -np.expm1(-safe) / safe)


#: f(u)/u^3 = sum_{n>=3} (-1)^(n+1) (2^(n-1) - 2)/n! u^(n-3), to n = 22
_F3_SERIES = []
_fact = 1.0
for _n in range(1, 23):
    _fact *= _n
    if _n >= 3:
        _F3_SERIES.append((-1) ** (_n + 1) * (2.0 ** (_n - 1) - 2.0) / _fact)


def _f3(u):
    """f(u)/u^3 with f(u) = u - 2(1 - e^-u) + (1 - e^-2u)/2; 1/3 at u = 0.

    The series (|u| < 0.5, truncation < 1e-18 relative) avoids the cancellation of the
    direct form, which loses at most ~1.5 digits at |u| = 0.5.
    """
    u = np.asarray(u, dtype=float)
    small = np.abs(u) < 0.5
    series = np.zeros_like(u)
    for c in reversed(_F3_SERIES):
        series = series * u + c
    safe = np.where(small, 1.0, u)
    direct = (safe + 2.0 * np.expm1(-safe) - 0.5 * np.expm1(-2.0 * safe)) / safe**3
    return np.where(small, series, direct)


def _ultraslow(t1, t2, tau0, tau_v0, D0) -> Transition:
    """alpha = 0: D = D0/X, tau_v = tau_v0 X, Lambda = beta log X (derived here).

    With l = log(X2/X1) >= 0, a = beta - 1, u = a l, c = 2 D0 beta/tau_v0 and
    e1(u) = (1 - e^-u)/u, f3 = f(u)/u^3 (:func:`ou_transition`'s f):

        phi_vv = e^(-beta l),            phi_xv = tau0 X1 l e1(u),
        Var v = c l e1(2u) / X2^2,       Cov = c tau0 l^2 e1(u)^2 / (2 X2),
        Var x = c tau0^2 l^3 f3(u),

    from G(s) = tau0 X_s (1 - (X_s/X2)^a)/a and the integrals in the module docstring in
    y = X_s/X2. Regular at beta = 1 (a = 0). tau0 -> infinity at fixed tau_v0 gives
    :func:`ou_transition` (u -> h/tau_v0).
    """
    beta = tau0 / tau_v0
    a = beta - 1.0
    X1 = 1.0 + t1 / tau0
    X2 = 1.0 + t2 / tau0
    ell = np.log1p((t2 - t1) / (tau0 + t1))
    u = a * ell
    c = 2.0 * D0 * beta / tau_v0
    e1u = _e1(u)
    return Transition(np.exp(-beta * ell), tau0 * X1 * ell * e1u, c * ell * _e1(2.0 * u) / X2**2,
                      c * tau0 * ell**2 * e1u**2 / (2.0 * X2), c * tau0**2 * ell**3 * _f3(u))


# --------------------------------------------------------------------------- quadrature
def _lambda_between(s, d, tau0, tau_v0, alpha):
    """Lambda(s + d) - Lambda(s) for d >= 0 (broadcast); from the offset d itself, so that
    short intervals late in a run keep their relative accuracy."""
    beta = tau0 / tau_v0
    lr = np.log1p(d / (tau0 + s))  # log(X_{s+d} / X_s)
    if alpha == 0.0:
        return beta * lr
    return beta / alpha * (1.0 + s / tau0) ** alpha * np.expm1(alpha * lr)


def _panel_transitions(a, h, tau0, tau_v0, D0, alpha) -> Transition:
    """Transitions over panels [a, a + h] (1-D arrays) by nested Gauss-Legendre quadrature.

    Every integrand is analytic on a panel of length <= tau_v(a) (exponentials vary by
    O(1)) and <= (tau0 + a)/2 (the power laws' branch point at t = -tau0 lies beyond
    twice the panel length), so GL_NODES nodes reach round-off. Nodes are offsets from
    a (never differences of absolute times).
    """
    half = 0.5 * h[:, None]
    off = half * (1.0 + _XI)  # (P, n): outer nodes s_j = a + off_j
    rest = half * (1.0 - _XI)  # b - s_j
    s = a[:, None] + off
    ws = half * _W
    # inner: G(s_j) = int_0^{b - s_j} exp(-[Lambda(s_j + d) - Lambda(s_j)]) dd
    d = 0.5 * rest[..., None] * (1.0 + _XI)  # (P, n, n)
    G = 0.5 * rest * (np.exp(-_lambda_between(s[..., None], d, tau0, tau_v0, alpha)) @ _W)
    E = np.exp(-_lambda_between(s, rest, tau0, tau_v0, alpha))
    g2 = 2.0 * D0 / tau_v0**2 * (1.0 + s / tau0) ** (3.0 * alpha - 3.0)  # 2 D / tau_v^2
    # phi_xv = G(a): one more inner quadrature from the panel's start
    phi_xv = half[:, 0] * (np.exp(-_lambda_between(a[:, None], off, tau0, tau_v0, alpha)) @ _W)
    wg = ws * g2
    return Transition(np.exp(-_lambda_between(a, h, tau0, tau_v0, alpha)), phi_xv,
                      (wg * E * E).sum(-1), (wg * E * G).sum(-1), (wg * G * G).sum(-1))


def _panels(t1, h, tau0, tau_v0, alpha):
    """Panels of [t1, t1 + h] as (starts, lengths): lengths <= min(tau_v(a), (tau0 + a)/2).

    A step that fits one panel keeps its own length h (no round-off from t2 - t1)."""
    def limit(a):
        return min(PANEL_TAU_V * tau_v0 * (1.0 + a / tau0) ** (1.0 - alpha), PANEL_SINGULARITY * (tau0 + a))

    if h <= limit(t1):
        return [t1], [h]
    starts, lengths = [], []
    done = 0.0
    while done < h:
        a = t1 + done
        step = min(limit(a), h - done)
        if h - done - step < 1e-12 * h:  # no sliver of round-off length at the end
            step = h - done
        starts.append(a)
        lengths.append(step)
        done += step
    return starts, lengths


def _numeric(t1, t2, tau0, tau_v0, D0, alpha) -> Transition:
    shape = t1.shape
    if t1.size == 0:
        return Transition(*(np.zeros(shape) for _ in range(5)))
    t1f, hf = t1.ravel(), (t2 - t1).ravel()
    starts, lengths, owner = [], [], []
    for k, (lo, h) in enumerate(zip(t1f, hf)):
        a, w = _panels(float(lo), float(h), tau0, tau_v0, alpha)
        starts.extend(a)
        lengths.extend(w)
        owner.extend([k] * len(a))
    starts, lengths, owner = np.array(starts), np.array(lengths), np.array(owner)
    parts = [_panel_transitions(starts[i:i + CHUNK], lengths[i:i + CHUNK], tau0, tau_v0, D0, alpha)
             for i in range(0, starts.size, CHUNK)]
    panels = Transition(*(np.concatenate([p[j] for p in parts]) for j in range(5)))
    idx = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    out = Transition(*(np.array(c[idx]) for c in panels))  # the first panel of every step
    # compose the further panels of multi-panel steps, one panel index at a time for all steps
    count = np.diff(np.r_[idx, owner.size])
    for j in range(1, int(count.max()) if count.size else 0):
        sel = np.flatnonzero(count > j)
        new = compose(Transition(*(c[sel] for c in out)), Transition(*(c[idx[sel] + j] for c in panels)))
        for c, n in zip(out, new):
            c[sel] = n
    return Transition(*(c.reshape(shape) for c in out))
