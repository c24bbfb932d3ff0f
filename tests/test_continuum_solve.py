"""continuum.solve against closed forms, conservation, bounds, an independent assembly, bad input."""

import numpy as np
import pytest
from scipy.optimize import root

from continuum import cell_centres, diffusion_series, shock_solution, solve, steady_profile
from continuum.solve import _Stepper


def test_output_shape_and_coords():
    phi = solve(2.0, 1.0, 0.4, [0.0, 0.1, 0.2], nz=20)
    assert phi.name == "phi" and phi.dims == ("t", "z")
    np.testing.assert_array_equal(phi.t, [0.0, 0.1, 0.2])
    np.testing.assert_allclose(phi.z, (np.arange(20) + 0.5) / 20)
    np.testing.assert_array_equal(phi.isel(t=0), 0.4)


def test_initial_condition_forms_agree():
    z = cell_centres(30)
    f = lambda z: 0.2 + 0.6 * z  # noqa: E731
    a = solve(3.0, 1.0, f, [0, 0.05], nz=30)
    b = solve(3.0, 1.0, f(z), [0, 0.05], nz=30)
    np.testing.assert_array_equal(a.values, b.values)


def test_reaches_eq7_from_uniform_start():
    """P_s = 7.35, nz = 200: the steady state is eq. (7) within 2e-3 (issue 2)."""
    phi = solve(7.35, 1.0, 0.5, [0.0, 3.0], nz=200)
    err = np.max(np.abs(phi.isel(t=-1).values - steady_profile(phi.z.values, 0.5, 7.35)))
    assert err < 2e-3
    assert err < 1e-4  # what the central scheme actually gives (second order)


@pytest.mark.filterwarnings("ignore:nz = .* under-resolves")
def test_pure_segregation_shocks():
    """D_r = 0: shocks rise at S_r phi0 and fall at S_r (1 - phi0), meet at t = 1/S_r at phi0."""
    S_r, phi0, nz = 2.0, 0.3, 200
    times = [0.0, 0.25, 0.5, 1.0]  # 1/S_r = 0.5
    phi = solve(S_r, 0.0, phi0, times, nz=nz, time_tol=1e-3)
    assert phi.attrs["scheme"] == "upwind"
    z = phi.z.values
    for t in times[1:]:
        exact = shock_solution(z, t, phi0, S_r)
        l1 = np.mean(np.abs(phi.sel(t=t).values - exact))
        assert l1 < 4.0 / nz, (t, l1)
    at = phi.sel(t=0.25).values  # shocks at z = 0.15 and 0.7
    lower = z[np.argmax(at < 0.5 * (1 + phi0))]
    upper = z[np.argmax(at < 0.5 * phi0)]
    assert lower == pytest.approx(S_r * phi0 * 0.25, abs=3.0 / nz)
    assert upper == pytest.approx(1 - S_r * (1 - phi0) * 0.25, abs=3.0 / nz)
    final = phi.sel(t=1.0).values  # long after they met: pure small below phi0, pure large above
    np.testing.assert_allclose(final[z < phi0 - 3.0 / nz], 1.0, atol=1e-6)
    np.testing.assert_allclose(final[z > phi0 + 3.0 / nz], 0.0, atol=1e-6)


def test_pure_diffusion_cosine_series():
    """S_r = 0 from a step at 1/2: the cosine series of diffusion between no-flux walls."""
    nz = 200
    z = cell_centres(nz)
    step = np.where(z < 0.5, 1.0, 0.0)
    times = [0.0, 0.005, 0.02, 0.1]
    phi = solve(0.0, 1.0, step, times, nz=nz, time_tol=1e-5)
    for t in times[1:]:
        exact = diffusion_series(z, t, 1.0)
        assert np.max(np.abs(phi.sel(t=t).values - exact)) < 2e-3, t


EXTREMES = [
    # (S_r, D_r, phi0): P_s from 1e-3 to 1e4, D_r = 0, S_r = 0, phi0 near 0 and 1
    (1e-3, 1.0, 0.5),
    (7.35, 1.0, 0.01),
    (7.35, 1.0, 0.99),
    (1e4, 1.0, 0.5),
    (1e4, 1.0, 0.01),
    (1e4, 1.0, 0.99),
    (1.0, 0.0, 0.5),
    (1.0, 0.0, 0.99),
    (0.0, 1.0, 0.5),
]


