"""The steady chute: equation (6) in (x, zhat) with a prescribed down-slope velocity.

For a flow of uniform depth, steady in time, with down-slope velocity u(zhat) > 0 and no
normal velocity (w = 0, which continuity gives when u does not depend on x), eq. (6) reads

    u(zhat) d(phi)/dx - d/dzhat( S_r phi (1 - phi) ) = d/dzhat( D_r d(phi)/dzhat ),

with the inflow concentration phi(0, zhat) given at x = 0 (the gate of Fig. 1) and no flux
through the base and the free surface. Eq. (6) has no down-slope diffusion, so this problem
is parabolic in x: information travels only downstream, and it is solved exactly by
marching in x, the 1D solver of ``continuum.solve`` with u(zhat) as the coefficient of the
"time" derivative. Each x-step is a backward-Euler step in x with the same bounded fluxes,
Newton sweeps and error control. The small-particle flux through a cross-section,
integral of u phi dzhat, is conserved exactly from section to section.

x is measured in the units that make eq. (6) hold with the given u, S_r and D_r (with
u = 1, x plays the role of t in the 1D problem: the shocks of Gray & Thornton 2005 from a
mixed inflow are the straight lines zhat = S_r phi0 x / u and 1 - S_r (1 - phi0) x / u).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from continuum._validate import check_positive, check_times
from continuum.solve import (
    _Stepper,
    cell_centres,
    check_common,
    initial_profile,
    march,
    resolve_scheme,
    result_attrs,
)


def _velocity_profile(u, nz):
    z = cell_centres(nz)
    values = np.asarray(u(z) if callable(u) else u, dtype=float)
    name = "u(z)" if callable(u) else "u"
    if values.ndim == 0:
        values = np.full(nz, float(values))
    if values.shape != (nz,):
        raise ValueError(f"{name} has shape {values.shape}: must be a number or have shape ({nz},)")
    if not np.all(np.isfinite(values)) or np.any(values <= 0):
        raise ValueError(
            f"{name} = array (min {np.nanmin(values)!r}): the down-slope velocity must be "
            "finite and > 0 at every cell centre (material must flow out of the gate)"
        )
    return values


def solve_chute(S_r, D_r, u, phi_inflow, x, *, nz=200, scheme="auto", dx=None, x_tol=3e-5,
                max_sweeps=30, sweep_tol=1e-11, progress=False):
    """Steady concentration down a chute, phi(x, zhat), for eq. (6) with velocity u(zhat).

    Parameters
    ----------
    S_r, D_r : float
        Segregation rate and diffusive remixing, >= 0.
    u : float, array_like of shape (nz,), or callable
        Down-slope velocity at the cell centres, > 0 (e.g. ``lambda z: 1 - (1 - z)**1.5``
        for a Bagnold profile).
    phi_inflow : float, array_like of shape (nz,), or callable
        Concentration entering at x = 0, in [0, 1].
    x : array_like
        Down-slope output positions, strictly increasing, >= 0; the first is the inflow.
    nz, scheme, max_sweeps, sweep_tol
        As for ``continuum.solve``.
    dx : float, optional
        Fixed x-step; default adaptive with local error ``x_tol`` (L1 in zhat).
    progress : bool
        Show a tqdm bar over x.

    Returns
    -------
    xarray.DataArray
        ``phi`` with dims (``x``, ``z``); attrs hold S_r, D_r, the scheme, and coordinate
        ``u`` (the velocity at the cell centres) rides along ``z``.
    """
    S_r, D_r, nz, max_sweeps, sweep_tol = check_common(S_r, D_r, nz, max_sweeps, sweep_tol)
    x = check_times("x", x)
    velocity = _velocity_profile(u, nz)
    phi_in = initial_profile(phi_inflow, nz, "phi_inflow")
    scheme = resolve_scheme(scheme, S_r, D_r, nz)
    if dx is not None:
        dx = float(check_positive("dx", dx))
    x_tol = float(check_positive("x_tol", x_tol))

    stepper = _Stepper(S_r, D_r, phi_in, scheme, max_sweeps, sweep_tol, capacity=velocity)
    out, stats = march(stepper, phi_in, x, dt=dx, time_tol=x_tol, progress=progress,
                       desc="chute, eq. (6)")
    z = cell_centres(nz)
    result = xr.DataArray(
        out,
        dims=("x", "z"),
        coords={"x": x, "z": z, "u": ("z", velocity)},
        name="phi",
        attrs=result_attrs("Thornton et al. (2012) eq. (6), steady, (x, zhat), w = 0", S_r, D_r,
                           scheme, nz, stats),
    )
    return result


def small_particle_flux(phi):
    """Flux of small particles through each cross-section: integral of u phi dzhat."""
    return (phi * phi.u).mean("z")
