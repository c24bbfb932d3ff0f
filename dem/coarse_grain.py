"""Gaussian coarse-graining of one particle set into depth profiles (eqs. 3-5 of the paper).

The paper's coarse-graining function (eq. 5) is a 3D Gaussian of standard deviation
``w = d_s / 2``. Averaged over a periodic box of area ``A`` in x and y, it becomes the 1D
Gaussian ``W(z) = exp(-z^2 / 2w^2) / (sqrt(2 pi) w A)``, so that for a field sampled on the
height ``z``:

- solid volume fractions (eqs. 3-4): ``V(z) = sum_i (pi/6) d_i^3 W(z - z_i)``, split into
  small, large and fixed (base) particles; ``phi = V_s / V`` (eq. 9);
- density ``rho(z) = sum_i m_i W(z - z_i)``, momentum ``p(z) = sum_i m_i v_i W(z - z_i)``,
  velocity ``u = p / rho``;
- kinetic stress ``sigma^k_az = sum_i m_i v'_ia v'_iz W(z - z_i)`` with ``v' = v_i - u(z)``,
  which equals ``sum_i m_i v_ia v_iz W - rho u_a u_z`` exactly; granular temperature
  ``T = trace(sigma^k) / (3 rho)``;
- contact stress (Goldhirsch 2010; Weinhart et al. 2012):
  ``sigma^c_az = sum_c f_a z_ij int_0^1 W(z - z_j - s z_ij) ds`` over contacts ``c = (i, j)``
  with ``f`` the force on i from j and ``z_ij = z_i - z_j`` the normal component of the
  branch ``r_i - r_j``. The line integral of the 1D Gaussian is exact in closed form,
  ``z_ij int_0^1 W(...) ds = [N((z - z_j)/w) - N((z - z_i)/w)] / A`` with ``N`` the normal
  CDF (an erf), so no quadrature and no division by a short branch.

Stresses are compressive-positive: a bed at rest has ``stress_zz`` equal to the weight per
area of the material above (lithostatic). Units are the caller's: the toolkit uses lengths
in d_s, times in sqrt(d_s/g) and masses in the small particle's mass (particle density
6 / pi).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from dem import _cg_kernels as _cg

SQRT_2PI = np.sqrt(2.0 * np.pi)
#: Particle density in the toolkit's units (the small particle's mass is 1, d_s = 1).
PARTICLE_DENSITY = 6.0 / np.pi
# Gaussians are evaluated within this many widths of each particle (exp(-32) beyond).
_CUT = _cg.CUT


# --------------------------------------------------------------------------- validation
def _fail(name, value, allowed):
    arr = np.asarray(value)
    if arr.ndim == 0:
        shown = repr(arr.item())
    else:
        shown = f"array of shape {arr.shape}"
    raise ValueError(f"{name} = {shown}: {allowed}")


def _check_positive_scalar(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        _fail(name, value, "must be a finite number > 0")
    if not np.isfinite(v) or v <= 0:
        _fail(name, value, "must be a finite number > 0")
    return v


def _check_array(name, value, shape, *, dtype=float):
    """A finite array of the given shape (None in ``shape`` matches any length)."""
    arr = np.asarray(value, dtype=dtype)
    ok = arr.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, arr.shape))
    if not ok:
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        _fail(name, value, f"must have shape {want} to match the other arguments, got {arr.shape}")
    if dtype is float and not np.all(np.isfinite(arr)):
        bad = int(np.argmax(~np.isfinite(arr).reshape(arr.shape[0], -1).all(axis=1)))
        _fail(name, value, f"must be finite (entry {bad} is not)")
    return arr


def _check_mask(name, value, n):
    arr = np.asarray(value)
    if arr.shape != (n,):
        _fail(name, value, f"must be a boolean mask of shape ({n},) to match positions, got {arr.shape}")
    if arr.dtype != bool:
        if not np.all(np.isin(arr, (0, 1))):
            _fail(name, value, "must be boolean (or 0/1)")
        arr = arr.astype(bool)
    return arr


def _check_grid(z, zp, width):
    z = np.atleast_1d(np.asarray(z, dtype=float))
    if z.ndim != 1 or z.size < 2:
        _fail("z", z, "must be a 1D grid of at least 2 heights")
    if not np.all(np.isfinite(z)) or np.any(np.diff(z) <= 0):
        _fail("z", z, "must be finite and strictly increasing")
    lo, hi = zp.min() - 5 * width, zp.max() + 5 * width
    if z[-1] < lo or z[0] > hi:
        raise ValueError(
            f"z = [{z[0]:g}, {z[-1]:g}]: lies outside the particles; the grid must overlap "
            f"[{lo:g}, {hi:g}] (particle heights {zp.min():g} .. {zp.max():g} plus 5 widths)"
        )
    return z


def _unpack_contacts(contacts, n):
    """(i, force, branch) from a mapping or a (i, j, force, branch) tuple."""
    if isinstance(contacts, dict) or hasattr(contacts, "keys"):
        i = contacts["i"]
        force = contacts["force"]
        branch = contacts["branch"]
    else:
        try:
            i, _j, force, branch = contacts
        except (TypeError, ValueError):
            raise ValueError(
                "contacts: must be a mapping with keys 'i', 'force', 'branch' or a tuple "
                "(i, j, force, branch)"
            ) from None
    i = np.asarray(i)
    if i.ndim != 1 or (i.size and (not np.issubdtype(i.dtype, np.integer) or i.min() < 0 or i.max() >= n)):
        _fail("contacts['i']", i, f"must be a 1D integer array of particle indices in [0, {n - 1}]")
    force = _check_array("contacts['force']", force, (i.size, 3))
    branch = _check_array("contacts['branch']", branch, (i.size, 3))
    return i, force, branch


# --------------------------------------------------------------------------- kernels
def gaussian_1d(z, width):
    """The 1D Gaussian ``exp(-z^2 / 2 w^2) / (sqrt(2 pi) w)``, eq. (5) integrated over x, y."""
    return np.exp(-0.5 * (np.asarray(z) / width) ** 2) / (SQRT_2PI * width)


def _weighted_sums(z, zp, weights, width):
    """``sum_i weights[i, k] W(z - zp[i])`` for every z: shape (nz, k); W unit-integral.

    The Gaussian is evaluated only within ``_CUT`` = 8 widths of each particle (beyond, it
    is below 1e-14 of its peak), so the cost is particles x (16 widths / dz).
    """
    return _cg.gaussian_sums(np.ascontiguousarray(z, dtype=float), np.ascontiguousarray(zp, dtype=float),
                             np.ascontiguousarray(weights, dtype=float), float(width))


def _cdf_sums(z, zsrc, weights, width):
    """``sum_k weights[k] N((z - zsrc[k]) / width)`` for every z: shape (nz,), or (nz, c) for
    weights of shape (n, c).

    Exact CDF within ``_CUT`` widths of each source, 0 below and the full weight above
    (N(-8) = 6e-16), accumulated with a running sum.
    """
    w = np.asarray(weights, dtype=float)
    out = _cg.cdf_sums(np.ascontiguousarray(z, dtype=float), np.ascontiguousarray(zsrc, dtype=float),
                       np.ascontiguousarray(w.reshape(len(w), 1 if w.ndim == 1 else w.shape[1])), float(width))
    return out[:, 0] if w.ndim == 1 else out


def weight_stress(z, zp, weight, width):
    """``sum_i weight[i] N((zp[i] - z) / width)``: the coarse-grained weight above z, shape (nz,).

    In a steady uniform flow the contact plus kinetic ``sigma_zz`` equals this exactly (the
    coarse-grained momentum balance, with ``weight = m_i |g_z|``); divide by the area.
    """
    return float(np.sum(weight)) - _cdf_sums(z, zp, weight, width)


def contact_stress(z, zi, force, branch_z, width):
    """Contact stress ``sigma^c_az(z) * A`` for a = x, y, z: shape (nz, 3).

    Each contact's branch runs from ``z_j = z_i - branch_z`` to ``z_i``; its share is
    ``f_a [N((z - z_j)/w) - N((z - z_i)/w)]`` (the exact line integral, see the module
    docstring). Endpoints at equal heights are merged first (every contact of particle i
    shares z_i), so the cost is one normal CDF per distinct endpoint and nearby height.
    """
    ends = np.concatenate([zi - branch_z, zi])
    # Round to 1e-9 length units so the two ends of a contact between particles i and j
    # merge with the particle's own height; the error this makes is ~1e-9 / width.
    keys, inverse = np.unique(np.round(ends, 9), return_inverse=True)
    f = np.concatenate([force, -force])
    merged = np.zeros((keys.size, 3))
    np.add.at(merged, inverse, f)
    return _cdf_sums(z, keys, merged, width)


# --------------------------------------------------------------------------- public API
def coarse_grain(
    positions,
    diameters,
    small,
    *,
    area,
    z,
    width=0.5,
    velocities=None,
    fixed=None,
    contacts=None,
    gravity=None,
    particle_density=PARTICLE_DENSITY,
):
    """Coarse-grain one particle set into depth profiles (eqs. 3-5).

    Parameters
    ----------
    positions : array_like, shape (n, 3)
        Particle centres (x, y, z) [d_s]; z is normal to the base.
    diameters : array_like, shape (n,)
        Diameters [d_s], > 0.
    small : array_like of bool, shape (n,)
        True for the small species (the set S of eq. 3). Fixed particles are excluded
        from the small and large volumes whatever their flag.
    area : float
        Area of the periodic box in x and y [d_s^2], > 0 (the Gaussian of eq. 5 integrated
        over x and y divides by it).
    z : array_like, shape (nz,)
        Heights at which to evaluate [d_s], strictly increasing; must overlap the particles.
    width : float, optional
        Standard deviation w of the Gaussian (eq. 5) [d_s]; the paper's d_s / 2 = 0.5.
    velocities : array_like, shape (n, 3), optional
        Particle velocities [sqrt(g d_s)]; adds ``velocity_x, velocity_y, velocity_z``,
        ``temperature`` and the kinetic stress.
    fixed : array_like of bool, shape (n,), optional
        True for fixed base particles: counted in ``volume_fixed`` only (no weight,
        momentum or kinetic stress).
    contacts : mapping or tuple, optional
        Contact list: keys (or a tuple in this order) ``i`` (shape (m,), int), ``j``
        (ignored; -1 for a wall is fine), ``force`` (shape (m, 3), the force on i from j
        [m_s g]) and ``branch`` (shape (m, 3), ``r_i - r_j`` or ``r_i`` minus the wall
        contact point [d_s]). Each contact once. Adds the contact stress.
    gravity : array_like, shape (3,), optional
        Gravity vector [g], e.g. ``(sin theta, 0, -cos theta)``. Used only without
        ``contacts``: then ``stress_zz`` is the weight of the flowing particles above z,
        ``-g_z sum_i m_i N((z_i - z) / w) / A``, which is what the contact plus kinetic
        stress equals in a steady, uniform flow (``attrs['stress_source'] = 'weight'``).
    particle_density : float, optional
        Particle density [m_s / d_s^3]; 6 / pi makes the small particle's mass 1.

    Returns
    -------
    xarray.Dataset
        Over ``z``: ``volume_small``, ``volume_large``, ``volume`` (= small + large, the
        flowing solid volume fraction), ``volume_fixed``, ``phi`` (= volume_small / volume,
        NaN where volume < 1e-6), ``density`` (flowing particles) [m_s / d_s^3]; with
        velocities also ``velocity_x, velocity_y, velocity_z`` [sqrt(g d_s)],
        ``temperature`` [g d_s], ``stress_zz_kinetic``, ``stress_xz_kinetic`` and the raw sums
        ``momentum_{x,y,z}`` (sum m v W), ``momentum_flux_{xx,yy,zz,xz}`` (sum m v v W); with contacts
        ``stress_zz_contact``, ``stress_xz_contact``; and ``stress_zz``, ``stress_xz``
        (the sum of what is available) [m_s g / d_s^2].
    """
    zgrid, data, attrs = coarse_fields(
        positions, diameters, small, area=area, z=z, width=width, velocities=velocities, fixed=fixed,
        contacts=contacts, gravity=gravity, particle_density=particle_density)
    ds = xr.Dataset({k: ("z", v) for k, v in data.items()}, coords={"z": zgrid})
    annotate(ds)
    ds.attrs.update(attrs)
    return ds


def coarse_fields(positions, diameters, small, *, area, z, width=0.5, velocities=None, fixed=None,
                  contacts=None, gravity=None, particle_density=PARTICLE_DENSITY):
    """:func:`coarse_grain` without the Dataset: ``(z, {name: array (nz,)}, attrs)``, checked
    the same way. For many snapshots (``dem.profiles_from_snapshots``), where a Dataset per
    snapshot cost more than the sums themselves."""
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] == 0:
        _fail("positions", positions, f"must have shape (n, 3) with n >= 1, got {pos.shape}")
    n = pos.shape[0]
    pos = _check_array("positions", pos, (n, 3))
    diam = _check_array("diameters", diameters, (n,))
    if np.any(diam <= 0):
        k = int(np.argmax(diam <= 0))
        raise ValueError(f"diameters[{k}] = {diam[k]!r}: diameters must be > 0")
    small = _check_mask("small", small, n)
    fixed = np.zeros(n, bool) if fixed is None else _check_mask("fixed", fixed, n)
    area = _check_positive_scalar("area", area)
    width = _check_positive_scalar("width", width)
    rho_p = _check_positive_scalar("particle_density", particle_density)
    zgrid = _check_grid(z, pos[:, 2], width)

    flowing = ~fixed
    vol = np.pi / 6.0 * diam**3
    mass = rho_p * vol * flowing
    cols = [vol * (small & flowing), vol * (~small & flowing), vol * fixed, mass]
    have_vel = velocities is not None
    if have_vel:
        vel = _check_array("velocities", velocities, (n, 3))
        cols += [mass * vel[:, 0], mass * vel[:, 1], mass * vel[:, 2],
                 mass * vel[:, 0] ** 2, mass * vel[:, 1] ** 2, mass * vel[:, 2] ** 2,
                 mass * vel[:, 0] * vel[:, 2]]
    sums = _weighted_sums(zgrid, pos[:, 2], np.stack(cols, axis=1), width) / area

    v_small, v_large, v_fixed, rho = sums[:, 0], sums[:, 1], sums[:, 2], sums[:, 3]
    volume = v_small + v_large
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(volume > 1e-6, v_small / np.where(volume > 0, volume, 1.0), np.nan)
    data = {
        "volume_small": v_small,
        "volume_large": v_large,
        "volume": volume,
        "volume_fixed": v_fixed,
        "phi": phi,
        "density": rho,
    }
    stress_zz = np.zeros(zgrid.size)
    stress_xz = np.zeros(zgrid.size)
    sources = []
    if have_vel:
        dense = rho > 1e-6 * rho_p
        safe = np.where(dense, rho, 1.0)
        u = [np.where(dense, sums[:, 4 + a] / safe, np.nan) for a in range(3)]
        p = [sums[:, 4 + a] for a in range(3)]
        # sum m v'v' W = sum m v v W - rho u u = sum m v v W - p u (exact; p = rho u)
        kin = [sums[:, 7 + a] - np.where(dense, p[a] ** 2 / safe, 0.0) for a in range(3)]
        kin_xz = sums[:, 10] - np.where(dense, p[0] * p[2] / safe, 0.0)
        data.update(velocity_x=u[0], velocity_y=u[1], velocity_z=u[2])
        # the raw sums, so that a time average can take fluctuations about the time-averaged
        # velocity (dem.time_average), not about each snapshot's own mean
        data.update(momentum_x=p[0], momentum_y=p[1], momentum_z=p[2],
                    momentum_flux_xx=sums[:, 7], momentum_flux_yy=sums[:, 8],
                    momentum_flux_zz=sums[:, 9], momentum_flux_xz=sums[:, 10])
        data["temperature"] = np.where(dense, (kin[0] + kin[1] + kin[2]) / (3.0 * safe), np.nan)
        data["stress_zz_kinetic"] = kin[2]
        data["stress_xz_kinetic"] = kin_xz
        stress_zz += kin[2]
        stress_xz += kin_xz
        sources.append("kinetic")
    if contacts is not None:
        ci, force, branch = _unpack_contacts(contacts, n)
        sc = contact_stress(zgrid, pos[ci, 2], force, branch[:, 2], width) / area
        data["stress_zz_contact"] = sc[:, 2]
        data["stress_xz_contact"] = sc[:, 0]
        stress_zz += sc[:, 2]
        stress_xz += sc[:, 0]
        sources.append("contact")
    elif gravity is not None:
        g = _check_array("gravity", gravity, (3,))
        weight = mass * (-g[2])
        stress_zz = weight_stress(zgrid, pos[:, 2], weight, width) / area
        stress_xz = None
        sources = ["weight"]
    if sources:
        data["stress_zz"] = stress_zz
        if stress_xz is not None:
            data["stress_xz"] = stress_xz

    attrs = dict(
        width=width,
        area=area,
        n_particles=int(n),
        n_small=int(np.sum(small & flowing)),
        n_large=int(np.sum(~small & flowing)),
        n_fixed=int(np.sum(fixed)),
        particle_density=rho_p,
        stress_source="+".join(sources) if sources else "none",
    )
    return zgrid, data, attrs


_META = {
    "volume_small": ("1", "small-particle solid volume fraction (eq. 3)"),
    "volume_large": ("1", "large-particle solid volume fraction"),
    "volume": ("1", "flowing solid volume fraction (eq. 4)"),
    "volume_fixed": ("1", "fixed (base) particle solid volume fraction"),
    "phi": ("1", "small-particle concentration V_s / V (eq. 9)"),
    "density": ("m_s / d_s^3", "bulk density of the flowing particles"),
    "velocity_x": ("sqrt(g d_s)", "down-slope velocity"),
    "velocity_y": ("sqrt(g d_s)", "cross-slope velocity"),
    "velocity_z": ("sqrt(g d_s)", "normal velocity"),
    "temperature": ("g d_s", "granular temperature trace(sigma_kinetic) / (3 rho)"),
    "stress_zz": ("m_s g / d_s^2", "normal stress, compressive positive (contact + kinetic)"),
    "stress_xz": ("m_s g / d_s^2", "shear stress (contact + kinetic)"),
    "stress_zz_kinetic": ("m_s g / d_s^2", "kinetic normal stress"),
    "stress_xz_kinetic": ("m_s g / d_s^2", "kinetic shear stress"),
    "stress_zz_contact": ("m_s g / d_s^2", "contact normal stress"),
    "momentum_x": ("m_s sqrt(g / d_s) / d_s^3", "momentum density sum m v_x W"),
    "momentum_y": ("m_s sqrt(g / d_s) / d_s^3", "momentum density sum m v_y W"),
    "momentum_z": ("m_s sqrt(g / d_s) / d_s^3", "momentum density sum m v_z W"),
    "momentum_flux_xx": ("m_s g / d_s^2", "sum m v_x v_x W"),
    "momentum_flux_yy": ("m_s g / d_s^2", "sum m v_y v_y W"),
    "momentum_flux_zz": ("m_s g / d_s^2", "sum m v_z v_z W"),
    "momentum_flux_xz": ("m_s g / d_s^2", "sum m v_x v_z W"),
    "stress_xz_contact": ("m_s g / d_s^2", "contact shear stress"),
}


def annotate(ds):
    """Units and long names of the height and the coarse-grained variables in ``ds`` (in place)."""
    ds.z.attrs.update(units="d_s", long_name="height above the base plane")
    for name, (units, long_name) in _META.items():
        if name in ds:
            ds[name].attrs.update(units=units, long_name=long_name)
