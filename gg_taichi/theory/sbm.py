"""Underdamped scaled Brownian motion (SBM), Eq. (8), and its moments.

Per Cartesian component  dv/dt + v/tau_v(t) = sqrt(2 D(t))/tau_v(t) xi(t), dx/dt = v, with

    D(t) = D0 x^(alpha-1),  tau_v(t) = tau_v0 x^(1-alpha),  x = 1 + t/tau0,  beta = tau0/tau_v0.

(T/m = D/tau_v ~ x^(2 alpha - 2), tau_v ~ T^(-1/2) as for a collision time.) alpha = 0 is
the ultraslow case of the paper (D = D0/x, tau_v = tau_v0 x); alpha = 1/6 mimics the
viscoelastic gas. Start: position 0 and <v_x^2>(0) = ``v2_initial`` (default: thermal,
D0/tau_v0 = T0/m). Units: ``tau0``, ``tau_v0`` time; ``D0`` length^2/time; ``v2_initial``
length^2/time^2. Array arguments broadcast; MSDs are 3-D (length^2).

Exact results (any alpha), with Lambda(t) = int_0^t ds/tau_v(s)
(= beta log x for alpha = 0, (beta/alpha)(x^alpha - 1) otherwise):

* <v(t1) v(t2)> = exp(-[Lambda(t2) - Lambda(t1)]) <v^2>(t1),  t1 <= t2,
* d<v^2>/dt = -2 <v^2>/tau_v + 2 D/tau_v^2, i.e.
  <v^2>(t) = v2_0 e^(-2 Lambda(t)) + int_0^t 2 D(s)/tau_v(s)^2 e^(-2[Lambda(t)-Lambda(s)]) ds.
  alpha = 0, beta != 1:  <v^2> = K x^-2 + (v2_0 - K) x^(-2 beta),  K = beta/(beta-1) D0/tau_v0.
* MSD and time-averaged MSD (Eq. (3)) follow from the correlator; for alpha = 0 in closed
  form (plus one quadrature for the TAMSD), otherwise from an ODE for the cumulative
  integrals and a double quadrature.

Eq. (9) is the alpha = 0 correlator without the initial transient: exact for
v2_initial = K, and for the thermal start the asymptote for t1 >> tau_v0 (the neglected
term -(D0/tau_v0)/(beta-1) (x1 x2)^-beta). Note: the A(t, Delta) term of Eq. (S2) does NOT
vanish for this underdamped model (it does only for overdamped SBM): its time-averaged
MSD is again ~ Delta/t for tau0 << Delta << t (see :func:`ultraslow_sbm_tamsd_asymptote`).
"""

from __future__ import annotations

import numpy as np

from .constant import _lag_and_length, _out, _quad, _time_average, c_beta
from .constant import tamsd as _granular_tamsd


def _beta(tau0, tau_v0):
    return tau0 / tau_v0


def _v2_initial(tau_v0, D0, v2_initial):
    return D0 / tau_v0 if v2_initial is None else float(v2_initial)


def _log_decay(t1, t2, tau0, tau_v0, alpha):
    """Lambda(t2) - Lambda(t1) >= 0 for t1 <= t2 (dimensionless)."""
    beta = _beta(tau0, tau_v0)
    lr = np.log1p(t2 / tau0) - np.log1p(t1 / tau0)
    if alpha == 0.0:
        return beta * lr
    x1a = (1.0 + t1 / tau0) ** alpha
    return beta / alpha * x1a * np.expm1(alpha * lr)


def _require_ultraslow(alpha, beta):
    if alpha != 0.0:
        raise ValueError("the analytic method exists for alpha = 0 only")
    if not beta > 1.0:
        raise ValueError("the analytic alpha = 0 formulas need beta = tau0/tau_v0 > 1")


def sbm_diffusivity(t, tau0, D0, alpha=0.0):
    """D(t) = D0 (1 + t/tau0)^(alpha - 1) (length^2/time)."""
    return _out(D0 * (1.0 + np.asarray(t, dtype=float) / tau0) ** (alpha - 1.0))


