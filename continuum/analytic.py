"""Closed-form solutions of the segregation-remixing equation (6).

- ``steady_profile``: the steady state with no flux through zhat = 0 and 1 (eq. 7, Gray &
  Chugunov 2006), written as a logistic so that it cannot overflow for any P_s.
- ``steady_profile_mean``: its exact integral over [0, 1] (equals phi0: eq. 10).
- ``steady_centres_of_mass``: the small and large particles' centres of mass in that profile.
- ``shock_solution``: D_r = 0 from a uniform start, the kinematic shocks of Gray & Thornton
  (2005); with x / u in place of t it is also the steady chute with uniform velocity.
- ``diffusion_series``: S_r = 0 from a step, the cosine series of diffusion between no-flux walls.

All lengths are zhat in [0, 1]; times in the units of 1 / S_r and 1 / D_r.
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

from continuum._validate import check_fraction, check_nonnegative

# Below this P_s, log(1 - exp(-x)) loses digits; a two-term series is exact to round-off there.
_SMALL_PECLET = 1e-8


def _log_ratio(phi0: np.ndarray, peclet: np.ndarray) -> np.ndarray:
    """log[(1 - e^{-phi0 P}) / (1 - e^{-(1 - phi0) P})], finite for every P >= 0."""
    small = peclet < _SMALL_PECLET
    p = np.where(small, 1.0, peclet)  # keep the other branch finite
    exact = np.log(-np.expm1(-phi0 * p)) - np.log(-np.expm1(-(1.0 - phi0) * p))
    # log(1 - e^{-x}) = log x - x/2 + O(x^2)
    series = np.log(phi0 / (1.0 - phi0)) - (2.0 * phi0 - 1.0) * peclet / 2.0
    return np.where(small, series, exact)


def steady_profile(z, phi0, peclet):
    """Steady small-particle concentration, eq. (7) of the paper.

    The printed form, ``A e^{(phi0 - z) P} / (B + A e^{(phi0 - z) P})`` with
    ``A = 1 - e^{-phi0 P}`` and ``B = 1 - e^{-(1 - phi0) P}``, is the logistic function
    ``expit((phi0 - z) P + log(A / B))``, evaluated here without overflow.

    Parameters
    ----------
    z : array_like
        Scaled height zhat in [0, 1] (eq. 9).
    phi0 : float or array_like
        Depth-averaged small-particle concentration, in (0, 1) (eq. 10).
    peclet : float or array_like
        Segregation Peclet number P_s = S_r / D_r, >= 0 (P_s = 0 gives phi = phi0).

    Returns
    -------
    numpy.ndarray
        phi(z), broadcast over the inputs; its mean over [0, 1] is phi0.
    """
    z = np.asarray(z, dtype=float)
    phi0 = check_fraction("phi0", phi0, open_interval=True)
    peclet = check_nonnegative("peclet", peclet)
    return expit((phi0 - z) * peclet + _log_ratio(phi0, peclet))


def steady_profile_mean(phi0, peclet, z_low=0.0, z_high=1.0):
    """Mean of eq. (7) over [z_low, z_high]; over [0, 1] it equals phi0 (eq. 10).

    With ``c = log(A / B)``, the integral of ``expit(c + (phi0 - z) P)`` dz is
    ``-softplus(c + (phi0 - z) P) / P``: exact, and used where the profile varies over the
    interval (P (z_high - z_low) >= 1). Below that the difference of softplus values
    cancels, and a 16-point Gauss-Legendre rule (exact to round-off for an integrand this
    smooth) is used instead.
    """
    phi0 = check_fraction("phi0", phi0, open_interval=True)
    peclet = check_nonnegative("peclet", peclet)
    phi0, peclet = np.broadcast_arrays(phi0, peclet)
    c = _log_ratio(phi0, peclet)
    width = z_high - z_low
    steep = peclet * width >= 1.0
    p = np.where(steep, peclet, 1.0)

    def softplus(x):
        return np.logaddexp(0.0, x)

    exact = (softplus(c + (phi0 - z_low) * p) - softplus(c + (phi0 - z_high) * p)) / (p * width)
    nodes, weights = np.polynomial.legendre.leggauss(16)
    z = z_low + 0.5 * width * (nodes + 1.0)
    gauss = 0.5 * np.tensordot(expit(c[..., None] + (phi0[..., None] - z) * peclet[..., None]), weights, axes=1)
    return np.where(steep, exact, gauss)


def steady_centres_of_mass(phi0, peclet, n=20001):
    """Centres of mass (zhat) of the small and the large particles in the steady state, eq. (7).

    ``int z phi dz / phi0`` and ``int z (1 - phi) dz / (1 - phi0)`` over [0, 1] (eq. 10 gives
    the denominators), by the trapezoid rule on ``n`` points: the profile is a logistic of
    width 1 / P_s, resolved to 1e-6 for P_s up to ~1000 with the default. P_s = 0 gives 1/2
    for both; as P_s grows they tend to phi0 / 2 and (1 + phi0) / 2 (gap 1/2).

    Returns (z_small, z_large) as floats.
    """
    phi0 = float(check_fraction("phi0", phi0, open_interval=True))
    peclet = float(check_nonnegative("peclet", peclet))
    z = np.linspace(0.0, 1.0, int(n))
    phi = steady_profile(z, phi0, peclet)
    return (float(np.trapezoid(z * phi, z)) / phi0,
            float(np.trapezoid(z * (1.0 - phi), z)) / (1.0 - phi0))


def shock_solution(z, t, phi0, S_r):
    """Pure segregation (D_r = 0) from a uniform phi0 between no-flux walls.

    Two shocks start at the walls: the lower one (pure small below) rises at S_r phi0, the
    upper one (pure large above) falls at S_r (1 - phi0) (eq. 6 with D_r = 0, the shock speed
    of the flux S_r phi (1 - phi)). They meet at t = 1 / S_r at zhat = phi0; afterwards
    phi = 1 below phi0 and 0 above, for good.

    Parameters
    ----------
    z : array_like
        zhat in [0, 1].
    t : float
        Time, >= 0.
    phi0 : float
        Uniform initial concentration in (0, 1).
    S_r : float
        Segregation rate, > 0.
    """
    z = np.asarray(z, dtype=float)
    phi0 = float(check_fraction("phi0", phi0, open_interval=True))
    t_meet = 1.0 / S_r
    t = min(float(t), t_meet)
    lower = S_r * phi0 * t
    upper = 1.0 - S_r * (1.0 - phi0) * t
    return np.where(z < lower, 1.0, np.where(z > upper, 0.0, phi0))


def diffusion_series(z, t, D_r, z_step=0.5, n_terms=2000):
    """Pure diffusion (S_r = 0) from phi = 1 below z_step and 0 above, no-flux walls.

    phi(z, t) = z_step + sum_n (2 / (n pi)) sin(n pi z_step) cos(n pi z) exp(-D_r (n pi)^2 t),
    the Fourier cosine series of the step (eigenfunctions of d2/dz2 with zero slope at 0, 1).
    """
    z = np.asarray(z, dtype=float)
    n = np.arange(1, n_terms + 1)[:, None]
    k = n * np.pi
    coeff = 2.0 / k * np.sin(k * z_step) * np.exp(-D_r * k**2 * t)
    return z_step + np.sum(coeff * np.cos(k * z[None, :]), axis=0)