@pytest.mark.parametrize("S_r, D_r, phi0", EXTREMES)
@pytest.mark.filterwarnings("ignore:nz = .* under-resolves")
def test_bounded_and_conservative_at_extremes(S_r, D_r, phi0):
    nz = 100
    z = cell_centres(nz)
    start = phi0 + 0.5 * min(phi0, 1 - phi0) * np.cos(np.pi * z)  # not uniform, same mean
    t_end = 3.0 / S_r if S_r > 0 else 1.0
    phi = solve(S_r, D_r, start, np.linspace(0, t_end, 5), nz=nz, time_tol=1e-3)
    values = phi.values
    assert values.min() >= -1e-12 and values.max() <= 1 + 1e-12
    mass = values.mean(axis=1)
    np.testing.assert_allclose(mass, mass[0], rtol=0, atol=1e-13)
    if D_r > 0 and S_r > 0:
        exact = steady_profile(z, mass[0], S_r / D_r)
        assert np.mean(np.abs(values[-1] - exact)) < 0.02  # L1: the front may be under a cell


def _reference_step(phi_old, S_r, D_r, dt, scheme):
    """The same backward-Euler step, assembled by hand and solved with scipy.optimize.root."""
    nz = phi_old.size
    dz = 1.0 / nz

    def residual(phi):
        below, above = phi[:-1], phi[1:]
        if scheme == "central":
            mean = 0.5 * (below + above)
            flux = -S_r * mean * (1 - mean)
        else:
            flux = -S_r * above * (1 - below)
        flux = flux - D_r * (above - below) / dz
        faces = np.concatenate([[0.0], flux, [0.0]])
        return (phi - phi_old) / dt + (faces[1:] - faces[:-1]) / dz

    return root(residual, phi_old, method="hybr", tol=1e-14).x


@pytest.mark.parametrize("scheme", ["central", "upwind"])
def test_each_sweep_uses_current_coefficients(scheme):
    """One big step (far from linear) equals the independently assembled nonlinear scheme.

    A coefficient left at its first value (FiPy issue #1223, or a frozen LU solve) would
    give the Picard-lagged answer instead, off by O(dt * change).
    """
    nz = 40
    z = cell_centres(nz)
    phi_old = 0.5 + 0.4 * np.cos(np.pi * z)
    S_r, D_r, dt = 8.0, 0.5, 0.02
    stepper = _Stepper(S_r, D_r, phi_old.copy(), scheme, max_sweeps=50, sweep_tol=1e-13)
    new, sweeps, ok = stepper.step(dt)
    assert ok and sweeps > 1
    expected = _reference_step(phi_old, S_r, D_r, dt, scheme)
    np.testing.assert_allclose(new, expected, atol=1e-11)
    # the lagged (first-sweep) answer is measurably different: the test can fail
    lagged = _Stepper(S_r, D_r, phi_old.copy(), scheme, max_sweeps=1, sweep_tol=1e-13)
    first, _, _ = lagged.step(dt)
    assert np.max(np.abs(first - expected)) > 1e-6


def test_small_changes_do_not_freeze():
    """From eq. (7) at P_s = 7.35, a solve at P_s = 7.40 must move all the way to the new profile."""
    z = cell_centres(200)
    start = steady_profile(z, 0.5, 7.35)
    phi = solve(7.40, 1.0, start, [0.0, 0.01, 5.0], nz=200, time_tol=1e-4)
    target = steady_profile(z, 0.5, 7.40)
    gap = np.max(np.abs(target - start))
    assert gap > 1e-3
    assert np.max(np.abs(phi.isel(t=-1).values - target)) < 0.02 * gap
    assert np.max(np.abs(phi.isel(t=1).values - start)) > 0  # it moved in the first 0.01


