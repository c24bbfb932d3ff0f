"""Fits of the steady segregation profile: P_s from eq. (7), and P_s(size ratio) from eq. (13).

``fit_peclet`` is the paper's one-parameter nonlinear regression of eq. (7) to a measured
phi(zhat), phi0 taken from the data (eq. 10). Its 95% interval is made honest for
coarse-grained data, whose neighbouring points are strongly correlated (over about one
Gaussian width), in one of two ways:

- ``method="blocks"`` (phi given as several independent profiles, e.g. averages over
  consecutive time blocks of a steady run, or several runs): P_s is fitted to the mean
  profile and to each block; the interval is the t-interval of the block estimates.
- ``method="hac"`` (one profile): a heteroscedasticity-and-autocorrelation-consistent
  sandwich variance. With the linearisation ``P - P_true = c . eps`` (c from the Jacobians of
  eq. 7 in P and in phi0, the latter because phi0 is computed from the same data), the
  variance ``sum_ij c_i c_j gamma(|i - j|)`` uses the residual autocovariance ``gamma``
  tapered by a Bartlett window whose length is 6 times the correlation length (the larger of
  the residuals' own e-folding lag and twice the known coarse-graining width in points);
  the t quantile uses the effective number of independent points
  ``n_eff = n / (1 + 2 sum_k w_k rho_k)``.

Residuals of real profiles are partly model error (the inflection near the base, the pure
large layer on top): the HAC interval counts that as correlated noise, so it is wider than
a naive ``curve_fit`` interval, which is also reported (``ci95_iid``) for comparison with the
paper's error bars.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats
from scipy.integrate import trapezoid

from continuum import steady_profile

__all__ = ["PecletFit", "SaturationFit", "fit_peclet", "fit_profiles", "fit_saturation", "halves_z",
           "saturation_curve", "block_correlations", "independent_blocks", "integrated_time"]

_P_MAX_FIT = 1.0e3
_TAPER = 6.0  # Bartlett window length in correlation lengths


@dataclass(frozen=True)
class PecletFit:
    """Result of :func:`fit_peclet` (read-only).

    Attributes
    ----------
    peclet : float
        Fitted P_s (>= 0).
    ci95 : (float, float)
        Honest 95% interval (low clipped at 0).
    stderr : float
        Standard error of P_s.
    ci95_iid : (float, float)
        The naive interval that treats points as independent (like MATLAB's nlparci).
    phi0 : float
        Mean concentration used (eq. 10).
    zhat, phi, fitted, residuals : ndarray, shape (n,)
        Scaled heights, the (mean) measured profile, eq. (7) at the fit, phi - fitted.
    n_eff : float
        Effective number of independent points (HAC) or of blocks.
    method : str
        ``"hac"`` or ``"blocks"``.
    block_peclets : ndarray or None
        P_s of each block (method ``"blocks"``).
    """

    peclet: float
    ci95: tuple
    stderr: float
    ci95_iid: tuple
    phi0: float
    zhat: np.ndarray = field(repr=False)
    phi: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)
    residuals: np.ndarray = field(repr=False)
    n_eff: float = np.nan
    method: str = "hac"
    block_peclets: np.ndarray | None = field(default=None, repr=False)
    scaling: str | None = None

    def to_dict(self):
        """Plain dict (what ``compare.figures.fig4_profiles`` reads)."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


# --------------------------------------------------------------------------- helpers
def _check_profile(zhat, phi):
    z = np.asarray(zhat, dtype=float)
    y = np.asarray(phi, dtype=float)
    if z.ndim != 1 or z.size < 5:
        raise ValueError(f"zhat: must be 1D with at least 5 points, got shape {z.shape}")
    if y.ndim not in (1, 2) or y.shape[-1] != z.size:
        raise ValueError(f"phi: must have shape ({z.size},) or (n_blocks, {z.size}) to match "
                         f"zhat, got {y.shape}")
    if not np.all(np.isfinite(z)) or np.any(np.diff(z) <= 0):
        raise ValueError("zhat: must be finite and strictly increasing")
    if z[0] < -1e-9 or z[-1] > 1 + 1e-9:
        raise ValueError(f"zhat = [{z[0]:g}, {z[-1]:g}]: must lie in [0, 1] (eq. 9)")
    if not np.all(np.isfinite(y)):
        raise ValueError("phi: must be finite (NaN where there are no particles?)")
    if np.any(y < -0.5) or np.any(y > 1.5):
        raise ValueError(f"phi: values {y.min():g} .. {y.max():g} are far outside [0, 1]")
    return z, y


def _mean_weights(z):
    """Weights w with phi0 = w . phi: the trapezoid rule over [z0, z_end] / (z_end - z0)."""
    w = np.zeros(z.size)
    dz = np.diff(z)
    w[:-1] += dz / 2
    w[1:] += dz / 2
    return w / (z[-1] - z[0])


def _phi0_from(z, y):
    return float(trapezoid(y, z) / (z[-1] - z[0]))


def _sse(p, z, y, phi0):
    return float(np.sum((y - steady_profile(z, phi0, p)) ** 2))


def _fit_one(z, y, phi0):
    """Least-squares P_s of eq. (7) with phi0 fixed: a grid search, then a bounded refine."""
    grid = np.concatenate([[0.0], np.logspace(-2, np.log10(_P_MAX_FIT), 80)])
    sse = np.sum((y[None, :] - steady_profile(z[None, :], phi0, grid[:, None])) ** 2, axis=1)
    k = int(np.argmin(sse))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    if hi <= lo:
        return float(grid[k])
    res = optimize.minimize_scalar(_sse, bounds=(lo, hi), args=(z, y, phi0), method="bounded",
                                   options={"xatol": 1e-8 * max(1.0, hi)})
    return float(res.x) if res.fun <= sse[k] else float(grid[k])


def _jacobians(z, phi0, p):
    h = 1e-6 * max(1.0, p)
    jp = (steady_profile(z, phi0, p + h) - steady_profile(z, phi0, max(p - h, 0.0))) / (
        p + h - max(p - h, 0.0))
    e = 1e-6
    jphi0 = (steady_profile(z, min(phi0 + e, 1 - 1e-12), p)
             - steady_profile(z, max(phi0 - e, 1e-12), p)) / (2 * e)
    return jp, jphi0


def _lag_sums(a, b, max_lag):
    """(1/n) sum_i a_i b_{i+k} + a_{i+k} b_i over i, for k = 0..max_lag (symmetrised)."""
    n = a.size
    full = np.correlate(b, a, mode="full")[n - 1: n + max_lag]  # sum_i a_i b_{i+k}
    back = np.correlate(a, b, mode="full")[n - 1: n + max_lag]  # sum_i b_i a_{i+k}
    return (full + back) / (2.0 * n)


def _correlation(lags, lam, alpha):
    return np.exp(-((lags / lam) ** alpha))


def _residual_model(r, proj, lam, alpha, max_lag):
    """Expected lag sums of the residuals M eps with Cov(eps) = R(lam, alpha), M = I - P.

    ``proj`` is the rank-2 linearised fit, ``P = J c^T + K w^T`` given as pairs (u, v) with
    ``P = sum u v^T``. Returns the correlation matrix R and the expected (1/n) sum_i
    (M R M^T)_{i, i+k} for k = 0..max_lag.
    """
    n = r.size
    lags = np.arange(n)
    rho = _correlation(lags, lam, alpha)
    R = rho[np.abs(lags[:, None] - lags[None, :])]
    diag = np.array([(n - k) * rho[k] for k in range(max_lag + 1)]) / n
    out = diag.copy()
    for u, v in proj:
        Rv = R @ v
        out -= 2.0 * _lag_sums(u, Rv, max_lag)
    for u1, v1 in proj:
        for u2, v2 in proj:
            out += _lag_sums(u1, u2, max_lag) * float(v1 @ R @ v2)
    return R, out


def _model_variance(r, c, proj, corr_points):
    """Variance of c . eps under a fitted stationary correlation model of the noise.

    The noise correlation is taken as exp(-(k / lam)^alpha), alpha = 1 (AR(1)-like) or 2
    (Gaussian: coarse-grained white noise), with lam >= the known correlation in points;
    lam, alpha are chosen to match the residual autocorrelation *as the fit distorts it*
    (the expected autocorrelation of M eps, M the linearised residual maker), and the noise
    scale from ``r . r = s^2 tr(M R M^T)``, unbiased under the model. Returns the variance
    and the Satterthwaite degrees of freedom of s^2, ``tr(A)^2 / tr(A^2)``, A = M R M^T.
    """
    n = r.size
    max_lag = max(2, min(n // 3, n - 2))
    emp = np.array([float(r[: n - k] @ r[k:]) for k in range(max_lag + 1)]) / n
    if emp[0] <= 0:
        return 0.0, float(n - 1)
    lam_lo = max(0.2, corr_points)
    lams = np.geomspace(lam_lo, max(lam_lo * 1.01, n / 2.0), 24)
    # match the residual autocorrelation up to its first zero (where it carries signal)
    emp_rho = emp / emp[0]
    cut = np.flatnonzero(emp_rho <= 0)
    kmax = max(int(cut[0]) if cut.size else max_lag, 2)
    best = None
    for alpha in (1.0, 2.0):
        for lam in lams:
            R, model = _residual_model(r, proj, lam, alpha, kmax)
            if model[0] <= 0:
                continue
            miss = float(np.sum((emp_rho[1:kmax + 1] - model[1:] / model[0]) ** 2))
            if best is None or miss < best[0]:
                best = (miss, lam, alpha, R, model[0])
    _, lam, alpha, R, m0 = best
    s2 = emp[0] / m0
    var = s2 * float(c @ R @ c)
    # A = M R M^T, formed for the Satterthwaite degrees of freedom
    A = R.copy()
    Rv = [R @ v for _, v in proj]
    for (u, _), rv in zip(proj, Rv):
        A -= np.outer(u, rv) + np.outer(rv, u)
    for u1, v1 in proj:
        for (u2, _), rv2 in zip(proj, Rv):
            A += float(v1 @ rv2) * np.outer(u1, u2)  # u1 (v1^T R v2) u2^T
    dof = float(np.trace(A) ** 2 / np.sum(A * A))
    return var, dof


# --------------------------------------------------------------------------- time blocks
def block_correlations(n_blocks, block_tau):
    """Correlations rho_k (k = 0..n_blocks-1) of consecutive block means of an AR(1) process.

    ``block_tau`` is the process's correlation time in units of the block length (exponential
    correlation exp(-|s| / tau) in continuous time). Var of a block mean is
    ``2 a (1 - a (1 - e^{-1/a}))`` and the covariance at lag k >= 1 is
    ``a^2 (1 - e^{-1/a})^2 e^{-(k-1)/a}`` (both in units of the process variance), a = tau / L.
    """
    rho = np.zeros(n_blocks)
    rho[0] = 1.0
    a = float(block_tau or 0.0)
    if a <= 0:
        return rho
    e = -np.expm1(-1.0 / a)
    var = 2.0 * a * (1.0 - a * e)
    k = np.arange(1, n_blocks)
    rho[1:] = a * a * e * e * np.exp(-(k - 1) / a) / var
    return rho


def _correlated_mean_factor(n, rho):
    """Var(mean of n equicorrelated-by-lag values) / E[sample variance / n] for correlations rho.

    ``f / g``: f = 1 + 2 sum_k (1 - k/n) rho_k inflates the variance of the mean, and the
    sample variance is low by g = 1 - 2 / (n (n - 1)) sum_k (n - k) rho_k.
    """
    k = np.arange(1, n)
    f = 1.0 + 2.0 * float(np.sum((1.0 - k / n) * rho[1:n]))
    g = 1.0 - 2.0 / (n * (n - 1)) * float(np.sum((n - k) * rho[1:n]))
    return f / max(g, 1e-3)


def integrated_time(t, series):
    """Integrated autocorrelation time [units of t] of the slowest of ``series`` over ``t``.

    Per series the larger of two estimates: the autocorrelation of the linearly detrended
    series summed up to Sokal's automatic window (the first M >= 5 tau(M)), tau =
    sum_{k in -M..M} rho_k * dt / 2 (it sees slow components but is biased low when tau is
    not much shorter than the window); and the AR(1) time -dt / ln(rho_1) from the lag-1
    autocorrelation of the mean-removed series with Kendall's bias correction
    rho_1 + (1 + 4 rho_1) / n (better for a short window). 0 for fewer than 8 times.
    """
    from compare.steady import _acf_long_run_variance

    t = np.asarray(t, dtype=float)
    if t.size < 8:
        return 0.0
    dt = float(np.mean(np.diff(t)))
    out = 0.0
    for y in series:
        y = np.asarray(y, dtype=float)
        x = np.arange(y.size, dtype=float)
        r = y - np.polyval(np.polyfit(x, y, 1), x)
        c0 = float(r @ r) / r.size
        if c0 > 0:
            out = max(out, _acf_long_run_variance(y) / (2.0 * c0) * dt)
        d = y - y.mean()
        if float(d @ d) > 0:
            r1 = float(d[:-1] @ d[1:]) / float(d @ d)
            if r1 > 0:
                r1 = min(r1 + (1.0 + 4.0 * r1) / y.size, 0.999)
                out = max(out, -dt / np.log(r1))
    return out


def independent_blocks(duration, tau, n_blocks, *, spacing=2.0):
    """How many consecutive time blocks of a window are close to independent.

    ``min(n_blocks, floor(duration / (spacing * tau)))``, at least 2: a block should be at
    least ``spacing`` (default 2) integrated autocorrelation times long.
    """
    if not tau > 0:
        return int(n_blocks)
    return int(max(2, min(n_blocks, np.floor(duration / (spacing * tau)))))


# --------------------------------------------------------------------------- P_s
def fit_peclet(zhat, phi, *, phi0=None, correlation_length=None, method="auto",
               confidence=0.95, scaling=None, block_tau=None):
    """Fit P_s of the steady profile, eq. (7), to a measured phi(zhat) (only P_s is free).

    Parameters
    ----------
    zhat : array_like, shape (n,)
        Scaled heights in [0, 1] (eq. 9), increasing (uniform spacing for ``hac``).
    phi : array_like, shape (n,) or (n_blocks, n)
        Small-particle concentration: one time-averaged profile, or several independent
        ones (time blocks or runs) on the same zhat.
    phi0 : float, optional
        Mean concentration (eq. 10); default the trapezoid mean of the (mean) data over
        zhat. When given, its uncertainty is not propagated.
    correlation_length : float, optional
        Correlation length of the noise in zhat units, e.g. the coarse-graining width over
        the flow depth (``scale`` puts it in ``attrs['correlation_length']``). The HAC
        window uses at least twice this; default: only the residuals' own e-folding lag.
    method : {"auto", "hac", "blocks"}
        ``auto``: ``blocks`` when phi has >= 4 blocks, else ``hac`` (see the module docstring).
    confidence : float
        Level of the interval ``ci95`` (default 0.95).
    scaling : str, optional
        Label stored on the result (``"f"`` or ``"d"``).
    block_tau : float, optional
        ``blocks``: the correlation time of the fluctuations in units of the block length
        (e.g. of the centres of mass, :func:`integrated_time`). The spread of block P_s is
        then corrected for the correlation of consecutive blocks (AR(1),
        :func:`block_correlations`): the variance of their mean grows and their sample
        variance is low. Default: blocks taken as independent.

    Returns
    -------
    PecletFit
        ``blocks``: a t interval with n_blocks - 1 dof, its standard error at least the
        mean profile's own least-squares (iid) standard error ``se_iid``, so blocks that do
        not differ (a flow that stopped) cannot give a zero-width interval.
    """
    z, y = _check_profile(zhat, phi)
    if method not in ("auto", "hac", "blocks"):
        raise ValueError(f"method = {method!r}: must be 'auto', 'hac' or 'blocks'")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence = {confidence!r}: must be in (0, 1)")
    blocks = y if y.ndim == 2 else None
    if method == "auto":
        method = "blocks" if blocks is not None and blocks.shape[0] >= 4 else "hac"
    if method == "blocks" and (blocks is None or blocks.shape[0] < 2):
        raise ValueError("method = 'blocks': phi must have shape (n_blocks >= 2, n)")
    ymean = y.mean(axis=0) if blocks is not None else y
    given_phi0 = phi0 is not None
    if given_phi0:
        phi0 = float(phi0)
        if not 0 < phi0 < 1:
            raise ValueError(f"phi0 = {phi0!r}: must be in the open interval (0, 1)")
    else:
        phi0 = _phi0_from(z, ymean)
        if not 0 < phi0 < 1:
            raise ValueError(f"phi: its mean {phi0:g} (phi0, eq. 10) must be in (0, 1)")
    p = _fit_one(z, ymean, phi0)
    fitted = steady_profile(z, phi0, p)
    r = ymean - fitted
    n = z.size
    jp, jphi0 = _jacobians(z, phi0, p)
    jj = float(jp @ jp)
    if jj <= 0:
        raise ValueError("phi: eq. (7) does not depend on P_s here (flat profile at P_s = "
                         f"{p:g}); cannot fit")
    q = stats.t.ppf(0.5 + confidence / 2, max(n - 1, 1))
    se_iid = np.sqrt(float(r @ r) / (n - 1) / jj)
    ci_iid = (max(p - q * se_iid, 0.0), p + q * se_iid)
    block_p = None
    if method == "blocks":
        block_p = np.array([_fit_one(z, yb, phi0 if given_phi0 else _phi0_from(z, yb))
                            for yb in blocks])
        nb = block_p.size
        se = float(np.std(block_p, ddof=1) / np.sqrt(nb))
        if block_tau is not None and block_tau > 0:
            factor = _correlated_mean_factor(nb, block_correlations(nb, block_tau))
            se *= np.sqrt(factor)
            n_eff = float(nb / factor) if factor > 1 else float(nb)
        else:
            n_eff = float(nb)
        se = max(se, float(se_iid))  # the floor: the mean profile's own model-based error
        dof = nb - 1
    else:
        w = _mean_weights(z)
        if given_phi0:
            c = jp / jj
            proj = [(jp, c)]
        else:
            c = (jp - w * float(jphi0 @ jp)) / jj
            proj = [(jp, c), (jphi0, w)]
        dz = (z[-1] - z[0]) / (n - 1)
        corr_points = 2.0 * correlation_length / dz if correlation_length else 0.0
        var, dof = _model_variance(r, c, proj, corr_points)
        se = float(np.sqrt(var))
        n_eff = dof + 1.0
        dof = max(dof, 1.0)
    qt = stats.t.ppf(0.5 + confidence / 2, dof)
    return PecletFit(
        peclet=p, ci95=(max(p - qt * se, 0.0), p + qt * se), stderr=se, ci95_iid=ci_iid,
        phi0=phi0, zhat=z, phi=ymean, fitted=fitted, residuals=r, n_eff=n_eff, method=method,
        block_peclets=block_p, scaling=scaling,
    )


# --------------------------------------------------------------------------- eq. (13)
def saturation_curve(size_ratio, p_max, k):
    """Eq. (13): P_s = P_max (1 - exp(-k (sigma^-1 - 1))), sigma^-1 = d_l / d_s."""
    return p_max * (1.0 - np.exp(-k * (np.asarray(size_ratio, dtype=float) - 1.0)))


@dataclass(frozen=True)
class SaturationFit:
    """Result of :func:`fit_saturation`: P_max, k with 95% intervals, covariance, residuals.

    Attributes
    ----------
    p_max, k : float
        Fitted parameters of eq. (13) (always finite; when ``k_identified`` is False, ``k`` is
        the best value on the searched range, ``k <= 1e3``, and means little).
    ci95_p_max, ci95_k : (float, float)
        Intervals. Identified: Wald intervals. Not identified: from the profile of chi^2 in k,
        with ``inf`` for the unbounded end (all ratios on the plateau: ``ci95_k = (low,
        inf)``, ``ci95_p_max`` from the plateau's mean; all on the initial slope:
        ``ci95_k = (0, high)``, ``ci95_p_max = (low, inf)``).
    covariance : ndarray (2, 2)
        Of (P_max, k) from the fit; may hold inf/NaN when k is not identified.
    residuals : ndarray (m,)
    reduced_chi2 : float
        With weights; NaN without.
    k_identified : bool
        False when the data cannot bound k on one side: the constant (k -> inf) or the
        linear (k -> 0) limit of eq. (13) fits within the interval's chi^2 threshold.
    """

    p_max: float
    k: float
    ci95_p_max: tuple
    ci95_k: tuple
    covariance: np.ndarray = field(repr=False)
    residuals: np.ndarray = field(repr=False)
    reduced_chi2: float = np.nan
    k_identified: bool = True


_K_GRID = np.geomspace(1e-3, 1e3, 601)


def _profile_k(x, y, w, ks):
    """chi^2 (weighted SSE) profiled over P_max, which enters eq. (13) linearly, for each k.

    Returns (chi2 (len(ks),), P_max (len(ks),)). ``k = inf`` gives the constant model.
    """
    g = -np.expm1(-np.outer(ks, x - 1.0))  # (nk, m)
    g[~np.isfinite(ks)] = 1.0
    num = (g * w * y).sum(axis=1)
    den = (g * g * w).sum(axis=1)
    pm = num / den
    chi2 = ((y[None, :] - pm[:, None] * g) ** 2 * w).sum(axis=1)
    return chi2, pm


def fit_saturation(size_ratios, peclets, *, ci95=None, stderr=None, confidence=0.95):
    """Fit P_max and k of eq. (13) to P_s measured at several size ratios.

    Parameters
    ----------
    size_ratios : array_like, shape (m,)
        sigma^-1 = d_l / d_s, each > 1; at least 3 distinct values.
    peclets : array_like, shape (m,)
        Measured P_s.
    ci95 : array_like, shape (m, 2), optional
        The 95% intervals of each P_s (e.g. ``PecletFit.ci95``); weights the fit by
        sigma_i = (high - low) / (2 * 1.96).
    stderr : array_like, shape (m,), optional
        Standard errors of P_s instead of ``ci95``.
    confidence : float
        Interval level (default 0.95).

    Returns
    -------
    SaturationFit
        Wald intervals from the fit's covariance with a t quantile (m - 2 dof). With weights,
        the covariance is scaled up by the reduced chi^2 when that exceeds 1 (scatter larger
        than the error bars is not hidden); without, by the residual variance. The fit
        starts from the minimum of chi^2 profiled over P_max on a k grid (1e-3 .. 1e3).
        When k is not identified (see :class:`SaturationFit`), ``k_identified`` is False and
        the unbounded end of ``ci95_k`` is ``inf``, not a huge Wald number.

    Raises
    ------
    ValueError
        Bad input, or the least-squares optimiser failed (its message included).
    """
    x = np.asarray(size_ratios, dtype=float)
    y = np.asarray(peclets, dtype=float)
    if x.ndim != 1 or y.shape != x.shape:
        raise ValueError(f"size_ratios, peclets: must be 1D of one length, got {x.shape}, {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("size_ratios, peclets: must be finite")
    if np.any(x <= 1):
        raise ValueError(f"size_ratios = {x.tolist()}: each must be > 1 (d_l / d_s)")
    if np.unique(x).size < 3:
        raise ValueError("size_ratios: need at least 3 distinct values for 2 parameters")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence = {confidence!r}: must be in (0, 1)")
    sigma = None
    if ci95 is not None:
        ci = np.asarray(ci95, dtype=float)
        if ci.shape != (x.size, 2) or not np.all(ci[:, 1] > ci[:, 0]):
            raise ValueError(f"ci95: must have shape ({x.size}, 2) with low < high")
        sigma = (ci[:, 1] - ci[:, 0]) / (2 * 1.959964)
    elif stderr is not None:
        sigma = np.asarray(stderr, dtype=float)
        if sigma.shape != x.shape or np.any(~(sigma > 0)) or not np.all(np.isfinite(sigma)):
            raise ValueError(f"stderr: must have shape {x.shape} with every value > 0")
    w = 1.0 / sigma ** 2 if sigma is not None else np.ones_like(x)
    dof = max(x.size - 2, 1)
    q = stats.t.ppf(0.5 + confidence / 2, dof)

    # profile chi^2 over k (P_max in closed form): a start that cannot run away, and the test
    # of whether k is bounded at all
    chi2_k, pm_k = _profile_k(x, y, w, _K_GRID)
    chi2_inf, pm_inf = (float(v[0]) for v in _profile_k(x, y, w, np.array([np.inf])))
    i = int(np.argmin(chi2_k))
    start = (float(pm_k[i]), float(_K_GRID[i]))
    try:
        with np.errstate(over="ignore", invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", optimize.OptimizeWarning)  # judged below
            popt, pcov = optimize.curve_fit(saturation_curve, x, y, p0=start, sigma=sigma,
                                            absolute_sigma=sigma is not None, maxfev=20000)
        popt = np.asarray(popt, dtype=float)
        if not np.all(np.isfinite(popt)):
            raise RuntimeError(f"non-finite parameters {popt.tolist()}")
    except (RuntimeError, ValueError, FloatingPointError) as err:
        if i in (0, _K_GRID.size - 1):  # the optimum is a limit: keep the grid's best value
            popt, pcov = np.array(start), np.full((2, 2), np.inf)
        else:
            raise ValueError(f"eq. (13): the least-squares fit of P_max, k failed ({err}); "
                             f"P_s = {y.tolist()} at d_l/d_s = {x.tolist()}") from err
    res = y - saturation_curve(x, *popt)
    chi2_min = float(np.sum(res ** 2 * w))
    if chi2_min > float(chi2_k[i]) + 1e-12 * max(1.0, float(chi2_k[i])):  # the grid did better
        popt, pcov = np.array(start), np.full((2, 2), np.inf)
        res = y - saturation_curve(x, *popt)
        chi2_min = float(chi2_k[i])
    chi2 = chi2_min / dof if sigma is not None else np.nan
    pcov = np.asarray(pcov, dtype=float)
    if sigma is not None and chi2 > 1:
        pcov = pcov * chi2
    # chi^2 threshold of the profile interval: chi^2_1 with known errors, else F(1, m - 2)
    # (the t quantile squared) on the estimated scale, as the Wald intervals
    if sigma is not None and chi2 <= 1:
        thresh = chi2_min + float(stats.chi2.ppf(confidence, 1))
    else:
        scale = chi2 if sigma is not None else chi2_min / dof
        thresh = chi2_min + q * q * scale
    flat = chi2_inf <= thresh          # the constant model (k -> inf) fits: no upper bound
    linear = float(chi2_k[0]) <= thresh  # k -> 0 (a straight line) fits: no lower bound
    with np.errstate(invalid="ignore"):
        se = np.sqrt(np.diag(pcov))
    identified = not (flat or linear) and bool(np.all(np.isfinite(se)))
    if identified:
        ci_p = (float(popt[0] - q * se[0]), float(popt[0] + q * se[0]))
        ci_k = (float(popt[1] - q * se[1]), float(popt[1] + q * se[1]))
    else:
        ok = chi2_k <= thresh
        inside = _K_GRID[ok]
        pm_in = np.append(pm_k[ok], pm_inf if flat else popt[0])
        k_lo = 0.0 if linear else float(inside.min()) if inside.size else float(popt[1])
        k_hi = np.inf if flat else float(inside.max()) if inside.size else float(popt[1])
        ci_k = (k_lo, k_hi)
        if flat and not linear:  # the plateau: P_max is the (weighted) mean of the data
            q1 = stats.t.ppf(0.5 + confidence / 2, max(x.size - 1, 1))
            if sigma is not None:
                s2 = 1.0 / w.sum() * max(1.0, chi2_inf / max(x.size - 1, 1))
            else:
                s2 = chi2_inf / max(x.size - 1, 1) / x.size
            lo_p = min(float(pm_in.min()), float(pm_inf - q1 * np.sqrt(s2)))
            ci_p = (lo_p, max(float(pm_in.max()), float(pm_inf + q1 * np.sqrt(s2))))
        else:
            ci_p = (float(pm_in.min()), np.inf)
    return SaturationFit(
        p_max=float(popt[0]), k=float(popt[1]), ci95_p_max=ci_p, ci95_k=ci_k,
        covariance=pcov, residuals=res, reduced_chi2=chi2, k_identified=bool(identified),
    )


# --------------------------------------------------------------------------- a whole run
def fit_profiles(profiles, *, window=None, n_blocks=5, kappa=0.01, require_steady=True,
                 steady_kwargs=None, bounds=None):
    """P_s of a run from its (t, z) profiles, for both scalings zhat_f and zhat_d (Fig. 6).

    Steps: the centre-of-mass steady-state test (:func:`compare.steady_state`) gives the
    averaging window (unless ``window`` is given); the profiles are averaged over it
    (``phi`` from the mean volumes) and over ``n_blocks`` consecutive blocks of it -- fewer
    (at least 2), merged, when a block would be shorter than twice the integrated
    autocorrelation time of the centres of mass over the window
    (:func:`integrated_time`, :func:`independent_blocks`); b, s_f and s_d come from the
    averaged stress and density (eqs. 11-12); each scaling (eq. 9) is fitted with
    :func:`fit_peclet`, with the block interval (t quantile, blocks - 1 dof, corrected for
    the remaining AR(1) correlation of consecutive blocks, floored by the mean profile's
    least-squares error) when ``n_blocks >= 4``.

    Parameters
    ----------
    profiles : xarray.Dataset
        Dims (t, z) from :func:`dem.profiles`.
    window : (float, float), optional
        Averaging window [t]; default: from the steady-state test to the end.
    n_blocks : int
        Time blocks for the interval (>= 4 for the block method; 1 for HAC only).
    kappa : float
        Eqs. (11)-(12).
    require_steady : bool
        Without ``window``: raise :class:`compare.NotSteadyError` if the run is not steady
        (default), else average over the last quarter and say so in ``result["steady"]``.
    steady_kwargs : dict, optional
        Passed to :func:`compare.steady_state` (a ``peclet_tolerance`` is resolved first:
        :func:`compare.steady.steady_keywords`).
    bounds : xarray.Dataset, optional
        b, s_f, s_d to scale with (e.g. another window's ``result["bounds"]``, so that two
        parts of a run are compared on the same heights); default: from this window's average.

    Returns
    -------
    dict
        ``steady`` (SteadyState or None), ``window``, ``average`` (Dataset over z),
        ``bounds`` (Dataset: b, s_f, s_d, ...), ``f`` and ``d`` (:class:`PecletFit` for
        zhat_f and zhat_d; ``d`` is None when s_d is undefined), ``f_hac`` and ``d_hac``
        (the mean profile fitted with ``method="hac"``: its interval also counts the
        systematic misfit of eq. (7) as correlated error), ``size_ratio``, ``tau`` (the
        centres of mass' integrated autocorrelation time over the window [t]),
        ``n_blocks_used`` (blocks after merging; None without blocks).
    """
    from compare.bounds import flow_bounds, scale
    from compare.steady import steady_keywords, steady_state
    from dem.profiles import block_average, time_average

    st = None
    if window is None:
        st = steady_state(profiles.t.values, profiles, **steady_keywords(profiles, steady_kwargs, kappa=kappa))
        if st.steady:
            window = st.window
        elif require_steady:
            st.require()
        else:
            t = profiles.t.values
            window = (float(t[0] + 0.75 * (t[-1] - t[0])), float(t[-1]))
    t0, t1 = (float(v) for v in window)
    if not t1 > t0:
        raise ValueError(f"window = {window!r}: must be (t_start, t_end) with t_start < t_end")
    avg = time_average(profiles, t0, t1)
    if bounds is None:
        bounds = flow_bounds(avg, kappa=kappa)
    sel = profiles.sel(t=slice(t0, t1))
    n_times = int(sel.sizes["t"])
    # blocks at least two correlation times of the centres of mass long: merged if shorter
    coms = [sel[k].values for k in ("com_small", "com_large") if k in sel]
    tau = integrated_time(sel.t.values, coms) if coms else 0.0
    duration = float(sel.t.values[-1] - sel.t.values[0]) if n_times > 1 else 0.0
    n_use = independent_blocks(duration, tau, n_blocks) if n_blocks >= 4 else n_blocks
    # phi is all the blocks are fitted for: its volumes alone (the other ~30 fields' block
    # means were most of the analysis' time)
    volumes = [k for k in ("volume_small", "volume") if k in profiles]
    blocks = block_average(profiles[volumes], n_use, t0, t1) if 4 <= n_blocks <= n_times else None
    block_tau = tau / (duration / n_use) if blocks is not None and duration > 0 and tau > 0 else None
    out = {"steady": st, "window": (t0, t1), "average": avg, "bounds": bounds,
           "size_ratio": profiles.attrs.get("size_ratio"), "tau": tau,
           "n_blocks_used": n_use if blocks is not None else None}
    for key, top in (("f", float(bounds.s_f)), ("d", float(bounds.s_d))):
        if not np.isfinite(top) or top <= float(bounds.b):
            out[key] = None
            continue
        sc = scale(avg, float(bounds.b), top)
        zhat = sc.z.values
        if blocks is not None:
            phi = scale(blocks, float(bounds.b), top).phi.transpose("block", "z").values
        else:
            phi = sc.phi.values
        ell = sc.attrs.get("correlation_length")
        out[key] = fit_peclet(zhat, phi, correlation_length=ell, scaling=key,
                              method="blocks" if blocks is not None else "auto",
                              block_tau=block_tau if blocks is not None else None)
        # the same mean profile, interval from its correlated residuals (misfit included)
        out[key + "_hac"] = (fit_peclet(zhat, sc.phi.values, correlation_length=ell,
                                        method="hac", scaling=key)
                             if blocks is not None else out[key])
    return out


#: |z| of a window's two halves (:func:`halves_z`) above which P_s is reported as maybe still
#: creeping (two-sided 1%; ``segcal fit``, compare.reproduce's row notes and extensions).
HALVES_Z_NOTE = 2.58
#: Fewer independent blocks than this under a P_s interval (:func:`fit_profiles`'
#: ``n_blocks_used``: blocks of at least two correlation times) ask for a longer run: with two,
#: the interval has one degree of freedom (t quantile 12.7) and says next to nothing
#: (``segcal fit`` says so; ``compare.reproduce.needs_longer`` extends such runs).
MIN_INTERVAL_BLOCKS = 3


def halves_z(profiles, window, *, n_blocks=5, kappa=0.01, bounds=None) -> float:
    """(P_1 - P_2) / sqrt(se_1^2 + se_2^2) of eq. (7) (zhat_f) fitted to the two halves of the
    averaging window apart (:func:`fit_profiles`), both scaled with the whole window's
    ``bounds`` (default: from its average), so that the halves differ only in phi: each half's
    own bounds would add their noise, which the block errors do not count. About a standard
    normal when the profile is steady and the block errors honest; steadily negative while P_s
    still rises (docs/reproduce.md, "Realisations"). NaN if a half cannot be fitted."""
    from compare.bounds import flow_bounds
    from dem.profiles import time_average

    t0, t1 = (float(v) for v in window)
    mid = 0.5 * (t0 + t1)
    if bounds is None:
        bounds = flow_bounds(time_average(profiles, t0, t1), kappa=kappa)
    fits = []
    for half in ((t0, mid), (mid, t1)):
        try:
            fits.append(fit_profiles(profiles, window=half, n_blocks=n_blocks, kappa=kappa, bounds=bounds)["f"])
        except (ValueError, RuntimeError):
            return math.nan
    if any(f is None or not (np.isfinite(f.stderr) and f.stderr > 0) for f in fits):
        return math.nan
    return float((fits[0].peclet - fits[1].peclet) / math.hypot(fits[0].stderr, fits[1].stderr))


# --------------------------------------------------------------------------- segcal fit
def _ci_text(fit):
    lo, hi = fit.ci95
    how = (f"spread of {fit.block_peclets.size} time blocks, t with {fit.block_peclets.size - 1} dof, "
           f"n_eff = {fit.n_eff:.1f}" if fit.method == "blocks"
           else f"correlated-residual model, n_eff = {fit.n_eff:.1f}")
    return (f"P_s = {fit.peclet:.3f}, 95% [{lo:.3f}, {hi:.3f}] ({how}); phi0 = {fit.phi0:.3f}; "
            f"naive iid interval [{fit.ci95_iid[0]:.3f}, {fit.ci95_iid[1]:.3f}]")


def fit_command(run_dir, *, window=None, n_blocks=5, kappa=0.01, width=0.5, dz=0.1,
                force=False, out_dir=None, echo=print, steady_kwargs=None):
    """``segcal fit RUN_DIR``: P_s for zhat_f and zhat_d, ``fit.json`` and Fig. 4.

    Raises :class:`compare.NotSteadyError` when the run is not steady (unless ``force`` or
    a ``window`` is given). ``steady_kwargs`` go to the steady test (:func:`fit_profiles`).
    Returns the :func:`fit_profiles` result.
    """
    import json
    import os

    import matplotlib.pyplot as plt

    from compare.figures import fig4_profiles
    from dem.profiles import profiles as dem_profiles

    ds = dem_profiles(run_dir, width=width, dz=dz)
    res = fit_profiles(ds, window=window, n_blocks=n_blocks, kappa=kappa,
                       require_steady=not force, steady_kwargs=steady_kwargs)
    st = res["steady"]
    if st is not None:
        echo(st.reason if st.steady else "NOT STEADY (fitted anyway, --force): " + st.reason)
    t0, t1 = res["window"]
    bd = res["bounds"]
    echo(f"averaged over t = {t0:g} .. {t1:g}; b = {float(bd.b):.3f}, s_f = {float(bd.s_f):.3f}, "
         f"s_d = {float(bd.s_d):.3f} d_s")
    record = {"run_dir": os.fspath(run_dir), "window": [t0, t1], "kappa": kappa,
              "size_ratio": res["size_ratio"], "steady": bool(st.steady) if st else None,
              "t_steady": (st.t_steady if st and st.steady else None),
              "b": float(bd.b), "s_f": float(bd.s_f), "s_d": float(bd.s_d), "n_blocks_used": res["n_blocks_used"]}
    for key, name in (("f", "zhat_f (full depth)"), ("d", "zhat_d (dense layer)")):
        fit = res[key]
        if fit is None:
            echo(f"{name}: no fit (s_d undefined)")
            continue
        echo(f"{name}: {_ci_text(fit)}")
        hac = res.get(key + "_hac")
        if hac is not None and hac is not fit:
            echo(f"    with the misfit as correlated error: 95% [{hac.ci95[0]:.3f}, {hac.ci95[1]:.3f}] "
                 f"(n_eff = {hac.n_eff:.1f})")
        record[key] = {"peclet": fit.peclet, "ci95": list(fit.ci95), "stderr": fit.stderr,
                       "ci95_iid": list(fit.ci95_iid), "phi0": fit.phi0, "method": fit.method,
                       "n_eff": fit.n_eff,
                       "block_peclets": None if fit.block_peclets is None else fit.block_peclets.tolist(),
                       "ci95_hac": list(res[key + "_hac"].ci95) if res.get(key + "_hac") else None}
    blocks = res["n_blocks_used"]
    if blocks is not None and blocks < MIN_INTERVAL_BLOCKS:   # the same blocks for both scalings
        echo(f"only {blocks} blocks of two correlation times in the window: the intervals have {blocks - 1} "
             "degree(s) of freedom; a longer run would narrow them")
    if res["f"] is not None:
        z = record["halves_z"] = halves_z(ds, (t0, t1), n_blocks=n_blocks, kappa=kappa, bounds=bd)
        echo(f"the window's two halves fitted apart: z = {z:.2f} (first - second, in standard errors)"
             + (": P_s may still be creeping; a longer run would tell" if abs(z) > HALVES_Z_NOTE else ""))
    fdir = out_dir if out_dir is not None else os.path.join(os.fspath(run_dir), "figures")
    os.makedirs(fdir, exist_ok=True)
    with open(os.path.join(os.fspath(run_dir), "fit.json"), "w") as f:
        json.dump(record, f, indent=1)
    if res["f"] is not None:
        ratio = float(res["size_ratio"] or 1.0)
        fit = res["f"]
        fig = fig4_profiles.plot({ratio: {"zhat": fit.zhat, "phi": np.clip(fit.phi, 0, 1), "fit": fit}},
                                 out_dir=fdir, ncols=1)
        plt.close(fig)
        echo(f"wrote {os.path.join(fdir, 'fig4_profiles.png')} and {os.path.join(os.fspath(run_dir), 'fit.json')}")
    return res
