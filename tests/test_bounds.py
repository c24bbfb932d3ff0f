"""Base, surface and scaling (eqs. 9-12) on synthetic profiles with known answers."""

import numpy as np
import pytest
import xarray as xr

from compare.bounds import flow_bounds, scale
from continuum import steady_profile


def linear_profile(b=1.3, s=16.7, rho_top=13.2, z=None):
    z = np.arange(-3.0, 22.0, 0.1) if z is None else z
    sigma = np.clip((s - z) / (s - b), 0.0, 1.0) * 40.0  # lithostatic: linear from b to s
    rho = np.where(z < rho_top, 1.1, 1.1 * np.exp(-(z - rho_top) ** 2))
    rho = np.where(z > b, rho, 1.1 * np.exp(-(z - b) ** 2))
    return xr.Dataset({"stress_zz": ("z", sigma), "density": ("z", rho)}, coords={"z": z})


def test_linear_stress_gives_known_base_and_surface():
    out = flow_bounds(linear_profile(), density_smoothing=0.0)
    assert float(out.b) == pytest.approx(1.3, abs=1e-9)
    assert float(out.s_f) == pytest.approx(16.7, abs=1e-9)
    assert float(out.z1) == pytest.approx(1.3 + 0.01 * 15.4, abs=1e-9)
    # eq. (12): density down to 98% of its maximum
    assert float(out.s_d) == pytest.approx(13.2 + np.sqrt(-np.log(0.98)), abs=0.01)  # grid 0.1


def test_dense_surface_ignores_base_peak_and_layering():
    ds = linear_profile()
    z = ds.z.values
    layered = ds.density.values * (1 + 0.04 * np.sin(2 * np.pi * z / 2.0))  # layers 2 d_s apart
    layered += np.where((z > 1.3) & (z < 2.5), 0.3, 0.0)  # small particles packed into the base
    ds["density"] = ("z", layered)
    out = flow_bounds(ds)
    assert 12.0 < float(out.s_d) < 13.6
    literal = flow_bounds(ds, base_exclusion=0.0, density_smoothing=0.0)
    assert float(literal.s_d) < 3.0  # what eq. (12) read literally does here


def test_kappa_is_a_parameter_and_time_series_work():
    ds = xr.concat([linear_profile(b=1.0, s=10.0), linear_profile(b=2.0, s=12.0)], dim="t")
    ds = ds.assign_coords(t=[0.0, 1.0])
    out = flow_bounds(ds, kappa=0.05)
    assert np.allclose(out.b, [1.0, 2.0]) and np.allclose(out.s_f, [10.0, 12.0])
    assert out.attrs["kappa"] == 0.05


def test_scale_maps_to_unit_interval_and_phi0_is_the_mean():
    z = np.arange(-2.0, 20.0, 0.05)
    b, s = 0.7, 15.2
    zh = np.clip((z - b) / (s - b), 0, 1)
    phi = xr.DataArray(steady_profile(zh, 0.5, 7.35), coords={"z": z}, dims="z")
    ds = xr.Dataset({"phi": phi}, attrs={"width": 0.5})
    out = scale(ds, b, s)
    assert out.z.values.min() >= 0 and out.z.values.max() <= 1
    assert float(out.phi0) == pytest.approx(0.5, abs=1e-4)
    assert np.allclose(out.phi, steady_profile(out.z.values, 0.5, 7.35))
    assert out.attrs["correlation_length"] == pytest.approx(0.5 / (s - b))


@pytest.mark.parametrize("kappa", [0.0, -0.1, 0.3])
def test_bad_kappa(kappa):
    with pytest.raises(ValueError, match="kappa"):
        flow_bounds(linear_profile(), kappa=kappa)


def test_grid_not_reaching_the_surface_is_an_error():
    with pytest.raises(ValueError, match="grid"):
        flow_bounds(linear_profile(z=np.arange(-3.0, 12.0, 0.1)))


def test_scale_bad_bounds():
    ds = linear_profile()
    ds["phi"] = ds.density * 0 + 0.5
    with pytest.raises(ValueError, match="s > b"):
        scale(ds, 5.0, 2.0)
    with pytest.raises(ValueError, match="inside the z grid"):
        scale(ds, -10.0, 5.0)
