"""Base, free surface and dense-layer surface of a flow (eqs. 11-12); the scaling (9)-(10).

Following Weinhart et al. (2012) the paper defines the base b and the free surface s_f from
the downward normal stress sigma_zz, which is lithostatic in steady uniform flow: cut it at
``(1 - kappa)`` and ``kappa`` of its maximum (eq. 11a-b: heights z1, z2) and extrapolate the
straight line through (z1, z2) to the maximum and to zero (eq. 11c). The surface of the dense
layer s_d is where the density has dropped to ``(1 - 2 kappa)`` of its maximum (eq. 12); the
maximum is taken above a basal band (``base_exclusion``), whose packing of small particles
into the rough base is denser than the flow (see :func:`flow_bounds`).

:func:`scale` maps heights to zhat = (z - b) / (s - b) in [0, 1] (eq. 9) and computes
phi0 = (1 / (s - b)) int_b^s phi dz (eq. 10).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy.integrate import trapezoid
from scipy.ndimage import gaussian_filter1d

__all__ = ["flow_bounds", "scale", "KAPPA"]

#: The paper's cut-off fraction in eqs. (11)-(12).
KAPPA = 0.01


def _check_kappa(kappa):
    k = float(kappa)
    if not (np.isfinite(k) and 0 < k < 0.25):
        raise ValueError(f"kappa = {kappa!r}: must be in the open interval (0, 0.25)")
    return k


def _crossing(z, f, level, k):
    """Height where f crosses ``level`` between grid points k and k + 1 (linear)."""
    f0, f1 = f[k], f[k + 1]
    if f1 == f0:
        return float(z[k])
    return float(z[k] + (level - f0) * (z[k + 1] - z[k]) / (f1 - f0))


def _bounds_1d(z, stress, density, kappa, base_exclusion, smoothing):
    good = np.isfinite(stress)
    if good.sum() < 3:
        raise ValueError("profiles: stress_zz has fewer than 3 finite values")
    sig = np.where(good, stress, 0.0)
    k_max = int(np.argmax(sig))
    smax = sig[k_max]
    if not smax > 0:
        raise ValueError(f"profiles: max stress_zz = {smax!r}: must be > 0 (no loaded flow)")
    # eq. (11a): the lowest height above the maximum where sigma < (1 - kappa) max
    above = np.flatnonzero(sig[k_max:] < (1 - kappa) * smax)
    if above.size == 0:
        raise ValueError("profiles: stress_zz never drops below (1 - kappa) of its maximum; "
                         "the z grid must reach above the free surface")
    k1 = k_max + int(above[0])
    z1 = _crossing(z, sig, (1 - kappa) * smax, k1 - 1)
    # eq. (11b): the highest height where sigma > kappa max
    k2 = int(np.flatnonzero(sig > kappa * smax)[-1])
    if k2 + 1 >= z.size:
        raise ValueError("profiles: stress_zz is above kappa of its maximum at the top of the "
                         "z grid; extend the grid above the free surface")
    z2 = _crossing(z, sig, kappa * smax, k2)
    if not z2 > z1:
        raise ValueError(f"profiles: z2 = {z2:g} <= z1 = {z1:g}; the stress profile is not a "
                         "decreasing one (is the flow resolved by the grid?)")
    ext = kappa / (1 - 2 * kappa) * (z2 - z1)
    b, s_f = z1 - ext, z2 + ext  # eq. (11c)
    # eq. (12): the highest height below s_f where the density is >= (1 - 2 kappa) max
    s_d = np.nan
    if density is not None:
        rho = np.where(np.isfinite(density), density, 0.0)
        inside = z <= s_f
        bulk = inside & (z >= b + base_exclusion)
        if smoothing > 0:  # normalised convolution over z >= b + base_exclusion only
            sig = smoothing / float(np.mean(np.diff(z)))
            keep = (z >= b + base_exclusion).astype(float)
            num = gaussian_filter1d(rho * keep, sig, mode="nearest")
            den = gaussian_filter1d(keep, sig, mode="nearest")
            smooth = np.where(keep > 0, num / np.where(den > 0, den, 1.0), rho)
        else:
            smooth = rho
        rmax = smooth[bulk].max() if bulk.any() else smooth[inside].max()
        level = (1 - 2 * kappa) * rmax
        dense = np.flatnonzero(inside & (rho >= level))
        kd = int(dense[-1])
        s_d = _crossing(z, rho, level, kd) if kd + 1 < z.size else float(z[kd])
    return b, s_f, s_d, z1, z2


def flow_bounds(profiles, kappa=KAPPA, *, base_exclusion=2.0, density_smoothing=1.0):
    """Base b, free surface s_f (eq. 11) and dense-layer surface s_d (eq. 12).

    Parameters
    ----------
    profiles : xarray.Dataset
        With dim ``z`` (and optionally ``t``), ``stress_zz`` (compressive positive) and,
        for s_d, ``density``; e.g. :func:`dem.profiles` or :func:`dem.time_average`.
    kappa : float, optional
        Cut-off fraction, in (0, 0.25); the paper's 0.01.
    base_exclusion : float, optional
        The maximum density of eq. (12) is taken over ``[b + base_exclusion, s_f]`` [units of
        z; default 2 d_s]: the small particles packed into the rough base make a density peak
        there that is not the dense flowing layer's density, and would push s_d down to the
        base. 0 gives the literal eq. (12) (maximum over the whole flow).
    density_smoothing : float, optional
        Standard deviation [units of z; default 1 d_s] of an extra Gaussian smoothing of the
        density for the *maximum* of eq. (12) only (the crossing is found on the density
        itself): layering of the particles (period about one large diameter) makes the
        coarse-grained density oscillate by more than 2 kappa, and the maximum of a layer
        peak would put s_d inside the dense layer. 0 turns it off.

    Returns
    -------
    xarray.Dataset
        ``b``, ``s_f``, ``s_d``, ``z1``, ``z2`` [units of z], scalars or over ``t``; the
        heights between grid points are linear interpolations. ``s_d`` is NaN without a
        density. attrs: ``kappa``.
    """
    kappa = _check_kappa(kappa)
    density_smoothing = float(density_smoothing)
    if not (np.isfinite(density_smoothing) and density_smoothing >= 0):
        raise ValueError(f"density_smoothing = {density_smoothing!r}: must be finite and >= 0")
    base_exclusion = float(base_exclusion)
    if not (np.isfinite(base_exclusion) and base_exclusion >= 0):
        raise ValueError(f"base_exclusion = {base_exclusion!r}: must be finite and >= 0")
    if "stress_zz" not in profiles or "z" not in profiles.dims:
        raise ValueError("profiles: needs a variable 'stress_zz' over dim 'z'")
    z = profiles.z.values
    dens = profiles["density"] if "density" in profiles else None
    names = ("b", "s_f", "s_d", "z1", "z2")
    if "t" in profiles["stress_zz"].dims:
        st = profiles["stress_zz"].transpose("t", "z").values
        de = dens.transpose("t", "z").values if dens is not None else [None] * st.shape[0]
        rows = np.array([_bounds_1d(z, a, d, kappa, base_exclusion, density_smoothing) for a, d in zip(st, de)])
        out = xr.Dataset({n: ("t", rows[:, k]) for k, n in enumerate(names)},
                         coords={"t": profiles.t.values})
    else:
        vals = _bounds_1d(z, profiles["stress_zz"].values,
                          None if dens is None else dens.values, kappa, base_exclusion,
                          density_smoothing)
        out = xr.Dataset({n: v for n, v in zip(names, vals)})
    out.attrs["kappa"] = kappa
    return out


def scale(profile, b, s, *, variable="phi"):
    """Scale a time-averaged profile to zhat = (z - b) / (s - b) (eq. 9) with phi0 (eq. 10).

    Parameters
    ----------
    profile : xarray.Dataset or xarray.DataArray
        Over ``z``; a Dataset with ``phi`` (and possibly ``block`` or ``t`` dims), or phi itself.
    b, s : float
        Base and surface (s_f or s_d) [units of z], ``s > b``, both inside the z grid.
    variable : str
        The variable of a Dataset to scale (default ``phi``).

    Returns
    -------
    xarray.Dataset
        Over dim ``z`` holding the scaled heights zhat of the grid points in [0, 1] (the
        continuum's convention), with ``phi``, the physical height ``z_dem``, scalar ``phi0``
        (eq. 10; per block/time if there are such dims), attrs ``b``, ``s`` and
        ``correlation_length`` = width / (s - b) when the profile knows its width.
    """
    phi = profile[variable] if isinstance(profile, xr.Dataset) else profile
    b, s = float(b), float(s)
    z = phi.z.values
    if not (np.isfinite(b) and np.isfinite(s) and s > b):
        raise ValueError(f"b = {b!r}, s = {s!r}: must be finite with s > b")
    if b < z[0] or s > z[-1]:
        raise ValueError(f"b = {b:g}, s = {s:g}: must lie inside the z grid [{z[0]:g}, {z[-1]:g}]")
    inside = (z >= b) & (z <= s)
    if inside.sum() < 3:
        raise ValueError(f"b = {b:g}, s = {s:g}: fewer than 3 grid points between them")
    sub = phi.isel(z=np.flatnonzero(inside))
    if bool(sub.isnull().any()):
        raise ValueError("profile: phi is NaN between b and s (no particles there?)")
    # eq. (10) with the end values interpolated onto b and s
    ends = phi.interp(z=[b, s])
    full = xr.concat([ends.isel(z=[0]), sub, ends.isel(z=[1])], dim="z")
    zz = np.concatenate([[b], sub.z.values, [s]])
    phi0 = xr.apply_ufunc(lambda a: trapezoid(a, zz, axis=-1) / (s - b), full,
                          input_core_dims=[["z"]])
    zhat = (sub.z.values - b) / (s - b)
    out = xr.Dataset({"phi": sub.drop_vars("z").assign_coords(z=zhat),
                      "z_dem": ("z", sub.z.values), "phi0": phi0})
    out.z.attrs.update(long_name="scaled height zhat = (z - b) / (s - b) (eq. 9)", units="1")
    out.attrs.update(b=b, s=s)
    width = profile.attrs.get("width") if hasattr(profile, "attrs") else None
    if width:
        out.attrs["correlation_length"] = float(width) / (s - b)
    return out