def sbm_tau_v(t, tau0, tau_v0, alpha=0.0):
    """tau_v(t) = tau_v0 (1 + t/tau0)^(1 - alpha) (time)."""
    return _out(tau_v0 * (1.0 + np.asarray(t, dtype=float) / tau0) ** (1.0 - alpha))


def sbm_velocity_variance(t, tau0, tau_v0, D0, alpha=0.0, v2_initial=None):
    """<v_x^2>(t) of Eq. (8), exact: closed form for alpha = 0, quadrature otherwise."""
    t = np.asarray(t, dtype=float)
    w0 = _v2_initial(tau_v0, D0, v2_initial)
    beta = _beta(tau0, tau_v0)
    if alpha == 0.0:
        if beta == 1.0:
            raise ValueError("beta = 1 is degenerate (log solution) and not implemented")
        K = beta / (beta - 1.0) * D0 / tau_v0
        lx = np.log1p(t / tau0)
        return _out(K * np.exp(-2.0 * lx) + (w0 - K) * np.exp(-2.0 * beta * lx))
    res = np.empty(t.shape)
    for idx in np.ndindex(t.shape):
        ti = float(t[idx])
        source = lambda s: (2.0 * float(sbm_diffusivity(s, tau0, D0, alpha))
                            / float(sbm_tau_v(s, tau0, tau_v0, alpha)) ** 2
                            * np.exp(-2.0 * _log_decay(s, ti, tau0, tau_v0, alpha)))
        # integrate backwards from ti in u = ti - s: the kernel decays on tau_v(ti)/2
        scale = 0.05 * float(sbm_tau_v(ti, tau0, tau_v0, alpha))
        res[idx] = (w0 * np.exp(-2.0 * _log_decay(0.0, ti, tau0, tau_v0, alpha))
                    + _quad(lambda u: source(ti - u), 0.0, ti, scale))
    return _out(res)


def sbm_velocity_correlation(t1, t2, tau0, tau_v0, D0, alpha=0.0, v2_initial=None):
    """<v_x(t1) v_x(t2)> = exp(-[Lambda(t>) - Lambda(t<)]) <v_x^2>(t<), exact (length^2/time^2)."""
    t1, t2 = np.broadcast_arrays(np.asarray(t1, dtype=float), np.asarray(t2, dtype=float))
    lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
    w = np.asarray(sbm_velocity_variance(lo, tau0, tau_v0, D0, alpha, v2_initial))
    return _out(w * np.exp(-_log_decay(lo, hi, tau0, tau_v0, alpha)))


def ultraslow_velocity_correlation(t1, t2, tau0, tau_v0, D0):
    """Eq. (9): T0 tau0 / (m tau_v0 (beta-1)) (1 + t</tau0)^(beta-2) / (1 + t>/tau0)^beta.

    Exact for alpha = 0 with v2_initial = beta/(beta-1) D0/tau_v0; for the thermal start
    it is the t< >> tau_v0 asymptote of :func:`sbm_velocity_correlation`.
    """
    t1, t2 = np.broadcast_arrays(np.asarray(t1, dtype=float), np.asarray(t2, dtype=float))
    beta = _beta(tau0, tau_v0)
    x1 = 1.0 + np.minimum(t1, t2) / tau0
    x2 = 1.0 + np.maximum(t1, t2) / tau0
    amp = D0 / tau_v0 * beta / (beta - 1.0)  # T0 tau0 / (m tau_v0 (beta - 1))
    return _out(amp * np.exp((beta - 2.0) * np.log(x1) - beta * np.log(x2)))


