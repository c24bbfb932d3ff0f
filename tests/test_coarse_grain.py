"""Coarse-graining (eqs. 3-5): conservation, known solid fractions, lithostatic stress, bad input."""

import numpy as np
import pytest
from scipy.integrate import trapezoid
from scipy.special import ndtr

from dem import _cg_kernels
from dem.coarse_grain import coarse_grain, contact_stress, gaussian_1d


def fcc_bed(nx=6, ny=6, layers=8, g=(0.0, 0.0, -1.0)):
    """ABC-stacked close-packed layers of unit spheres; layer 0 fixed; forces in equilibrium.

    Each sphere in layer k >= 1 rests on 3 spheres of layer k - 1 (a symmetric tripod, so the
    horizontal parts cancel on both sides) and carries the weight of its column above.
    """
    h = np.sqrt(2.0 / 3.0)
    Lx, Ly = float(nx), ny * np.sqrt(3.0) / 2.0
    shift = np.array([0.5, np.sqrt(3.0) / 6.0])
    pts = []
    for k in range(layers):
        for j in range(ny):
            for i in range(nx):
                xy = np.array([i + 0.5 * (j % 2), j * np.sqrt(3.0) / 2.0]) + k * shift
                pts.append([xy[0] % Lx, xy[1] % Ly, k * h])
    pos = np.array(pts)
    layer = np.rint(pos[:, 2] / h).astype(int)
    fixed = layer == 0
    mass = 1.0  # unit sphere with density 6 / pi
    ci, cf, cb = [], [], []
    per = nx * ny
    for a in range(pos.shape[0]):
        if layer[a] == 0:
            continue
        below = np.flatnonzero(layer == layer[a] - 1)
        d = pos[a] - pos[below]
        d[:, 0] -= Lx * np.rint(d[:, 0] / Lx)
        d[:, 1] -= Ly * np.rint(d[:, 1] / Ly)
        r = np.linalg.norm(d, axis=1)
        nb = np.flatnonzero(np.abs(r - 1.0) < 1e-9)
        assert nb.size == 3
        load = mass * -g[2] * (layers - layer[a])  # its own weight and the column above
        for b in nb:
            n = d[b] / r[b]
            ci.append(a)
            cf.append(load / 3.0 * n / n[2])
            cb.append(d[b])
    contacts = {"i": np.array(ci), "force": np.array(cf), "branch": np.array(cb)}
    return pos, np.ones(len(pos)), fixed, contacts, Lx * Ly, h, per


def test_one_particle_integrates_to_its_volume():
    z = np.linspace(-5, 5, 2001)
    ds = coarse_grain([[0.3, 0.1, 0.2]], [1.7], [False], area=2.5, z=z, width=0.5)
    total = trapezoid(ds.volume.values, z) * 2.5
    assert total == pytest.approx(np.pi / 6 * 1.7**3, rel=1e-10)
    assert np.all(ds.volume_small.values == 0)


def test_total_volume_and_mass_are_conserved():
    rng = np.random.default_rng(1)
    n = 500
    pos = rng.uniform([0, 0, 0], [10, 5, 12], (n, 3))
    d = rng.choice([1.0, 2.0], n)
    fixed = pos[:, 2] < 1
    z = np.linspace(-6, 18, 1201)
    ds = coarse_grain(pos, d, d == 1.0, area=50.0, z=z, fixed=fixed)
    vol = np.pi / 6 * d**3
    assert trapezoid(ds.volume + ds.volume_fixed, z) * 50 == pytest.approx(vol.sum(), rel=1e-9)
    assert trapezoid(ds.volume_small, z) * 50 == pytest.approx(vol[(d == 1) & ~fixed].sum(), rel=1e-9)
    assert trapezoid(ds.density, z) * 50 == pytest.approx(6 / np.pi * vol[~fixed].sum(), rel=1e-9)


def test_uniform_random_set_gives_flat_fractions():
    rng = np.random.default_rng(2)
    n, L, W, H = 400000, 40.0, 20.0, 30.0
    pos = rng.uniform([0, 0, 0], [L, W, H], (n, 3))
    small = rng.random(n) < 0.7
    d = np.where(small, 0.5, 1.0)  # overlaps are irrelevant to the sums
    z = np.linspace(5, 25, 41)
    ds = coarse_grain(pos, d, small, area=L * W, z=z)
    vs = np.pi / 6 * 0.5**3 * small.sum() / (L * W * H)
    vl = np.pi / 6 * 1.0**3 * (~small).sum() / (L * W * H)
    assert np.allclose(ds.volume_small, vs, rtol=0.05)
    assert np.allclose(ds.volume_large, vl, rtol=0.05)
    assert np.allclose(ds.phi, vs / (vs + vl), rtol=0.05)


def test_fcc_lattice_gives_its_solid_fraction():
    pos, d, fixed, _, area, h, _ = fcc_bed(layers=12)
    z = np.linspace(3, 12 * h - 4, 30)
    ds = coarse_grain(pos, d, np.ones(len(d), bool), area=area, z=z, width=0.5)
    assert np.allclose(ds.volume, np.pi / (3 * np.sqrt(2)), rtol=2e-3)  # 0.7405
    assert np.allclose(ds.phi, 1.0)


