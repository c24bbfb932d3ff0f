"""Equation (6) in 1D by the method of lines: the FiPy grid and fluxes, integrated by SciPy.

The same finite volumes as ``continuum.solve``'s FiPy backend (cells of width 1/nz, no flux
through the walls, the ``central`` or ``upwind`` face flux of S_r phi (1 - phi) plus central
diffusion), written as an ODE system d(phi)/dt = -(J_above - J_below) / dz and integrated by
``scipy.integrate.solve_ivp`` (BDF, variable order, with the analytic tridiagonal Jacobian).

Why it exists: backward Euler in FiPy is first order in time and costs ~10 ms of Python per
sweep; BDF reaches the same discrete steady state (to 1e-6, measured) with transient errors
30-300 times smaller in 1/100-1/300 of the time (docs/continuum.md). Fits that call the
solver many times use it. What it does not give: the bound phi in [0, 1] holds only to the
integration tolerance (measured overshoots <= 2e-8 at rtol 1e-4), not to round-off. Mass is
conserved to round-off: every Newton correction uses a Jacobian whose columns sum to zero.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.integrate import solve_ivp


def face_fluxes(phi, S_r, D_r, dz, flux):
    """Upward flux J through the interior faces and its derivatives by the cells above / below.

    Small particles fall: the downward segregation flux is S m (1 - m), m the face mean
    (``central``), or S phi_above (1 - phi_below) (``upwind``: each species taken from the
    cell it leaves, a monotone flux at any cell Peclet number).

    Returns (J, dJ/dphi_above, dJ/dphi_below), each of shape (nz - 1,).
    """
    below, above = phi[:-1], phi[1:]
    if flux == "central":
        mean = 0.5 * (above + below)
        down = S_r * mean * (1.0 - mean)
        d_above = d_below = 0.5 * S_r * (1.0 - 2.0 * mean)
    elif flux == "upwind":
        down = S_r * above * (1.0 - below)
        d_above, d_below = S_r * (1.0 - below), -S_r * above
    else:
        raise ValueError(f"flux = {flux!r}: the method of lines supports 'central' or 'upwind'")
    J = -down - D_r * (above - below) / dz
    return J, -d_above - D_r / dz, -d_below + D_r / dz


def integrate(S_r, D_r, phi0, times, flux, tol):
    """phi at ``times`` (shape (len(times), nz)) and the number of right-hand-side calls."""
    nz = phi0.size
    dz = 1.0 / nz

    def rhs(t, phi):
        J, _, _ = face_fluxes(phi, S_r, D_r, dz, flux)
        out = np.zeros_like(phi)
        out[:-1] -= J / dz
        out[1:] += J / dz
        return out

    def jac(t, phi):
        _, J_above, J_below = face_fluxes(phi, S_r, D_r, dz, flux)
        main = np.zeros(nz)
        main[:-1] -= J_below / dz
        main[1:] += J_above / dz
        return sparse.diags([J_below / dz, main, -J_above / dz], [-1, 0, 1], format="csc")

    if times.size == 1:
        return phi0[None, :].copy(), 0
    sol = solve_ivp(rhs, (times[0], times[-1]), phi0, method="BDF", t_eval=times, jac=jac,
                    rtol=tol, atol=tol)
    if not sol.success:
        raise RuntimeError(f"continuum.solve (scipy backend): solve_ivp failed: {sol.message}")
    return sol.y.T, sol.nfev
