"""Joint fit of S_r and D_r to transient profiles phi(zhat, t): eq. (6) in time, not eq. (7).

The paper measured only the ratio P_s = S_r / D_r, from steady profiles (eq. 7), and named
fitting the time-dependent solution of eq. (6) as the way to both. ``fit_transient`` does
that: nonlinear least squares over (log S_r, log D_r) of the solution of eq. (6) that
:func:`continuum.solve` gives from the first measured profile (or a given one), sampled at
the measured times and interpolated from its cell centres onto the measured zhat::

    min  sum_{i, j} ( phi(t_i, zhat_j) - phi_model(t_i, zhat_j; S_r, D_r) )^2

Log-parameters keep both rates positive and make the intervals multiplicative (so
ci95_S_r, ci95_D_r and ci95_peclet are never negative and are asymmetric about the fit).

Honest intervals
----------------
Residuals of coarse-grained profiles are correlated along z (over about two Gaussian
widths) and possibly between consecutive profiles. The covariance of the fit is the
sandwich ``A J^T Sigma J A`` (``A = (J^T J)^-1``, J the Jacobian in log-parameters) with a
separable noise model ``Sigma = s^2 R_t (x) R_z``:

- ``R_z``: within a profile, ``exp(-(k / lam)^alpha)`` at a lag of k points, alpha = 1 or 2,
  lam >= twice the known coarse-graining width in points. This is the model of
  :func:`compare.fit.fit_peclet` (``method="hac"``), with one change: lam and alpha are
  chosen to match the residual autocorrelation pooled over profiles *with the profiles as
  blocks* (no lag crosses from one profile to the next), as the fit distorts it (the
  expected lag sums of ``M eps``, ``M = I - J A J^T``).
- ``R_t``: AR(1) in the profile index, ``a^|i - i'|``, a the lag-one correlation of whole
  residual profiles (clipped to [0, 0.9]): snapshots closer in time than the flow's
  correlation time are not independent samples.
- ``s^2`` from ``r . r = s^2 tr(M Sigma M^T)`` (unbiased under the model), the t quantile
  with the Satterthwaite degrees of freedom ``tr(C)^2 / tr(C^2)``, ``C = M Sigma M^T``
  (reported as ``n_eff``, the effective number of independent points).

The noise in the *initial* profile (when it is the first measured one) is not propagated:
the model treats it as exact. Its mean is replaced by the mean over all profiles (mass is
conserved by eq. 6 with no-flux walls, so that is the better estimate of phi0), and the
rest is smoothed away by diffusion within a short time; see docs/transient.md for the
measured coverage. A well-mixed start (``phi_initial=phi0``) avoids the question.

Data that cannot identify both parameters are refused with a ``ValueError`` saying why:
a single profile; profiles that do not change in time beyond the noise (steady profiles
identify only P_s); a Jacobian whose two columns are parallel (|corr(log S_r, log D_r)|
above ``max_correlation``); a fit that runs to the bound of the search box.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
import xarray as xr
from scipy import optimize, stats
from scipy.integrate import trapezoid

from compare.fit import _correlation  # the shared noise-correlation model (fit_peclet's)

__all__ = ["TransientFit", "fit_transient", "transient_profiles", "plot_transient",
           "NotIdentifiableError"]


class NotIdentifiableError(ValueError):
    """The data cannot determine S_r and D_r separately (a ValueError with the reason)."""


@dataclass(frozen=True)
class TransientFit:
    """Result of :func:`fit_transient` (read-only).

    Attributes
    ----------
    S_r, D_r, peclet : float
        Fitted segregation rate [1 / time], diffusive remixing [1 / time] and
        P_s = S_r / D_r.
    ci95_S_r, ci95_D_r, ci95_peclet : (float, float)
        Honest intervals (level ``confidence``), from the log-parameter covariance.
    ci95_iid_S_r, ci95_iid_D_r : (float, float)
        Naive intervals that treat every point as independent, for comparison.
    covariance_log : ndarray, shape (2, 2)
        Covariance of (log S_r, log D_r).
    correlation : float
        corr(log S_r, log D_r).
    phi : xarray.DataArray (t, z)
        The data as fitted.
    model : xarray.DataArray (t, z)
        Eq. (6) at the fit, at the data's times and zhat.
    residuals : xarray.DataArray (t, z)
        phi - model at the fitted times (t > t_initial).
    initial : xarray.DataArray (z)
        The initial profile used, on the model's cell centres.
    t_initial : float
        The time of the initial profile.
    n_eff : float
        Effective number of independent points (Satterthwaite).
    noise : dict
        The fitted noise model: ``sigma``, ``lam_points``, ``alpha``, ``a_t``.
    change_ratio : float
        Variance of the data about their time mean over the noise variance (>> 1 for a
        transient).
    n_solves, solve_seconds, wall_seconds : int, float, float
        Cost: solves of eq. (6), the time spent in them, and the fit's wall time.
    model_settings : dict
        nz, time_tol, scheme of the model.
    """

    S_r: float
    D_r: float
    peclet: float
    ci95_S_r: tuple
    ci95_D_r: tuple
    ci95_peclet: tuple
    ci95_iid_S_r: tuple
    ci95_iid_D_r: tuple
    covariance_log: np.ndarray = field(repr=False)
    correlation: float = np.nan
    phi: xr.DataArray = field(default=None, repr=False)
    model: xr.DataArray = field(default=None, repr=False)
    residuals: xr.DataArray = field(default=None, repr=False)
    initial: xr.DataArray = field(default=None, repr=False)
    t_initial: float = 0.0
    n_eff: float = np.nan
    noise: dict = field(default_factory=dict)
    change_ratio: float = np.nan
    n_solves: int = 0
    solve_seconds: float = 0.0
    wall_seconds: float = 0.0
    model_settings: dict = field(default_factory=dict)
    confidence: float = 0.95

    @property
    def fitted(self):
        """Alias of ``model`` (the fitted model profiles)."""
        return self.model

    def summary(self):
        """One line per parameter: value and interval."""
        def one(name, v, ci):
            return f"{name} = {v:.4g}, {100 * self.confidence:g}% [{ci[0]:.4g}, {ci[1]:.4g}]"
        return "\n".join([one("S_r", self.S_r, self.ci95_S_r), one("D_r", self.D_r, self.ci95_D_r),
                          one("P_s", self.peclet, self.ci95_peclet)
                          + f" (corr(log S_r, log D_r) = {self.correlation:.3f}, "
                            f"n_eff = {self.n_eff:.0f})"])

    def to_dict(self):
        """Plain numbers (for JSON)."""
        keys = ("S_r", "D_r", "peclet", "ci95_S_r", "ci95_D_r", "ci95_peclet", "ci95_iid_S_r",
                "ci95_iid_D_r", "correlation", "t_initial", "n_eff", "noise", "change_ratio",
                "n_solves", "solve_seconds", "wall_seconds", "model_settings", "confidence")
        out = {}
        for k in keys:
            v = getattr(self, k)
            out[k] = list(v) if isinstance(v, tuple) else v
        out["covariance_log"] = np.asarray(self.covariance_log).tolist()
        out["times"] = self.phi.t.values.tolist()
        return out


# --------------------------------------------------------------------------- input
def _check_data(phi):
    if not isinstance(phi, xr.DataArray):
        raise ValueError(f"phi: must be an xarray.DataArray with dims ('t', 'z'), got "
                         f"{type(phi).__name__}")
    if set(phi.dims) != {"t", "z"}:
        raise ValueError(f"phi.dims = {phi.dims}: must be ('t', 'z')")
    phi = phi.transpose("t", "z").astype(float)
    t = np.asarray(phi.t.values, dtype=float)
    z = np.asarray(phi.z.values, dtype=float)
    if t.size < 2:
        raise NotIdentifiableError(
            f"phi has {t.size} profile(s): one profile cannot identify both S_r and D_r "
            "(a steady one gives only P_s = S_r / D_r, see fit_peclet); give a time series")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("phi.t: times must be finite and strictly increasing")
    if z.size < 5 or not np.all(np.isfinite(z)) or np.any(np.diff(z) <= 0):
        raise ValueError(f"phi.z: must hold >= 5 finite, strictly increasing zhat, got {z.size}")
    if z[0] < -1e-9 or z[-1] > 1 + 1e-9:
        raise ValueError(f"phi.z = [{z[0]:g}, {z[-1]:g}]: must lie in [0, 1] (zhat, eq. 9); "
                         "scale the profiles first (compare.transient_profiles)")
    y = phi.values
    if not np.all(np.isfinite(y)):
        raise ValueError("phi: must be finite (NaN where there are no particles?)")
    if y.min() < -0.5 or y.max() > 1.5:
        raise ValueError(f"phi: values {y.min():g} .. {y.max():g} are far outside [0, 1]")
    return phi, t, z, y


def _mean(z, y):
    """Mean over zhat in [0, 1] of profile(s) y on z (ends extended flat)."""
    zz = np.concatenate([[0.0], z, [1.0]])
    yy = np.concatenate([y[..., :1], y, y[..., -1:]], axis=-1)
    return trapezoid(yy, zz, axis=-1)


def _set_mean(p, target):
    """Profile with mean ``target``, keeping pure cells pure and values in [0, 1]."""
    m = float(np.mean(p))
    if m <= 0 or m >= 1 or abs(m - target) < 1e-15:
        return p
    if target < m:
        return p * (target / m)
    return 1.0 - (1.0 - p) * ((1.0 - target) / (1.0 - m))


def _initial(phi_initial, z, y, zc, conserve_mean):
    """The initial profile on the cell centres zc."""
    if phi_initial is None:
        init = np.clip(np.interp(zc, z, y[0]), 0.0, 1.0)
        if conserve_mean:
            init = _set_mean(init, float(np.clip(np.mean(_mean(z, y)), 1e-6, 1 - 1e-6)))
        return init
    if callable(phi_initial):
        vals = np.asarray(phi_initial(zc), dtype=float)
        vals = np.full(zc.size, float(vals)) if vals.ndim == 0 else vals
        if vals.shape != zc.shape:
            raise ValueError(f"phi_initial(z) returned shape {vals.shape}; must be ({zc.size},)")
    else:
        vals = np.asarray(phi_initial, dtype=float)
        if vals.ndim == 0:
            vals = np.full(zc.size, float(vals))
        elif vals.shape == z.shape:
            vals = np.interp(zc, z, vals)
        else:
            raise ValueError(f"phi_initial has shape {vals.shape}: must be a number, a "
                             f"callable of zhat or an array over phi.z ({z.size},)")
    if not np.all(np.isfinite(vals)) or vals.min() < 0 or vals.max() > 1:
        raise ValueError(f"phi_initial: values {np.nanmin(vals):g} .. {np.nanmax(vals):g}; "
                         "must be finite and in [0, 1]")
    return vals


# --------------------------------------------------------------------------- noise model
def _row_lag_sums(a, b, kmax):
    """sum over rows i and j of (a[i, j] b[i, j + k] + b[i, j] a[i, j + k]) / 2, k = 0..kmax."""
    n = a.shape[1]
    return np.array([0.5 * (np.sum(a[:, : n - k] * b[:, k:]) + np.sum(b[:, : n - k] * a[:, k:]))
                     for k in range(kmax + 1)])


def _toeplitz(rho):
    n = rho.size
    idx = np.arange(n)
    return rho[np.abs(idx[:, None] - idx[None, :])]


def _apply_sigma(X, Rt, Rz):
    """(R_t (x) R_z) x for each column x of X (N, p) laid out profile-major (m, n)."""
    m, n = Rt.shape[0], Rz.shape[0]
    out = np.empty_like(X)
    for p in range(X.shape[1]):
        out[:, p] = (Rt @ X[:, p].reshape(m, n) @ Rz).ravel()
    return out


def _noise_model(r, J, corr_points, confidence):
    """Sandwich covariance of the log-parameters under the separable noise model.

    ``r`` (m, n) residuals, ``J`` (m * n, 2) Jacobian in log-parameters. Returns
    (cov, dof, info) with info holding sigma, lam_points, alpha, a_t.
    """
    m, n = r.shape
    N = m * n
    JtJ = J.T @ J
    A = np.linalg.inv(JtJ)
    # temporal AR(1) of whole residual profiles (empirical, lag one)
    c0 = float(np.sum(r * r)) / m
    c1 = float(np.sum(r[:-1] * r[1:])) / (m - 1) if m > 1 else 0.0
    a_t = float(np.clip(c1 / c0, 0.0, 0.9)) if c0 > 0 else 0.0
    Rt = _toeplitz(a_t ** np.arange(m))
    kmax_all = max(2, min(n // 3, n - 2))
    emp = _row_lag_sums(r, r, kmax_all)
    if emp[0] <= 0:
        return np.zeros((2, 2)), float(N - 2), {"sigma": 0.0, "lam_points": np.nan,
                                               "alpha": np.nan, "a_t": a_t}
    emp_rho = emp / emp[0]
    cut = np.flatnonzero(emp_rho <= 0)
    kmax = max(int(cut[0]) if cut.size else kmax_all, 2)
    lam_lo = max(0.2, corr_points)
    lams = np.geomspace(lam_lo, max(lam_lo * 1.01, n / 2.0), 24)
    Jr = [J[:, p].reshape(m, n) for p in range(2)]
    SJJ = {(p, q): _row_lag_sums(Jr[p], Jr[q], kmax) for p in range(2) for q in range(2)}
    best = None
    lags = np.arange(n)
    for alpha in (1.0, 2.0):
        for lam in lams:
            rho = _correlation(lags, lam, alpha)
            Rz = _toeplitz(rho)
            V = _apply_sigma(J, Rt, Rz)
            B = A @ (J.T @ V) @ A
            Vr = [V[:, p].reshape(m, n) for p in range(2)]
            model = m * (n - np.arange(kmax + 1)) * rho[: kmax + 1]
            for p in range(2):
                for q in range(2):
                    model = model - 2.0 * A[p, q] * _row_lag_sums(Jr[p], Vr[q], kmax)
                    model = model + B[p, q] * SJJ[(p, q)]
            if model[0] <= 0:
                continue
            miss = float(np.sum((emp_rho[1: kmax + 1] - model[1:] / model[0]) ** 2))
            if best is None or miss < best[0]:
                best = (miss, lam, alpha, Rz, V, B, model[0])
    _, lam, alpha, Rz, V, B, m0 = best
    s2 = float(emp[0] / m0)
    cov = s2 * B
    # Satterthwaite: C = Sigma + Q K Q^T with Q = [J, V], K = [[B, -A], [-A, 0]]
    Q = np.hstack([J, V])
    K = np.block([[B, -A], [-A, np.zeros((2, 2))]])
    SQ = np.hstack([V, _apply_sigma(V, Rt, Rz)])
    G = Q.T @ Q
    tr_c = float(m0)
    tr_c2 = (float(np.sum(Rt * Rt)) * float(np.sum(Rz * Rz)) + 2.0 * float(np.trace(K @ (Q.T @ SQ)))
             + float(np.trace(K @ G @ K @ G)))
    dof = tr_c ** 2 / tr_c2 if tr_c2 > 0 else float(N - 2)
    return cov, float(dof), {"sigma": math.sqrt(s2), "lam_points": float(lam),
                             "alpha": float(alpha), "a_t": a_t, "_Rz": Rz}


# --------------------------------------------------------------------------- the model
class _Model:
    """Eq. (6) from a fixed initial profile at the data's times, on the data's zhat."""

    def __init__(self, init, t_initial, times, z, nz, time_tol, scheme, backend="scipy"):
        from continuum import cell_centres

        self.init, self.t0, self.times, self.z = init, t_initial, times, z
        self.nz, self.time_tol, self.scheme, self.backend = nz, time_tol, scheme, backend
        self.zc = cell_centres(nz)
        self.cache = {}
        self.n_solves = 0
        self.seconds = 0.0

    def __call__(self, x):
        return self.evaluate(x)[0]

    def evaluate(self, x):
        """(model on the data's zhat (m, n), model on the cell centres (m, nz) or None)."""
        key = tuple(np.round(np.asarray(x, dtype=float), 14))
        if key in self.cache:
            return self.cache[key]
        from continuum import solve

        S, D = math.exp(x[0]), math.exp(x[1])
        out_t = np.concatenate([[self.t0], self.times])
        tic = _time.perf_counter()
        try:
            sol = solve(S, D, self.init, out_t - self.t0, nz=self.nz, scheme=self.scheme,
                        time_tol=self.time_tol, sweep_tol=1e-9, backend=self.backend).values[1:]
            ok = True
        except RuntimeError:  # the solver could not advance: treat as a very bad fit
            sol, ok = np.full((self.times.size, self.nz), np.nan), False
        self.seconds += _time.perf_counter() - tic
        self.n_solves += 1
        if ok:
            prof = np.array([np.interp(self.z, self.zc, row) for row in sol])
        else:
            prof, sol = np.full((self.times.size, self.z.size), 10.0), None
        self.cache[key] = (prof, sol)
        return prof, sol

    def jacobian(self, x, h):
        """d model / d (log S_r, log D_r), with one extra solve instead of two.

        Eq. (6) is invariant under (S_r, D_r, t - t0) -> (c S_r, c D_r, (t - t0) / c), and so
        are its adaptive backward-Euler (FiPy) and BDF (SciPy) solutions: at fixed P_s, d phi / d log S_r = (t - t0) d phi / dt,
        which is the right-hand side of eq. (6) evaluated on the model. Only the direction
        in log D_r at fixed S_r needs a forward difference (step h):
        d/d log S_r |_(D_r) = (t - t0) phi_t - d/d log D_r |_(S_r).
        """
        f0, sol = self.evaluate(x)
        xd = np.array(x, dtype=float)
        xd[1] += h
        jd = (self(xd) - f0) / h
        if sol is None:
            return np.column_stack([np.zeros(f0.size), jd.ravel()])
        S, D = math.exp(x[0]), math.exp(x[1])
        rate = _rhs(sol, S, D, self.scheme)
        scaled = (self.times - self.t0)[:, None] * rate
        js = np.array([np.interp(self.z, self.zc, row) for row in scaled]) - jd
        return np.column_stack([js.ravel(), jd.ravel()])


def _rhs(sol, S, D, scheme):
    """d phi / dt of eq. (6) on the solver's cells (rows of ``sol``): -div of the face flux.

    Face flux upward ``q = -S_r f - D_r (phi_above - phi_below) / dz`` with
    ``f = phibar (1 - phibar)`` (central) or ``phi_above (1 - phi_below)`` (upwind), the
    scheme ``continuum.solve`` uses at this cell Peclet number; q = 0 on the walls.
    """
    from continuum.solve import resolve_scheme

    nz = sol.shape[1]
    dz = 1.0 / nz
    below, above = sol[:, :-1], sol[:, 1:]
    if resolve_scheme(scheme, S, D, nz) == "upwind":
        f = np.clip(above, 0, 1) * (1.0 - np.clip(below, 0, 1))
    else:
        mean = 0.5 * (below + above)
        f = mean * (1.0 - mean)
    q = np.zeros((sol.shape[0], nz + 1))
    q[:, 1:-1] = -S * f - D * (above - below) / dz
    return -(q[:, 1:] - q[:, :-1]) / dz


def _guess(t, z, y, t_initial, init, zc):
    """Starting point (log S_r, log D_r) from the data.

    S_r from the initial fall of the small particles' centre of mass,
    d/dt int zhat phi = -S_r int phi (1 - phi) (eq. 6 with phi equal at both walls), and
    P_s from eq. (7) fitted to the last profile (an underestimate if it is not yet steady).
    """
    from compare.fit import fit_peclet

    T = float(t[-1] - t_initial)
    com0 = float(trapezoid(zc * init, zc) + 0.0)
    coms = np.array([float(trapezoid(z * yy, z)) for yy in y])
    mix = max(float(trapezoid(init * (1 - init), zc)), 1e-3)
    k = int(np.flatnonzero(t > t_initial)[0])
    slope = (com0 - coms[k]) / max(t[k] - t_initial, 1e-300)
    S0 = slope / mix if slope > 0 else 1.0 / T
    S0 = float(np.clip(S0, 0.3 / T, 300.0 / T))
    try:
        P0 = fit_peclet(z, np.clip(y[-1], 0, 1)).peclet
    except ValueError:
        P0 = 5.0
    P0 = float(np.clip(P0, 0.3, 300.0))
    return np.array([math.log(S0), math.log(S0 / P0)])


def _check_changes(y, threshold=1.5):
    """Refuse data whose changes between profiles look like noise alone (before fitting).

    With D(k) the mean squared difference of profiles k apart, steady data with noise
    independent between profiles have D(k) = 2 sigma^2 n at every lag, whatever the noise's
    correlation along z; a transient's D grows with the lag. The ratio of D over the long
    lags (k >= half the number of profiles) to D(1) is ~1 for steady data, refused below
    ``threshold``. Needs >= 3 profiles (else the fit's own checks decide).
    """
    m = y.shape[0]
    if m < 3:
        return
    def msd(k):
        return float(np.mean(np.sum((y[k:] - y[:-k]) ** 2, axis=1)))
    d1 = msd(1)
    long = np.mean([msd(k) for k in range(max(2, (m + 1) // 2), m)])
    ratio = long / d1 if d1 > 0 else 1.0
    if ratio < threshold:
        raise NotIdentifiableError(
            f"the profiles do not change in time beyond the noise: profiles far apart in time "
            f"differ no more than neighbouring ones (mean squared difference at long lags / at "
            f"lag one = {ratio:.2f}; noise alone gives 1; refused below {threshold}). Steady "
            "profiles identify only P_s = S_r / D_r (use fit_peclet), not S_r and D_r")


def _fd_jacobian(model, x, h):
    f0 = model(x).ravel()
    J = np.empty((f0.size, 2))
    for p in range(2):
        xp = np.array(x, dtype=float)
        xp[p] += h
        J[:, p] = (model(xp).ravel() - f0) / h
    return J


def fit_transient(phi, *, phi_initial=None, t_initial=None, nz=100, time_tol=None,
                  scheme="auto", backend="scipy", guess=None, correlation_length=None, confidence=0.95,
                  max_correlation=0.995, conserve_mean=True, coarse_stage=False,
                  max_nfev=40, diff_step=3e-3, refine_tol="auto", initial_draws="auto",
                  refuse=True):
    """Fit S_r and D_r of eq. (6) jointly to a time series of profiles phi(zhat, t).

    Parameters
    ----------
    phi : xarray.DataArray
        Dims (``t``, ``z``): small-particle concentration at >= 2 times on zhat in [0, 1]
        (eq. 9), e.g. from :func:`transient_profiles` (each profile scaled by its own base
        and surface) or any other source. Its ``attrs['correlation_length']`` (zhat units)
        is used unless ``correlation_length`` is given.
    phi_initial : float, array_like over ``phi.z``, or callable of zhat, optional
        phi at ``t_initial``. Default: the first profile (its mean set to the mean over all
        profiles when ``conserve_mean``); that profile is then not fitted.
    t_initial : float, optional
        Time of the initial profile, <= the first fitted time. Default ``phi.t[0]``.
        Profiles at t <= t_initial are not fitted.
    nz : int
        Cells of the model (:func:`continuum.solve`), >= 10.
    time_tol : float, optional
        Time tolerance of the model (``continuum.solve``), in (0, 0.05]. Default 1e-6 with
        the SciPy backend (rtol = atol of BDF: model error ~2e-7), 1e-3 with FiPy (local
        error per backward-Euler step; the time error is then extrapolated away, see
        ``refine_tol``).
    scheme : str
        Flux scheme of the model (``continuum.solve``).
    backend : {"scipy", "fipy"}
        Solver of eq. (6) (``continuum.solve``): ``scipy`` (default; the same cells and
        fluxes by the method of lines, BDF; one solve of 20 profiles costs ~20 ms) or
        ``fipy`` (backward Euler in FiPy, ~2 s per solve; docs/transient.md compares them).
    guess : (float, float), optional
        Starting (S_r, D_r); default from the data (centre-of-mass fall and eq. 7).
    correlation_length : float, optional
        Known correlation length of the noise in zhat units (the coarse-graining width over
        the flow depth); the noise model's length is at least twice it.
    confidence : float
        Level of the intervals (default 0.95), in (0, 1).
    max_correlation : float
        Refuse when |corr(log S_r, log D_r)| exceeds this (only the ratio identified).
    conserve_mean : bool
        With the first profile as initial: give it the mean over all profiles.
    coarse_stage : bool
        First fit a cheaper model (nz / 2, time_tol 1e-2, at most 6 profiles), then the
        full one. Off by default: the solve's cost is mostly its number of time steps, so
        the coarse model saves only about half a solve each, and the guess from the data
        is usually close enough.
    max_nfev : int
        Most model evaluations of the (fine) least-squares stage.
    diff_step : float
        Forward-difference step of the Jacobian in log-parameters.
    refine_tol : float, "auto" or None
        After the fit, Gauss-Newton corrections (at most two, each one solve) with a model
        of this time tolerance; ``auto``: time_tol / 10 with FiPy, None with SciPy (BDF at
        its default tolerance has no time error worth correcting). Backward Euler is first
        order in time: at time_tol = 1e-3 alone the fit is biased by about 2%, after the
        correction by a few tenths of a percent. None: no correction.
    initial_draws : int or "auto"
        Solves that propagate the noise of the first profile, when it is the initial one:
        the initial profile is perturbed by draws of the fitted noise model and the model's
        response is mapped onto the parameters with the linearised fit; their covariance is
        added. ``auto``: with ``phi_initial=None`` 6 (FiPy) or 20 (SciPy), else 0.
    refuse : bool
        False: return the fit even where the identifiability checks after the fit fail
        (bound, correlation, change over noise), for diagnosis; the numbers are then not
        to be trusted. The checks before the fit (one profile, steady changes) still refuse.

    Returns
    -------
    TransientFit

    Raises
    ------
    NotIdentifiableError (a ValueError)
        The data cannot identify both parameters; the message says why.
    ValueError
        Bad input.
    """
    tic = _time.perf_counter()
    phi, t, z, y = _check_data(phi)
    if isinstance(nz, bool) or not isinstance(nz, (int, np.integer)) or nz < 10:
        raise ValueError(f"nz = {nz!r}: must be an integer >= 10")
    if backend not in ("scipy", "fipy"):
        raise ValueError(f"backend = {backend!r}: must be 'scipy' or 'fipy'")
    if time_tol is None:
        time_tol = 1e-6 if backend == "scipy" else 1e-3
    if not (isinstance(time_tol, (int, float)) and 0 < time_tol <= 0.05):
        raise ValueError(f"time_tol = {time_tol!r}: must be in (0, 0.05]")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence = {confidence!r}: must be in (0, 1)")
    if not 0 < max_correlation < 1:
        raise ValueError(f"max_correlation = {max_correlation!r}: must be in (0, 1)")
    if not 0 < diff_step < 0.1:
        raise ValueError(f"diff_step = {diff_step!r}: must be in (0, 0.1)")
    if isinstance(refine_tol, str):
        if refine_tol != "auto":
            raise ValueError(f"refine_tol = {refine_tol!r}: must be 'auto', None or a number")
        refine_tol = time_tol / 10.0 if backend == "fipy" else None
    if refine_tol is not None and not (isinstance(refine_tol, (int, float)) and refine_tol > 0):
        raise ValueError(f"refine_tol = {refine_tol!r}: must be > 0 (or 'auto' or None)")
    if not (initial_draws == "auto" or (isinstance(initial_draws, (int, np.integer))
                                        and not isinstance(initial_draws, bool) and initial_draws >= 0)):
        raise ValueError(f"initial_draws = {initial_draws!r}: must be 'auto' or an integer >= 0")
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, (int, np.integer)) or max_nfev < 3:
        raise ValueError(f"max_nfev = {max_nfev!r}: must be an integer >= 3")
    t_initial = float(t[0]) if t_initial is None else float(t_initial)
    if phi_initial is None and t_initial != float(t[0]):
        raise ValueError(f"t_initial = {t_initial!r}: with phi_initial=None it must be phi.t[0] "
                         f"= {t[0]:g} (the initial profile is the first one)")
    if not math.isfinite(t_initial) or t_initial >= t[-1]:
        raise ValueError(f"t_initial = {t_initial!r}: must be finite and before the last "
                         f"profile (t = {t[-1]:g})")
    if correlation_length is None:
        correlation_length = phi.attrs.get("correlation_length")
    if correlation_length is not None:
        correlation_length = float(correlation_length)
        if not (math.isfinite(correlation_length) and 0 <= correlation_length < 1):
            raise ValueError(f"correlation_length = {correlation_length!r}: must be in [0, 1) "
                             "(zhat units)")
    from continuum import cell_centres
    from continuum.solve import resolve_scheme

    resolve_scheme(scheme, 1.0, 1.0, nz)  # validates the name
    zc = cell_centres(nz)
    init = _initial(phi_initial, z, y, zc, conserve_mean)
    fit_mask = t > t_initial
    tf, yf = t[fit_mask], y[fit_mask]
    _check_changes(y)
    m, n = yf.shape
    T = float(tf[-1] - t_initial)

    # bounds of the search box in log-parameters (rates over the observed span)
    lo = np.array([math.log(1e-3 / T), math.log(1e-5 / T)])
    hi = np.array([math.log(3e3 / T), math.log(3e3 / T)])
    if guess is not None:
        g = np.asarray(guess, dtype=float)
        if g.shape != (2,) or not np.all(np.isfinite(g)) or np.any(g <= 0):
            raise ValueError(f"guess = {guess!r}: must be (S_r, D_r), both finite and > 0")
        x0 = np.log(g)
    else:
        x0 = _guess(t, z, y, t_initial, init, zc)
    x0 = np.clip(x0, lo + 1e-6, hi - 1e-6)

    n_solves, solve_s = 0, 0.0
    stage_solves = {}
    if coarse_stage and nz >= 20:
        pick = np.unique(np.round(np.linspace(0, m - 1, min(m, 6))).astype(int))
        cm = _Model(np.interp(cell_centres(nz // 2), zc, init), t_initial, tf[pick], z,
                    nz // 2, max(time_tol, 1e-2), scheme, backend)
        res_c = optimize.least_squares(lambda x: (cm(x) - yf[pick]).ravel(), x0,
                                       jac=lambda x: cm.jacobian(x, 1e-2), bounds=(lo, hi),
                                       method="trf", x_scale=1.0, xtol=1e-3, ftol=1e-4,
                                       max_nfev=25)
        x0 = np.clip(res_c.x, lo + 1e-6, hi - 1e-6)
        n_solves += cm.n_solves
        solve_s += cm.seconds
        stage_solves["coarse"] = (cm.n_solves, round(cm.seconds, 2))

    model = _Model(init, t_initial, tf, z, nz, time_tol, scheme, backend)
    res = optimize.least_squares(lambda x: (model(x) - yf).ravel(), x0,
                                 jac=lambda x: model.jacobian(x, diff_step),
                                 bounds=(lo, hi), method="trf", x_scale=1.0, xtol=1e-3,
                                 ftol=1e-4, gtol=1e-10, max_nfev=max_nfev)
    x = x_main = res.x
    J = _fd_jacobian(model, x, diff_step)  # plain forward differences for the covariance
    fitted = model(x)
    # refine: Gauss-Newton steps with a model of tighter time tolerance (the first-order
    # time stepping biases the fit by ~2% at time_tol = 1e-3), linearised with J
    refine_steps = 0
    if refine_tol is not None and refine_tol < time_tol:
        fine = _Model(init, t_initial, tf, z, nz, refine_tol, scheme, backend)
        A = np.linalg.inv(J.T @ J)
        f_fine = fine(x)
        g_main = A @ (J.T @ (yf - fitted).ravel())  # what is left of the main stage
        g_fine = A @ (J.T @ (yf - f_fine).ravel())  # a Gauss-Newton step with the fine model
        # error per step ~ tol with a first-order method: global error ~ sqrt(tol), so
        # extrapolate the model-resolution correction from tol to 0 (Richardson in sqrt(tol))
        # (backward Euler, FiPy); BDF (SciPy) is of higher order: a plain Gauss-Newton step
        ratio = math.sqrt(refine_tol / time_tol) if backend == "fipy" else 0.0
        step = g_main + (g_fine - g_main) / (1.0 - ratio)
        x_new = np.clip(x + step, lo, hi)
        fitted = f_fine + (J @ (x_new - x)).reshape(f_fine.shape) + (
            (f_fine - fitted) * (ratio / (1.0 - ratio)))
        x = x_new
        refine_steps = 1
        n_solves += fine.n_solves
        solve_s += fine.seconds
        stage_solves["refine"] = (fine.n_solves, round(fine.seconds, 2))
    r = yf - fitted

    # --- can the data identify both?
    names = ("S_r", "D_r")
    for p in range(2):
        for side, b in (("lower", lo[p]), ("upper", hi[p])):
            if abs(x[p] - b) < 0.05 and refuse:
                raise NotIdentifiableError(
                    f"{names[p]} ran to the {side} bound of the search "
                    f"({math.exp(b):.3g} per unit time for a span of {T:g}): the data do not "
                    f"determine it (S_r = {math.exp(x[0]):.3g}, D_r = {math.exp(x[1]):.3g}). "
                    "Profiles that are steady (or change too little) identify only P_s; fit "
                    "them with fit_peclet, or give a transient")
    dz = float(np.mean(np.diff(z)))
    corr_points = 2.0 * correlation_length / dz if correlation_length else 0.0
    sv = np.linalg.svd(J, compute_uv=False)
    if sv[-1] <= 1e-10 * sv[0]:
        raise NotIdentifiableError(
            "the Jacobian in (log S_r, log D_r) is rank-deficient at the fit (singular values "
            f"{sv[0]:.3g}, {sv[-1]:.3g}): the data do not depend on S_r and D_r separately")
    cov, dof, info = _noise_model(r, J, corr_points, confidence)
    Rz = info.pop("_Rz")
    sig2 = info["sigma"] ** 2
    if initial_draws == "auto":
        initial_draws = (6 if backend == "fipy" else 20) if phi_initial is None else 0
    if initial_draws and sig2 > 0:
        # the first profile's noise, propagated: perturb the initial profile with draws of
        # the fitted noise model (mean removed: the mean is the all-profile mean), and map
        # the change of the model onto the parameters with the linearised fit
        rng = np.random.default_rng(20120)
        Lz = np.linalg.cholesky(Rz + 1e-10 * np.eye(n))
        A = np.linalg.inv(J.T @ J)
        base = model(x_main)
        target = float(np.mean(init))
        shifts = []
        for _ in range(int(initial_draws)):
            eps = info["sigma"] * (Lz @ rng.normal(size=n))
            pert = np.clip(init + np.interp(zc, z, eps), 0.0, 1.0)
            pert = _set_mean(pert, target) if conserve_mean else pert
            model.init = pert
            model.cache.clear()
            shifts.append(A @ (J.T @ (model(x_main) - base).ravel()))
        model.init = init
        n_solves += int(initial_draws)
        solve_s += 0.0
        shifts = np.array(shifts)
        cov = cov + shifts.T @ shifts / shifts.shape[0]
        info["initial_draws"] = int(initial_draws)
        info["initial_share_S_r"] = float((shifts[:, 0] ** 2).mean() / cov[0, 0])
    # does the data change in time beyond the noise?
    ymean = y.mean(axis=0)
    change = float(np.sum((y - ymean) ** 2)) / ((y.shape[0] - 1) * n) if y.shape[0] > 1 else 0.0
    if phi_initial is not None and y.shape[0] == m:  # every profile fitted: include the start
        init_z = np.interp(z, zc, init)
        stack = np.vstack([init_z, y])
        change = float(np.sum((stack - stack.mean(axis=0)) ** 2)) / (stack.shape[0] - 1) / n
    change_ratio = change / sig2 if sig2 > 0 else np.inf
    nu = max(dof, 1.0)
    threshold = max(2.0, float(stats.f.ppf(0.999, nu, nu)))
    if change_ratio < threshold and refuse:
        raise NotIdentifiableError(
            f"the profiles do not change in time beyond the fit's residual scatter (variance "
            f"about their time mean / residual variance = {change_ratio:.2f} < {threshold:.2f}; "
            f"residual sd {info['sigma']:.3g}): either they are steady (which identifies only "
            "P_s = S_r / D_r, use fit_peclet) or eq. (6) does not describe their evolution "
            f"(the fit, not to be trusted: S_r = {math.exp(x[0]):.3g}, D_r = {math.exp(x[1]):.3g}; "
            "refuse=False returns it for diagnosis)")
    stage_solves["main"] = (model.n_solves, round(model.seconds, 2))
    n_solves += model.n_solves - int(info.get("initial_draws", 0))
    solve_s += model.seconds
    sd = np.sqrt(np.diag(cov))
    rho = float(cov[0, 1] / (sd[0] * sd[1])) if sd[0] > 0 and sd[1] > 0 else 0.0
    if abs(rho) > max_correlation and refuse:
        raise NotIdentifiableError(
            f"corr(log S_r, log D_r) = {rho:.4f} (|corr| > max_correlation = {max_correlation}): "
            "the data fix only a combination of S_r and D_r (e.g. the ratio P_s, as steady "
            "profiles do); give profiles from earlier in the transient")
    q = float(stats.t.ppf(0.5 + confidence / 2, nu))
    S, D = math.exp(x[0]), math.exp(x[1])
    sd_p = math.sqrt(max(cov[0, 0] + cov[1, 1] - 2 * cov[0, 1], 0.0))
    ci = lambda v, s: (v * math.exp(-q * s), v * math.exp(q * s))  # noqa: E731
    # the naive interval: independent points
    cov_iid = float(np.sum(r * r)) / max(m * n - 2, 1) * np.linalg.inv(J.T @ J)
    q_iid = float(stats.t.ppf(0.5 + confidence / 2, max(m * n - 2, 1)))
    ci_iid = lambda v, s2: (v * math.exp(-q_iid * math.sqrt(s2)), v * math.exp(q_iid * math.sqrt(s2)))  # noqa: E731

    coords = {"t": phi.t.values, "z": phi.z.values}
    full_model = np.empty_like(y)
    full_model[fit_mask] = fitted
    if (~fit_mask).any():
        full_model[~fit_mask] = np.interp(z, zc, init)[None, :]
    model_da = xr.DataArray(full_model, dims=("t", "z"), coords=coords, name="phi_model",
                            attrs={"long_name": "eq. (6) at the fit", "S_r": S, "D_r": D})
    resid_da = xr.DataArray(r, dims=("t", "z"), coords={"t": tf, "z": phi.z.values},
                            name="residual")
    init_da = xr.DataArray(init, dims=("z",), coords={"z": zc}, name="phi_initial")
    return TransientFit(
        S_r=S, D_r=D, peclet=S / D, ci95_S_r=ci(S, sd[0]), ci95_D_r=ci(D, sd[1]),
        ci95_peclet=ci(S / D, sd_p), ci95_iid_S_r=ci_iid(S, cov_iid[0, 0]),
        ci95_iid_D_r=ci_iid(D, cov_iid[1, 1]), covariance_log=cov, correlation=rho,
        phi=phi, model=model_da, residuals=resid_da, initial=init_da, t_initial=t_initial,
        n_eff=dof + 2.0, noise=info, change_ratio=change_ratio, n_solves=n_solves,
        solve_seconds=solve_s, wall_seconds=_time.perf_counter() - tic,
        model_settings={"nz": nz, "time_tol": time_tol, "scheme": scheme, "backend": backend,
                        "refine_tol": refine_tol, "refine_steps": refine_steps,
                        "stage_solves": stage_solves,
                        "optimizer_status": int(res.status), "nfev": int(res.nfev)},
        confidence=confidence,
    )


# --------------------------------------------------------------------------- item 3: scaling
def transient_profiles(profiles, *, scaling="f", kappa=0.01, n_points=None, t_min=None,
                       t_max=None, bounds_smoothing=1):
    """Scale every profile of a run by its own base and surface: phi(zhat, t) for the fit.

    Each time has its own b(t) and s(t) (eqs. 11-12 on that time's stress and density, via
    :func:`compare.flow_bounds`) and its own zhat = (z - b(t)) / (s(t) - b(t)) (eq. 9, via
    :func:`compare.scale`), so that the bulk compaction seen during segregation (s falls as
    the mixture packs) does not pass into S_r and D_r. The scaled profiles are interpolated
    onto one common zhat grid.

    Parameters
    ----------
    profiles : xarray.Dataset
        Dims (``t``, ``z``) with ``phi``, ``stress_zz`` (and ``density`` for ``scaling="d"``),
        e.g. :func:`dem.profiles`.
    scaling : {"f", "d"}
        Surface s_f (full depth, eq. 11) or s_d (dense layer, eq. 12).
    kappa : float
        Eqs. (11)-(12).
    n_points : int, optional
        Points of the common zhat grid, cell-centred ``(k + 0.5) / n_points``; default the
        number of the run's grid points inside the mean flow depth.
    t_min, t_max : float, optional
        Only times in [t_min, t_max].
    bounds_smoothing : int
        Running median of b(t) and s(t) over this many profiles (odd, >= 1; 1 = none), for
        snapshots whose stress is noisy.

    Returns
    -------
    xarray.DataArray
        ``phi`` over (``t``, ``z`` = zhat) with coords ``b``, ``s``, ``phi0`` over ``t``;
        attrs ``scaling``, ``kappa`` and ``correlation_length`` (width / mean(s - b)). Times
        whose flow has no base or surface (eqs. 11-12 fail: no load yet) are dropped and
        listed in ``attrs['dropped_times']``.
    """
    from compare.bounds import flow_bounds, scale

    if not isinstance(profiles, xr.Dataset) or "t" not in profiles.dims or "z" not in profiles.dims:
        raise ValueError("profiles: must be an xarray.Dataset with dims ('t', 'z')")
    if scaling not in ("f", "d"):
        raise ValueError(f"scaling = {scaling!r}: must be 'f' (s_f, eq. 11) or 'd' (s_d, eq. 12)")
    if (isinstance(bounds_smoothing, bool) or not isinstance(bounds_smoothing, (int, np.integer))
            or bounds_smoothing < 1 or bounds_smoothing % 2 == 0):
        raise ValueError(f"bounds_smoothing = {bounds_smoothing!r}: must be an odd integer >= 1")
    ds = profiles.sel(t=slice(t_min, t_max))
    if ds.sizes["t"] == 0:
        raise ValueError(f"t_min = {t_min!r}, t_max = {t_max!r}: no profile in that window")
    b, s, keep, dropped = [], [], [], []
    for i in range(ds.sizes["t"]):
        try:  # a time without a loaded flow (e.g. particles still falling at the start)
            bd = flow_bounds(ds.isel(t=i), kappa=kappa)
        except ValueError as err:
            dropped.append((float(ds.t[i]), str(err)))
            continue
        keep.append(i)
        b.append(float(bd.b))
        s.append(float(bd.s_f if scaling == "f" else bd.s_d))
    if len(keep) == 0:
        raise ValueError(f"profiles: no time has a loaded flow (eqs. 11-12): {dropped[0][1]}")
    ds = ds.isel(t=keep)
    b, s = np.array(b), np.array(s)
    if bounds_smoothing > 1:
        from scipy.ndimage import median_filter

        b = median_filter(b, size=bounds_smoothing, mode="nearest")
        s = median_filter(s, size=bounds_smoothing, mode="nearest")
    if not np.all(np.isfinite(s)) or np.any(s <= b):
        bad = np.flatnonzero(~np.isfinite(s) | (s <= b))
        raise ValueError(f"profiles: surface s_{scaling} undefined or below the base at t = "
                         f"{ds.t.values[bad][:5].tolist()}")
    dzg = float(np.mean(np.diff(ds.z.values)))
    if n_points is None:
        n_points = max(int(round(float(np.mean(s - b)) / dzg)), 5)
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 5:
        raise ValueError(f"n_points = {n_points!r}: must be an integer >= 5")
    zhat = (np.arange(n_points) + 0.5) / n_points
    rows, phi0 = [], []
    for i in range(ds.sizes["t"]):
        sc = scale(ds.isel(t=i), b[i], s[i])
        rows.append(np.interp(zhat, sc.z.values, sc.phi.values))
        phi0.append(float(sc.phi0))
    out = xr.DataArray(np.array(rows), dims=("t", "z"),
                       coords={"t": ds.t.values, "z": zhat, "b": ("t", b), "s": ("t", s),
                               "phi0": ("t", np.array(phi0))}, name="phi")
    out.z.attrs.update(long_name="scaled height zhat = (z - b(t)) / (s(t) - b(t)) (eq. 9)")
    out.attrs.update(scaling=scaling, kappa=float(kappa), n_dropped=len(dropped))
    if dropped:
        out.attrs["dropped_times"] = [d[0] for d in dropped]
    width = profiles.attrs.get("width")
    if width:
        out.attrs["correlation_length"] = float(width) / float(np.mean(s - b))
    return out


# --------------------------------------------------------------------------- the plot
def plot_transient(fit, path=None, *, n_times=6):
    """Data (dots) against the fitted eq. (6) (lines) at ``n_times`` times; residual panel.

    Returns the matplotlib Figure; saved to ``path`` when given (PNG or PDF by suffix).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = fit.phi.t.values
    idx = np.unique(np.round(np.linspace(0, t.size - 1, min(n_times, t.size))).astype(int))
    fig, (ax, axr) = plt.subplots(1, 2, figsize=(9, 4.2), gridspec_kw={"width_ratios": [2, 1]})
    colors = plt.cm.viridis(np.linspace(0, 0.9, idx.size))
    z = fit.phi.z.values
    for c, i in zip(colors, idx):
        ax.plot(fit.phi.values[i], z, ".", ms=3, color=c)
        ax.plot(fit.model.values[i], z, "-", color=c, label=f"t = {t[i]:.4g}")
        if t[i] > fit.t_initial:
            axr.plot(fit.phi.values[i] - fit.model.values[i], z, "-", lw=0.8, color=c)
    ax.set_xlabel(r"$\phi$ (small-particle concentration)")
    ax.set_ylabel(r"$\hat z$")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(0, 1)
    ax.set_title(f"eq. (6): $S_r$ = {fit.S_r:.3g}, $D_r$ = {fit.D_r:.3g}, "
                 f"$P_s$ = {fit.peclet:.3g}", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    axr.axvline(0, color="k", lw=0.5)
    axr.set_xlabel("data - model")
    axr.set_ylim(0, 1)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


# --------------------------------------------------------------------------- segcal fit --transient
def transient_command(run_dir, *, window=None, max_profiles=20, scaling="f", phi_initial=None,
                      kappa=0.01, width=0.5, dz=0.1, out_dir=None, echo=print):
    """``segcal fit RUN_DIR --transient``: S_r, D_r, P_s with intervals; plot and JSON.

    Coarse-grains the run (:func:`dem.profiles`), scales every profile by its own base and
    surface (:func:`transient_profiles`; b and s as a running median over three profiles),
    with the snapshots in ``window`` (default: the whole run) averaged in ``max_profiles``
    consecutive blocks when there are more of them, fits :func:`fit_transient` and writes
    ``RUN_DIR/fit_transient.json`` and ``OUT_DIR/fit_transient.png`` (data against the model
    at six times). Returns the :class:`TransientFit`.
    """
    import json
    import os

    import matplotlib.pyplot as plt

    from dem.profiles import profiles as dem_profiles

    if isinstance(max_profiles, bool) or not isinstance(max_profiles, (int, np.integer)) or max_profiles < 2:
        raise ValueError(f"max_profiles = {max_profiles!r}: must be an integer >= 2")
    from dem.profiles import block_average

    ds = dem_profiles(run_dir, width=width, dz=dz)
    t0, t1 = (None, None) if window is None else (float(window[0]), float(window[1]))
    sel = ds.sel(t=slice(t0, t1))
    if sel.sizes["t"] > max_profiles:
        # single snapshots of a small box are noisy: average consecutive blocks of them
        # (phi from the mean volumes), one profile per block at the block's mean time
        blk = block_average(ds, max_profiles, t0, t1)
        sel = blk.rename(block="t").assign_coords(t=("t", blk.t_block.values)).drop_vars("t_block")
        sel.attrs.update(ds.attrs)
    phi = transient_profiles(sel, scaling=scaling, kappa=kappa, bounds_smoothing=3)
    echo(f"{phi.sizes['t']} profiles, t = {float(phi.t[0]):g} .. {float(phi.t[-1]):g}; zhat_{scaling}, "
         f"b = {float(phi.b.min()):.2f} .. {float(phi.b.max()):.2f}, s = {float(phi.s.min()):.2f} .. "
         f"{float(phi.s.max()):.2f} d_s")
    fit = fit_transient(phi, phi_initial=phi_initial)
    echo(fit.summary())
    echo(f"{fit.n_solves} solves of eq. (6) in {fit.solve_seconds:.1f} s; noise sd "
         f"{fit.noise['sigma']:.3g}, correlation {fit.noise['lam_points']:.1f} points, "
         f"between profiles {fit.noise['a_t']:.2f}")
    fdir = out_dir if out_dir is not None else os.path.join(os.fspath(run_dir), "figures")
    os.makedirs(fdir, exist_ok=True)
    png = os.path.join(fdir, "fit_transient.png")
    fig = plot_transient(fit, png)
    plt.close(fig)
    record = {"run_dir": os.fspath(run_dir), "scaling": scaling, "kappa": kappa,
              "size_ratio": ds.attrs.get("size_ratio"), **fit.to_dict()}
    path = os.path.join(os.fspath(run_dir), "fit_transient.json")
    with open(path, "w") as f:
        json.dump(record, f, indent=1, default=float)
    echo(f"wrote {png} and {path}")
    return fit