# --------------------------------------------------------------------------- numerics
class _Cumulative:
    """ODE solution of w = <v^2>, p(t) = int_0^t C(s, t) ds, m = 3-D MSD, M = int_0^t m."""

    def __init__(self, t_max, tau0, tau_v0, D0, alpha, v2_initial):
        self.tau0, self.tau_v0, self.alpha = tau0, tau_v0, alpha
        w0 = _v2_initial(tau_v0, D0, v2_initial)

        def rhs(u, y):  # u = log(1 + t/tau0), dt/du = tau0 e^u
            x = np.exp(u)
            tv = tau_v0 * x ** (1.0 - alpha)
            dd = D0 * x ** (alpha - 1.0)
            w, p, m, _ = y
            return tau0 * x * np.array([-2.0 * w / tv + 2.0 * dd / tv ** 2, w - p / tv, 6.0 * p, m])

        from scipy import integrate  # here: imported only by a model that needs the ODE

        scale = np.array([w0, w0 * tau_v0, w0 * tau_v0 ** 2, w0 * tau_v0 ** 3])
        self.sol = integrate.solve_ivp(rhs, (0.0, np.log1p(t_max / tau0)), [w0, 0.0, 0.0, 0.0],
                                       method="LSODA", dense_output=True, rtol=1e-11,
                                       atol=1e-16 * scale)
        if not self.sol.success:
            raise RuntimeError(f"SBM moment ODE failed: {self.sol.message}")

    def __call__(self, t):
        """Array of shape (4,) + t.shape: w, p, m, M at times t."""
        t = np.asarray(t, dtype=float)
        return self.sol.sol(np.log1p(t.ravel() / self.tau0)).reshape((4,) + t.shape)

    def decay_integral(self, s, d):
        """G(s, s+d) = int_s^{s+d} exp(-[Lambda(t2) - Lambda(s)]) dt2, by quadrature."""
        f = lambda t2: np.exp(-_log_decay(s, t2, self.tau0, self.tau_v0, self.alpha))
        return _quad(f, s, s + d, 0.05 * float(sbm_tau_v(s, self.tau0, self.tau_v0, self.alpha)))


def sbm_msd(t, tau0, tau_v0, D0, alpha=0.0, v2_initial=None, method="auto"):
    """3-D MSD of Eq. (8), <R^2>(t) = 6 int_0^t dt2 int_0^t2 dt1 <v_x(t1) v_x(t2)>, exact.

    ``method``: "analytic" (alpha = 0, beta > 1; closed form), "numeric" (any alpha; ODE
    for the cumulative integrals of the correlator) or "auto" (analytic when possible).
    For alpha = 0: 6 tau0^2 {K/(beta-1) [log X - (1 - X^(1-beta))/(beta-1)]
    + (v2_0 - K)(1 - X^(1-beta))^2 / (2 (beta-1)^2)},  X = 1 + t/tau0.
    """
    beta = _beta(tau0, tau_v0)
    method = _choose(method, alpha, beta)
    t = np.asarray(t, dtype=float)
    if method == "analytic":
        w0 = _v2_initial(tau_v0, D0, v2_initial)
        K = beta / (beta - 1.0) * D0 / tau_v0
        lx = np.log1p(t / tau0)
        q = np.expm1((1.0 - beta) * lx)  # X^(1-beta) - 1
        return _out(6.0 * tau0 ** 2 * (K / (beta - 1.0) * (lx + q / (beta - 1.0))
                                      + (w0 - K) * q ** 2 / (2.0 * (beta - 1.0) ** 2)))
    if t.size == 0 or float(t.max()) == 0.0:
        return _out(np.zeros(t.shape))
    cum = _Cumulative(float(t.max()), tau0, tau_v0, D0, alpha, v2_initial)
    return _out(cum(t)[2])


