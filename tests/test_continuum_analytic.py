"""Closed forms of eq. (6): the steady profile (7), its mean, shocks and diffusion."""

import numpy as np
import pytest
from scipy.integrate import quad

from continuum import diffusion_series, shock_solution, steady_profile, steady_profile_mean


def printed_eq7(z, phi0, peclet):
    """Eq. (7) exactly as printed in the paper (overflows for large P_s)."""
    a = 1 - np.exp(-phi0 * peclet)
    b = 1 - np.exp(-(1 - phi0) * peclet)
    e = np.exp((phi0 - z) * peclet)
    return a * e / (b + a * e)


@pytest.mark.parametrize("phi0", [0.01, 0.3, 0.5, 0.9, 0.99])
@pytest.mark.parametrize("peclet", [1e-3, 0.5, 2.8, 7.35, 50.0, 300.0])
def test_matches_printed_form_where_finite(phi0, peclet):
    z = np.linspace(0, 1, 101)
    np.testing.assert_allclose(steady_profile(z, phi0, peclet), printed_eq7(z, phi0, peclet),
                               rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("phi0", [1e-6, 0.01, 0.5, 0.99, 1 - 1e-6])
@pytest.mark.parametrize("peclet", [0.0, 1e-12, 1e-6, 1.0, 7.35, 1e3, 1e5, 1e6])
def test_mean_is_phi0_and_values_finite(phi0, peclet):
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        z = np.linspace(0, 1, 2001)
        phi = steady_profile(z, phi0, peclet)
        mean = steady_profile_mean(phi0, peclet)
    assert np.all(np.isfinite(phi)) and phi.min() >= 0 and phi.max() <= 1
    assert np.all(np.diff(phi) <= 0)  # small particles below: phi decreases upwards
    assert mean == pytest.approx(phi0, rel=1e-10, abs=1e-13)


@pytest.mark.parametrize("phi0, peclet", [(0.5, 7.35), (0.3, 40.0), (0.8, 1.0)])
def test_mean_by_quadrature(phi0, peclet):
    value, _ = quad(lambda z: float(steady_profile(z, phi0, peclet)), 0, 1, points=[phi0], epsabs=1e-13)
    assert value == pytest.approx(phi0, abs=1e-11)


def test_limits():
    z = np.linspace(0, 1, 11)
    np.testing.assert_allclose(steady_profile(z, 0.4, 0.0), 0.4)
    # P_s -> infinity: a step at z = phi0 (pure small below, pure large above)
    phi = steady_profile(np.array([0.39, 0.41]), 0.4, 1e6)
    np.testing.assert_allclose(phi, [1.0, 0.0], atol=1e-12)
    # the profile solves the steady flux balance S phi (1 - phi) + D phi' = 0
    z = np.linspace(0.01, 0.99, 99)
    h = 1e-6
    phi = steady_profile(z, 0.5, 7.35)
    dphi = (steady_profile(z + h, 0.5, 7.35) - steady_profile(z - h, 0.5, 7.35)) / (2 * h)
    np.testing.assert_allclose(7.35 * phi * (1 - phi) + dphi, 0.0, atol=1e-7)


@pytest.mark.parametrize("bad", [{"phi0": 0.0}, {"phi0": 1.0}, {"phi0": np.nan}, {"peclet": -1.0},
                                 {"peclet": np.inf}])
def test_bad_input_named(bad):
    args = {"phi0": 0.5, "peclet": 1.0} | bad
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        steady_profile(np.linspace(0, 1, 5), **args)


def test_shock_solution_meets_at_one_over_S():
    z = np.linspace(0.0005, 0.9995, 1000)
    early = shock_solution(z, 0.5, 0.3, 1.0)  # shocks at 0.15 and 0.65
    assert np.all(early[z < 0.15] == 1) and np.all(early[(z > 0.15) & (z < 0.65)] == 0.3)
    assert np.all(early[z > 0.65] == 0)
    late = shock_solution(z, 5.0, 0.3, 1.0)
    np.testing.assert_array_equal(late, np.where(z < 0.3, 1.0, 0.0))


def test_diffusion_series_conserves_and_relaxes():
    z = np.linspace(0, 1, 401)
    assert np.trapezoid(diffusion_series(z, 0.01, 1.0), z) == pytest.approx(0.5, abs=1e-6)
    np.testing.assert_allclose(diffusion_series(z, 5.0, 1.0), 0.5, atol=1e-12)
