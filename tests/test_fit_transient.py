"""Joint fit of S_r and D_r to transient profiles (eq. 6): recovery, refusals, scaling."""

import functools
import math

import numpy as np
import pytest
import xarray as xr
from scipy.ndimage import gaussian_filter1d

from compare.fit_transient import (NotIdentifiableError, _fd_jacobian, _Model, fit_transient,
                                   plot_transient, transient_profiles)
from continuum import cell_centres, solve, steady_profile

S_TRUE, D_TRUE = 7.35, 1.0
TIMES = np.array([0.0, 0.03, 0.08, 0.16, 0.3, 0.55])
Z = np.linspace(0.01, 0.99, 50)
ELL = 2.0  # noise correlation, in points (Gaussian smoothing, as coarse-graining makes)


def noisy(clean, sd, seed):
    rng = np.random.default_rng(seed)
    e = np.array([gaussian_filter1d(rng.normal(0, 1, clean.shape[1] + 40), ELL, mode="wrap")[20:-20]
                  for _ in range(clean.shape[0])])
    return clean + e / e.std() * sd


@functools.lru_cache(maxsize=None)
def clean_truth(phi0):
    """continuum.solve, much finer than the fit's model (nz = 400, BDF at 1e-10: time error
    ~1e-9, space ~1e-6), on Z. (FiPy at nz = 100, time_tol = 3e-5, the truth of the first
    version, is off by 2.4e-4 on average: backward Euler's time error, a tenth of the noise.)"""
    truth = solve(S_TRUE, D_TRUE, phi0, TIMES, nz=400, time_tol=1e-10, backend="scipy")
    return np.array([np.interp(Z, truth.z.values, row) for row in truth.values])


def synthetic(phi0, sd, seed):
    """Profiles of eq. (6) plus coarse-grained-like noise of standard deviation sd."""
    clean = clean_truth(phi0)
    dz = Z[1] - Z[0]
    return xr.DataArray(noisy(clean, sd, seed), dims=("t", "z"), coords={"t": TIMES, "z": Z},
                        attrs={"correlation_length": ELL * dz})


FIT = {"nz": 48}  # the default backend (scipy BDF, time_tol 1e-6); nz 48 is enough at P_s 7.35
FIT_FIPY = {"nz": 48, "time_tol": 3e-3, "backend": "fipy"}  # the fit extrapolates its time error away


@pytest.fixture(scope="module", params=[(0.5, "scipy"), (0.3, "scipy"), (0.3, "fipy")],
                ids=["phi0=0.5, from the first profile", "phi0=0.3, well-mixed start given",
                     "phi0=0.3, well-mixed start given, FiPy backend"])
def fitted(request):
    phi0, backend = request.param
    data = synthetic(phi0, 0.003, seed=int(phi0 * 10))
    # phi0 = 0.5: the default, started from the (noisy) first profile, whose noise the fit
    # propagates; phi0 = 0.3: started from the known well-mixed state (docs/transient.md)
    return phi0, fit_transient(data, phi_initial=None if phi0 == 0.5 else phi0,
                               **(FIT if backend == "scipy" else FIT_FIPY))


def test_recovers_S_r_and_D_r_within_2_percent_inside_their_intervals(fitted):
    phi0, fit = fitted
    assert fit.S_r == pytest.approx(S_TRUE, rel=0.02)
    assert fit.D_r == pytest.approx(D_TRUE, rel=0.02)
    # the truth within 2.58 standard errors (99%) of the fit's own covariance: the 95%
    # coverage itself is measured over 100 seeds (benchmarks/fit_transient_coverage.py); one
    # seed at 95% is a coin that lands wrong 1 time in 20 (this phi0 = 0.5 seed covers S_r by
    # 0.03% only), so the test asks that the interval is not grossly wrong
    c = np.asarray(fit.covariance_log)
    z = {"S_r": math.log(fit.S_r / S_TRUE) / math.sqrt(c[0, 0]),
         "D_r": math.log(fit.D_r / D_TRUE) / math.sqrt(c[1, 1]),
         "P_s": math.log(fit.peclet * D_TRUE / S_TRUE) / math.sqrt(c[0, 0] + c[1, 1] - 2 * c[0, 1])}
    assert all(abs(v) < 2.58 for v in z.values()), z
    assert fit.ci95_S_r[0] < fit.S_r < fit.ci95_S_r[1] and fit.ci95_D_r[0] < fit.D_r < fit.ci95_D_r[1]
    assert fit.peclet == pytest.approx(fit.S_r / fit.D_r)
    # correlated points: the honest interval is wider than the one for independent points
    assert (fit.ci95_S_r[1] - fit.ci95_S_r[0]) > (fit.ci95_iid_S_r[1] - fit.ci95_iid_S_r[0])
    assert fit.noise["sigma"] == pytest.approx(0.003, rel=0.3)
    assert fit.model.dims == ("t", "z") and fit.model.shape == fit.phi.shape
    assert fit.model_settings["backend"] in ("scipy", "fipy")
    assert fit.residuals.sizes["t"] == TIMES.size - 1
    assert float(np.sqrt((fit.residuals ** 2).mean())) < 0.005