def test_bed_at_rest_is_lithostatic():
    layers = 10
    pos, d, fixed, contacts, area, h, per = fcc_bed(layers=layers)
    z = np.linspace(-2, layers * h + 2, 300)
    ds = coarse_grain(pos, d, np.ones(len(d), bool), area=area, z=z, fixed=fixed,
                      contacts=contacts, velocities=np.zeros_like(pos))
    # weight per area of the flowing material above z, from the coarse-grained density
    rho = ds.density.values
    above = np.array([trapezoid(rho[k:], z[k:]) for k in range(z.size)])
    inside = (z > 1.5) & (z < layers * h - 2.0)
    assert np.allclose(ds.stress_zz.values[inside], above[inside], rtol=0.02)
    # and the exact identity: contact stress = coarse-grained weight above, away from the base
    ref = coarse_grain(pos, d, np.ones(len(d), bool), area=area, z=z, fixed=fixed, gravity=(0, 0, -1))
    assert ref.attrs["stress_source"] == "weight"
    assert np.allclose(ds.stress_zz.values[z > 3], ref.stress_zz.values[z > 3], rtol=1e-6, atol=1e-9)
    # at the base the stress is the whole weight
    n_flow = per * (layers - 1)
    assert ds.stress_zz.sel(z=0.0, method="nearest") == pytest.approx(n_flow / area / 2, rel=0.05)
    assert ds.stress_zz_kinetic.max() == 0.0


def test_contact_stress_matches_brute_force_line_integral():
    rng = np.random.default_rng(3)
    m, w = 200, 0.5
    zi = rng.uniform(0, 10, m)
    branch = rng.normal(0, 0.6, (m, 3))
    force = rng.normal(0, 1, (m, 3))
    z = np.linspace(-2, 12, 57)
    fast = contact_stress(z, zi, force, branch[:, 2], w)
    s = (np.arange(1000) + 0.5) / 1000  # midpoint rule along each branch
    along = zi[None, :] - branch[None, :, 2] + s[:, None] * branch[None, :, 2]  # (ns, m)
    kern = np.array([gaussian_1d(zk - along, w).mean(axis=0) for zk in z])  # (nz, m)
    brute = (kern * branch[:, 2]) @ force
    assert np.allclose(fast, brute, atol=1e-6 * np.abs(brute).max())


def test_kernels_match_dense_sums():
    """The banded Numba sums against every (height, source) term summed in numpy, on an uneven
    grid with sources inside it, beyond its ends and far outside (beyond 8 widths)."""
    rng = np.random.default_rng(4)
    z = np.cumsum(rng.uniform(0.05, 0.15, 120)) - 1.0
    src = np.concatenate([rng.uniform(z[0], z[-1], 60), [z[0] - 0.7, z[-1] + 0.9, z[0] - 30.0, z[-1] + 30.0]])
    weights = rng.normal(size=(src.size, 3))
    w = 0.45
    dense_g = gaussian_1d(z[:, None] - src[None, :], w) @ weights
    dense_c = ndtr((z[:, None] - src[None, :]) / w) @ weights
    np.testing.assert_allclose(_cg_kernels.gaussian_sums(z, src, weights, w), dense_g, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_cg_kernels.cdf_sums(z, src, weights, w), dense_c, rtol=0, atol=1e-12)


def test_isothermal_gas_kinetic_stress_is_lithostatic():
    rng = np.random.default_rng(4)
    n, T = 200000, 1.0
    zp = 2.0 + rng.exponential(T, n)  # barometric density for g = 1, m = 1
    pos = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 10, n), zp])
    vel = rng.normal(0, np.sqrt(T), (n, 3))
    vel[:, 0] += 2.0  # a mean down-slope flow must not count as temperature
    z = np.linspace(4.0, 6.0, 5)
    ds = coarse_grain(pos, np.ones(n), np.ones(n, bool), area=100.0, z=z, velocities=vel)
    wt = coarse_grain(pos, np.ones(n), np.ones(n, bool), area=100.0, z=z, gravity=(0, 0, -1))
    assert np.allclose(ds.stress_zz, wt.stress_zz, rtol=0.02)
    assert np.allclose(ds.temperature, T, rtol=0.02)
    assert np.allclose(ds.velocity_x, 2.0, atol=0.03)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"diameters": [1.0, 1.0]}, "diameters"),
        ({"diameters": [1.0, -1.0, 1.0]}, "diameters"),
        ({"small": [True, False]}, "small"),
        ({"width": 0.0}, "width"),
        ({"width": -0.5}, "width"),
        ({"area": 0.0}, "area"),
        ({"z": np.linspace(50, 60, 11)}, "outside the particles"),
        ({"z": [3.0, 2.0, 1.0]}, "increasing"),
        ({"velocities": np.zeros((2, 3))}, "velocities"),
        ({"positions": [[0, 0, np.nan]] * 3}, "positions"),
        ({"contacts": {"i": [5], "force": [[0, 0, 1]], "branch": [[0, 0, 1]]}}, "contacts"),
    ],
)
def test_bad_input_names_the_argument(kwargs, match):
    args = dict(positions=[[0, 0, 1], [1, 0, 2], [2, 0, 3]], diameters=[1.0, 1.0, 2.0],
                small=[True, True, False], area=4.0, z=np.linspace(0, 4, 9))
    args.update(kwargs)
    pos = args.pop("positions")
    with pytest.raises(ValueError, match=match):
        coarse_grain(pos, args.pop("diameters"), args.pop("small"), **args)