@pytest.mark.parametrize("scheme", ["exponential", "powerlaw"])
def test_exponentially_fitted_schemes_reach_eq7(scheme):
    phi = solve(7.35, 1.0, 0.5, [0.0, 3.0], nz=100, scheme=scheme, time_tol=1e-3)
    err = np.max(np.abs(phi.isel(t=-1).values - steady_profile(phi.z.values, 0.5, 7.35)))
    assert err < 2e-3


def test_fixed_dt_first_order_in_time():
    """Backward Euler: the differences between dt, dt/2 and dt/4 halve (first order)."""
    ends = [solve(7.35, 1.0, 0.5, [0.0, 0.05], nz=50, dt=dt).isel(t=-1).values
            for dt in (0.005, 0.0025, 0.00125)]
    coarse = np.max(np.abs(ends[0] - ends[1]))
    fine = np.max(np.abs(ends[1] - ends[2]))
    assert coarse / fine == pytest.approx(2.0, rel=0.15)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"S_r": -1.0}, "S_r"),
        ({"S_r": np.nan}, "S_r"),
        ({"D_r": -0.1}, "D_r"),
        ({"D_r": np.nan}, "D_r"),
        ({"phi_initial": 1.2}, "phi_initial"),
        ({"phi_initial": np.full(7, 0.5)}, "phi_initial"),
        ({"phi_initial": lambda z: np.full(3, 0.5)}, r"phi_initial\(z\)"),
        ({"times": [0.0, 0.2, 0.1]}, "times"),
        ({"times": [0.0, np.nan]}, "times"),
        ({"nz": 2}, "nz"),
        ({"nz": 10.5}, "nz"),
        ({"scheme": "quick"}, "scheme"),
        ({"dt": 0.0}, "dt"),
    ],
)
def test_bad_input(kwargs, name):
    args = {"S_r": 1.0, "D_r": 1.0, "phi_initial": 0.5, "times": [0.0, 0.1], "nz": 10} | kwargs
    with pytest.raises(ValueError, match=name) as info:
        solve(**args)
    assert "must" in str(info.value)  # says the allowed range


def test_scipy_backend_same_discretisation():
    """The method of lines reaches the same discrete steady state, and agrees in the transient."""
    times = [0.0, 0.05, 2.0]
    fipy = solve(7.35, 1.0, 0.3, times, nz=50)
    mol = solve(7.35, 1.0, 0.3, times, nz=50, backend="scipy", time_tol=1e-9)
    assert mol.attrs["backend"] == "scipy" and mol.attrs["rhs_calls"] > 0
    assert np.max(np.abs(fipy.isel(t=-1) - mol.isel(t=-1))) < 1e-6
    assert np.max(np.abs(fipy.isel(t=1) - mol.isel(t=1))) < 2e-3  # FiPy's time error, ~sqrt(tol)
    np.testing.assert_allclose(mol.mean("z"), 0.3, atol=1e-14)
    exact = steady_profile(mol.z.values, 0.3, 7.35)
    assert np.max(np.abs(mol.isel(t=-1).values - exact)) < 5e-4


@pytest.mark.parametrize("S_r, D_r, phi0", [(1e4, 1.0, 0.5), (1.0, 0.0, 0.3), (7.35, 1.0, 0.99)])
@pytest.mark.filterwarnings("ignore:nz = .* under-resolves")
def test_scipy_backend_bounded_to_tolerance_and_conservative(S_r, D_r, phi0):
    phi = solve(S_r, D_r, phi0, np.linspace(0, 3.0 / S_r, 4), nz=100, backend="scipy", time_tol=1e-6)
    assert phi.values.min() >= -1e-6 and phi.values.max() <= 1 + 1e-6
    np.testing.assert_allclose(phi.mean("z"), phi0, atol=1e-13)


def test_under_resolved_grid_warns():
    with pytest.warns(UserWarning, match="nz >= 2350"):
        solve(1000.0, 1.0, 0.5, [0.0, 1e-4], nz=100, backend="scipy")


def test_bad_backend_and_scheme_combination():
    with pytest.raises(ValueError, match="backend"):
        solve(1.0, 1.0, 0.5, [0, 1], nz=10, backend="petsc")
    with pytest.raises(ValueError, match="scheme"):
        solve(1.0, 1.0, 0.5, [0, 1], nz=10, backend="scipy", scheme="exponential")