def test_plot(fitted, tmp_path):
    import matplotlib.pyplot as plt

    _, fit = fitted
    fig = plot_transient(fit, tmp_path / "transient.png", n_times=4)
    assert (tmp_path / "transient.png").stat().st_size > 1000
    plt.close(fig)


def cheap(phi0=0.5):
    """Profiles that look transient (eq. 7 at growing P_s), for tests that never fit."""
    clean = np.array([steady_profile(Z, phi0, p) for p in np.linspace(0.0, 7.0, TIMES.size)])
    return xr.DataArray(noisy(clean, 0.003, 1), dims=("t", "z"), coords={"t": TIMES, "z": Z})


def test_single_profile_is_refused():
    data = cheap().isel(t=[2])
    with pytest.raises(NotIdentifiableError, match="one profile cannot identify"):
        fit_transient(data, **FIT)


def test_steady_profiles_are_refused():
    clean = np.tile(steady_profile(Z, 0.5, S_TRUE / D_TRUE), (5, 1))
    data = xr.DataArray(noisy(clean, 0.01, 3), dims=("t", "z"),
                        coords={"t": np.arange(5.0), "z": Z})
    with pytest.raises(NotIdentifiableError, match="do not change in time beyond the noise"):
        fit_transient(data, **FIT)


def test_bad_input_names_the_argument():
    data = cheap()
    with pytest.raises(ValueError, match="phi.z"):
        fit_transient(data.assign_coords(z=Z * 2), **FIT)
    with pytest.raises(ValueError, match="nz = 3"):
        fit_transient(data, nz=3)
    with pytest.raises(ValueError, match="dims"):
        fit_transient(data.rename(z="zhat"))
    with pytest.raises(ValueError, match="phi_initial"):
        fit_transient(data, phi_initial=np.ones(7))
    with pytest.raises(ValueError, match="t_initial"):
        fit_transient(data, t_initial=0.1)
    with pytest.raises(ValueError, match="backend"):
        fit_transient(data, backend="petsc")


def test_jacobian_from_the_time_scaling_matches_differences():
    """d phi / d log S_r at fixed P_s = (t - t0) d phi / dt (eq. 6 is invariant under time scaling)."""
    zc = cell_centres(32)
    x = np.array([math.log(S_TRUE), math.log(D_TRUE)])
    assert zc.size == 32
    # FiPy: differ by the time-discretisation error (first order); BDF at 1e-6: much less
    for backend, tol, rel in (("fipy", 1e-3, 0.06), ("scipy", 1e-6, 0.01)):
        m = _Model(np.full(32, 0.5), 0.0, np.array([0.05, 0.2]), Z, 32, tol, "auto", backend)
        ja, jf = m.jacobian(x, 1e-3), _fd_jacobian(m, x, 1e-3)
        for p in range(2):
            assert np.linalg.norm(ja[:, p] - jf[:, p]) < rel * np.linalg.norm(jf[:, p]), backend


def test_transient_profiles_scale_each_time_by_its_own_bounds():
    """A surface that falls with time (compaction) must not change phi(zhat)."""
    z = np.arange(-2.0, 30.0, 0.1)
    times = np.array([0.0, 10.0, 20.0])
    surf = np.array([25.0, 23.0, 21.0])
    shape = lambda zh: 0.2 + 0.6 * zh  # noqa: E731
    phi, stress = [], []
    for s in surf:
        zh = np.clip(z / s, 0, 1)
        phi.append(shape(zh))
        stress.append(np.clip(s - z, 0, None) * np.where(z >= 0, 1.0, 0.0) + np.where(z < 0, s, 0.0))
    ds = xr.Dataset({"phi": (("t", "z"), np.array(phi)), "stress_zz": (("t", "z"), np.array(stress))},
                    coords={"t": times, "z": z}, attrs={"width": 0.5})
    out = transient_profiles(ds, n_points=40)
    assert out.dims == ("t", "z") and out.sizes["z"] == 40
    np.testing.assert_allclose(out.s.values, surf, atol=0.15)
    for i in range(times.size):
        np.testing.assert_allclose(out.values[i], shape(out.z.values), atol=0.02)
    assert out.attrs["correlation_length"] == pytest.approx(0.5 / np.mean(surf), rel=0.02)
    with pytest.raises(ValueError, match="scaling"):
        transient_profiles(ds, scaling="x")