def sbm_tamsd(delta, t, tau0, tau_v0, D0, alpha=0.0, v2_initial=None, method="auto"):
    """Time-averaged MSD, Eq. (3), of the underdamped SBM (3-D, length^2), exact.

    = 1/(t-Delta) int_0^{t-Delta} [m(s+Delta) - m(s) - 6 p(s) G(s, s+Delta)] ds, which is
    Eq. (S1) with this model's own A term (it has no separate Xi). ``method`` as in
    :func:`sbm_msd`. "analytic" (alpha = 0): the stationary part equals
    (beta/(beta-1))^2 times Eqs. (S3)-(S4) evaluated with beta -> beta-1
    (tau_v0 -> tau0/(beta-1)); the start transient adds one quadrature. "numeric": ODE for
    m and M = int m, and a double quadrature for the p*G term (relative accuracy ~1e-6,
    degrading to ~1e-4 for lags far below tau_v0, where m(s+Delta) - m(s) cancels).
    0 <= delta <= t.
    """
    beta = _beta(tau0, tau_v0)
    method = _choose(method, alpha, beta)
    d, tt = _lag_and_length(delta, t)
    if method == "analytic":
        w0 = _v2_initial(tau_v0, D0, v2_initial)
        K = beta / (beta - 1.0) * D0 / tau_v0
        stationary = (beta / (beta - 1.0)) ** 2 * np.asarray(
            _granular_tamsd(d, tt, tau0, tau0 / (beta - 1.0), D0))
        if w0 == K:
            return _out(stationary)

        def transient(s, dd):
            xs_l = np.log1p(s / tau0)
            q = np.expm1((1.0 - beta) * np.log1p(dd / (tau0 + s)))
            return (3.0 * tau0 ** 2 * (w0 - K) * np.exp((2.0 - 2.0 * beta) * xs_l) * q ** 2
                    / (beta - 1.0) ** 2)

        return _out(stationary + np.asarray(_time_average(d, tt, transient, lambda _: tau0 / beta)))
    if d.size == 0 or float(tt.max()) == 0.0:
        return _out(np.zeros(d.shape))
    cum = _Cumulative(float(tt.max()), tau0, tau_v0, D0, alpha, v2_initial)
    res = np.empty(d.shape)
    for idx in np.ndindex(d.shape):
        di, ti = float(d[idx]), float(tt[idx])
        if di == ti:  # limit delta -> t of Eq. (3): the MSD
            res[idx] = cum(ti)[2]
            continue
        big_m = cum(np.array([ti, di, ti - di]))[3]
        a_term = _quad(lambda s: cum(s)[1] * cum.decay_integral(s, di), 0.0, ti - di,
                       min(tau_v0, di))
        res[idx] = (big_m[0] - big_m[1] - big_m[2] - 6.0 * a_term) / (ti - di)
    return _out(res)


def _choose(method, alpha, beta):
    if method == "auto":
        return "analytic" if alpha == 0.0 and beta > 1.0 else "numeric"
    if method == "analytic":
        _require_ultraslow(alpha, beta)
    elif method != "numeric":
        raise ValueError("method must be 'auto', 'analytic' or 'numeric'")
    return method


def ultraslow_sbm_msd_long_time(t, tau0, tau_v0, D0):
    """alpha = 0, t >> tau0: <R^2> ~ 6 D0 tau0 (beta/(beta-1))^2 log(t/tau0) (derived here).

    The effective diffusivity is D(t) (beta/(beta-1))^2, not D(t): <v^2> lags T/m by the
    factor beta/(beta-1) and the correlation time is (tau0 + t)/(beta - 1), not tau_v(t).
    """
    beta = _beta(tau0, tau_v0)
    return _out(6.0 * D0 * tau0 * (beta / (beta - 1.0)) ** 2 * np.log(np.asarray(t, float) / tau0))


def ultraslow_sbm_tamsd_asymptote(delta, t, tau0, tau_v0, D0):
    """alpha = 0, tau0 << Delta << t: 6 D0 tau0 (beta/(beta-1))^2 C(beta-1) Delta/t (derived here).

    Follows from the analytic form of :func:`sbm_tamsd` and Eq. (S9) with beta -> beta-1.
    """
    d, tt = _lag_and_length(delta, t)
    beta = _beta(tau0, tau_v0)
    return _out(6.0 * D0 * tau0 * (beta / (beta - 1.0)) ** 2 * c_beta(beta - 1.0) * d / tt)
