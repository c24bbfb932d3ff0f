"""The steady 2D chute (x, zhat): shocks of Gray & Thornton (2005), eq. (7) far downstream, flux."""

import numpy as np
import pytest
from scipy.optimize import brentq

from continuum import cell_centres, shock_solution, small_particle_flux, solve_chute, steady_profile


def test_straight_shocks_from_a_mixed_inflow():
    """D_r -> 0, uniform u: shocks are the lines zhat = S phi0 x / u and 1 - S (1 - phi0) x / u."""
    S_r, u, phi0, nz = 1.0, 2.0, 0.4, 200
    x = [0.0, 0.5, 1.0, 4.0]  # the shocks meet at x = u / S_r = 2
    phi = solve_chute(S_r, 0.0, u, phi0, x, nz=nz, x_tol=1e-3)
    z = phi.z.values
    for xx in x[1:]:
        exact = shock_solution(z, xx / u, phi0, S_r)
        assert np.mean(np.abs(phi.sel(x=xx).values - exact)) < 4.0 / nz, xx
    at = phi.sel(x=1.0).values
    assert z[np.argmax(at < 0.5 * (1 + phi0))] == pytest.approx(S_r * phi0 * 1.0 / u, abs=3.0 / nz)
    assert z[np.argmax(at < 0.5 * phi0)] == pytest.approx(1 - S_r * (1 - phi0) / u, abs=3.0 / nz)


def test_far_downstream_is_eq7_with_the_flux_weighted_phi0():
    """With sheared u the steady profile is eq. (7) whose u-weighted mean carries the inflow flux."""
    S_r, D_r, nz = 7.35, 1.0, 200
    u = lambda z: 0.5 + z  # noqa: E731
    phi = solve_chute(S_r, D_r, u, 0.5, [0.0, 0.3, 6.0], nz=nz)
    z = cell_centres(nz)
    flux = float(small_particle_flux(phi).isel(x=0))
    phi0 = brentq(lambda p: np.mean(u(z) * steady_profile(z, p, S_r / D_r)) - flux, 1e-6, 1 - 1e-6)
    assert phi0 != pytest.approx(0.5, abs=1e-3)  # shear moves the mean: the test can tell
    assert np.max(np.abs(phi.isel(x=-1).values - steady_profile(z, phi0, S_r / D_r))) < 2e-3


def test_small_particle_flux_conserved_through_every_section():
    z = cell_centres(100)
    inflow = np.where(z < 0.5, 0.9, 0.2)
    phi = solve_chute(20.0, 1.0, lambda z: 1 - (1 - z) ** 1.5 + 0.05, inflow, np.linspace(0, 2, 6), nz=100)
    flux = small_particle_flux(phi).values
    np.testing.assert_allclose(flux, flux[0], rtol=0, atol=1e-13)
    assert phi.values.min() >= -1e-12 and phi.values.max() <= 1 + 1e-12


@pytest.mark.parametrize("kwargs, name", [({"u": 0.0}, "u"), ({"u": lambda z: z - 0.5}, r"u\(z\)"),
                                          ({"phi_inflow": -0.1}, "phi_inflow"), ({"x": [1.0, 0.5]}, "x")])
def test_bad_input(kwargs, name):
    args = {"S_r": 1.0, "D_r": 1.0, "u": 1.0, "phi_inflow": 0.5, "x": [0.0, 1.0], "nz": 10} | kwargs
    with pytest.raises(ValueError, match=name):
        solve_chute(**args)
