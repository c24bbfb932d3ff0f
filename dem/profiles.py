"""Depth profiles of a run over time (eqs. 3-5 at every output time) and their averages.

``profiles(run_dir)`` coarse-grains every snapshot of a run directory (our DEM's
``snapshots/*.h5``, or LAMMPS text dumps of ``shared/peers/in.chute_seg``) with
:func:`dem.coarse_grain` on one common height grid and returns an ``xarray.Dataset`` with
dims ``(t, z)``: volume fractions, ``phi``, ``density``, velocities, ``temperature`` and
``stress_zz`` (contact plus kinetic; the weight of the material above when the snapshots
carry no contacts), plus the centres of mass of small, large and all flowing particles over
``t`` (the paper's Fig. 3). It is saved as ``RUN_DIR/profiles.nc``.

``time_average`` and ``block_average`` average over a time window; ``phi`` is recomputed
as the ratio of the averaged volumes (not the average of ratios).
"""

from __future__ import annotations

import glob
import json
import math
import os

import numpy as np
import xarray as xr

from dem.coarse_grain import annotate, coarse_fields, coarse_grain
from dem.lammps_dump import read_lammps_dump, read_lammps_run

__all__ = ["profiles", "profiles_from_snapshots", "centres_of_mass", "time_average",
           "block_average", "read_run", "default_grid", "PROFILES_FILE",
           # re-exported so that dem/__init__.py needs one line for all of issue 4
           "coarse_grain", "read_lammps_dump", "read_lammps_run"]

PROFILES_FILE = "profiles.nc"
_VERSION = 1
_LAMMPS_PATTERNS = ("*.dump.*", "*.dump", "*.start.txt", "*.end.txt", "*.lammpstrj")


def _gravity(inclination_deg):
    th = math.radians(inclination_deg)
    return (math.sin(th), 0.0, -math.cos(th))


def default_grid(snapshots, dz=0.1, width=0.5):
    """A height grid covering every particle of every snapshot with 4 widths to spare [d_s]."""
    lo = min(float(np.min(s.positions[:, 2])) for s in snapshots) - 4 * width
    hi = max(float(np.max(s.positions[:, 2] + s.diameters / 2)) for s in snapshots) + 4 * width
    return np.arange(math.floor(lo / dz), math.ceil(hi / dz) + 1) * dz


def centres_of_mass(snapshots):
    """Mass-weighted mean heights of small, large and all flowing particles over time.

    Returns an ``xarray.Dataset`` over ``t`` with ``com_small``, ``com_large``, ``com_all``
    [d_s] (NaN for a species with no particle).
    """
    t = np.array([s.t for s in snapshots], dtype=float)
    out = {"com_small": [], "com_large": [], "com_all": []}
    for s in snapshots:
        m = s.diameters**3
        z = s.positions[:, 2]
        for key, mask in (("com_small", s.small), ("com_large", s.large), ("com_all", ~s.fixed)):
            out[key].append(float(np.average(z[mask], weights=m[mask])) if mask.any() else math.nan)
    ds = xr.Dataset({k: ("t", np.array(v)) for k, v in out.items()}, coords={"t": t})
    for k in out:
        ds[k].attrs.update(units="d_s", long_name=f"centre of mass height ({k[4:]} particles)")
    return ds


def profiles_from_snapshots(snapshots, *, z=None, dz=0.1, width=0.5, stress="auto", attrs=None):
    """Coarse-grain a time series of snapshots (:class:`dem.Snapshot`) on one grid.

    Parameters
    ----------
    snapshots : sequence of dem.Snapshot
        In time order (strictly increasing ``t``).
    z : array_like, optional
        Height grid [d_s]; default :func:`default_grid` with spacing ``dz``.
    dz : float, optional
        Grid spacing of the default grid [d_s] (0.1 = width / 5).
    width : float, optional
        Standard deviation of the Gaussian (eq. 5) [d_s].
    stress : {"auto", "contacts", "weight"}
        ``stress_zz`` from contacts plus kinetic stress (``"contacts"``; a snapshot without
        contacts has kinetic stress only), from the weight of the material above
        (``"weight"``, exact in steady uniform flow), or ``"contacts"`` if any snapshot has
        contacts and ``"weight"`` otherwise (a LAMMPS dump; ``"auto"``).
    attrs : dict, optional
        Extra global attributes (e.g. the scene's TOML text).

    Returns
    -------
    xarray.Dataset
        Dims ``(t, z)``: the variables of :func:`dem.coarse_grain` (``stress_zz`` always)
        and, over ``t``, ``com_small``, ``com_large``, ``com_all``.
    """
    snapshots = list(snapshots)
    if not snapshots:
        raise ValueError("snapshots: is empty; need at least one snapshot")
    if stress not in ("auto", "contacts", "weight"):
        raise ValueError(f"stress = {stress!r}: must be 'auto', 'contacts' or 'weight'")
    if not (math.isfinite(dz) and dz > 0):
        raise ValueError(f"dz = {dz!r}: must be a finite number > 0")
    t = np.array([s.t for s in snapshots], dtype=float)
    if np.any(np.diff(t) <= 0):
        raise ValueError("snapshots: times must be strictly increasing")
    grid = default_grid(snapshots, dz, width) if z is None else np.asarray(z, dtype=float)
    if stress == "auto":  # a code that reports contacts reports them all (maybe none)
        stress = "contacts" if any(s.contact_i.size for s in snapshots) else "weight"
    fields, infos = [], []
    for s in snapshots:
        contacts = None
        if stress == "contacts":
            contacts = {"i": s.contact_i, "force": s.contact_force, "branch": s.contact_branch}
        grid, data, info = coarse_fields(
            s.positions, s.diameters, s.small, area=s.box_length * s.box_width, z=grid,
            width=width, velocities=s.velocities, fixed=s.fixed, contacts=contacts,
            gravity=None if contacts is not None else _gravity(s.inclination),
        )
        if contacts is None:
            data.pop("stress_xz", None)
        fields.append(data)
        infos.append(info)
    keep = sorted(set.intersection(*(set(f) for f in fields)))
    ds = xr.Dataset({k: (("t", "z"), np.stack([f[k] for f in fields])) for k in keep}, coords={"z": grid})
    annotate(ds)
    # the attributes every snapshot agrees on (as xr.concat's "drop_conflicts")
    ds.attrs.update({k: v for k, v in infos[0].items() if all(i.get(k) == v for i in infos)})
    sources = {i["stress_source"] for i in infos}
    ds = ds.assign_coords(t=t)
    ds.t.attrs.update(units="sqrt(d_s/g)", long_name="time")
    ds = ds.merge(centres_of_mass(snapshots))
    s0 = snapshots[0]
    ds.attrs.update(
        width=float(width), dz=float(dz) if z is None else float(np.mean(np.diff(grid))),
        area=float(s0.box_length * s0.box_width), box_length=float(s0.box_length),
        box_width=float(s0.box_width), inclination=float(s0.inclination),
        stress_source=",".join(sorted(sources)), n_snapshots=len(snapshots),
        segcal_profiles_version=_VERSION,
    )
    ds.attrs.pop("n_particles", None)
    d_small = s0.diameters[s0.small]
    d_large = s0.diameters[s0.large]
    if d_small.size and d_large.size:
        ds.attrs["size_ratio"] = float(np.median(d_large) / np.median(d_small))
    for key in ("n_small", "n_large", "n_fixed"):
        ds.attrs[key] = int(infos[0][key])
    ds.attrs.update(attrs or {})
    return ds


# --------------------------------------------------------------------------- run directories
def _lammps_files(run_dir):
    found = set()
    for pat in _LAMMPS_PATTERNS:
        found.update(glob.glob(os.path.join(run_dir, pat)))
    return sorted(p for p in found if os.path.isfile(p) and not p.endswith((".nc", ".json")))


def _lammps_settings(run_dir):
    """d_s, g, dt, inclination and wall height from the gen_init.py JSON beside the dumps."""
    out = {}
    for path in sorted(glob.glob(os.path.join(run_dir, "*.json"))):
        try:
            with open(path) as f:
                p = json.load(f)
        except (OSError, ValueError):
            continue
        if {"d_s", "g", "dt"} <= set(p):
            out = dict(length=float(p["d_s"]), g=float(p["g"]), dt=float(p["dt"]))
            if "angle_deg" in p:
                out["inclination"] = float(p["angle_deg"])
            if "wall_z" in p:
                out["wall_z"] = float(p["wall_z"]) / float(p["d_s"])
            break
    return out


def _dem_attrs(run_dir):
    """The profiles' attrs of one of our runs: its scene's TOML text (where there is one), the source."""
    attrs = {}
    scene = os.path.join(run_dir, "scene.toml")
    if os.path.exists(scene):
        with open(scene) as f:
            attrs["scene"] = f.read()
    attrs["source"] = "segcal-dem"
    return attrs


def read_run(run_dir, *, t_min=-np.inf, t_max=np.inf, lammps=None):
    """Snapshots of a run directory: ours (``snapshots/*.h5``) or LAMMPS text dumps.

    ``lammps`` (a dict of :func:`dem.read_lammps_dump` keywords) overrides what the
    gen_init.py JSON beside the dumps says (d_s, g, dt, inclination).
    Returns (snapshots, attrs) with attrs holding the scene's TOML text where there is one.
    """
    run_dir = os.fspath(run_dir)
    if not os.path.isdir(run_dir):
        raise ValueError(f"run_dir = {run_dir!r}: not a directory")
    if glob.glob(os.path.join(run_dir, "snapshots", "*.h5")):
        from dem.snapshots import read_snapshots

        snaps = read_snapshots(run_dir, t_min=t_min, t_max=t_max)
        attrs = _dem_attrs(run_dir)
    else:
        files = _lammps_files(run_dir)
        if not files:
            raise ValueError(f"run_dir = {run_dir!r}: holds neither snapshots/*.h5 nor LAMMPS "
                             f"dumps ({', '.join(_LAMMPS_PATTERNS)})")
        kw = _lammps_settings(run_dir)
        kw.update(lammps or {})
        snaps = [s for s in read_lammps_run(files, **kw) if t_min <= s.t <= t_max]
        attrs = {"source": "lammps", "lammps_settings": json.dumps(kw)}
    if not snaps:
        raise ValueError(f"run_dir = {run_dir!r}: no snapshot with {t_min} <= t <= {t_max}")
    return snaps, attrs


class _LazySnapshots:
    """Our run's snapshots in a time window, read from disk only when sliced or indexed."""

    def __init__(self, run, index):
        self._run, self._index = run, index

    def __len__(self):
        return len(self._index)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self._run[int(i)] for i in self._index[k]]
        return self._run[int(self._index[k])]


def _lazy_run(run_dir, t_min, t_max, lammps, given=None):
    """(snapshots, times, attrs) as :func:`read_run`, but for our DEM's run directories the
    snapshots are read only when used: a saved ``profiles.nc`` that covers them all is reused
    from the snapshots' times alone (a file's attribute, not its arrays), and a run that went
    on reads only its new snapshots. ``given``: the run's snapshots in memory instead (all of
    them, checked against the files' times)."""
    run_dir = os.fspath(run_dir)
    if not (os.path.isdir(run_dir) and glob.glob(os.path.join(run_dir, "snapshots", "*.h5"))):
        if given is not None:
            raise ValueError(f"snapshots: given, but run_dir = {run_dir!r} holds no snapshots/*.h5 of ours")
        snaps, attrs = read_run(run_dir, t_min=t_min, t_max=t_max, lammps=lammps)
        return snaps, np.array([s.t for s in snaps]), attrs
    from dem.snapshots import Run

    run = Run(run_dir)
    index = np.flatnonzero((run.times >= t_min) & (run.times <= t_max))
    if not index.size:
        raise ValueError(f"run_dir = {run_dir!r}: no snapshot with {t_min} <= t <= {t_max}")
    if given is not None:
        given = list(given)
        if len(given) != len(run.times) or not np.array_equal([g.t for g in given], run.times):
            raise ValueError(f"snapshots: {len(given)} given, but they are not the {len(run.times)} "
                             f"snapshots of run_dir = {run_dir!r} (their times differ)")
    attrs = _dem_attrs(run_dir)
    snaps = _LazySnapshots(run, index) if given is None else [given[k] for k in index]
    return snaps, run.times[index], attrs


def profiles(run_dir, *, z=None, dz=0.1, width=0.5, stress="auto", t_min=-np.inf,
             t_max=np.inf, save=True, recompute=False, lammps=None, snapshots=None):
    """The coarse-grained time series of a run, saved as ``RUN_DIR/profiles.nc``.

    Parameters
    ----------
    run_dir : str or path-like
        A run directory of our DEM (``snapshots/*.h5``, see docs/dem.md) or a directory of
        LAMMPS text dumps (with the gen_init.py ``.json`` for units and dt, or ``lammps``).
    z, dz, width, stress
        As :func:`profiles_from_snapshots`.
    t_min, t_max : float, optional
        Only snapshots with ``t_min <= t <= t_max`` [sqrt(d_s/g)].
    save : bool
        Write ``profiles.nc`` into the run directory.
    recompute : bool
        Ignore an existing ``profiles.nc``. Otherwise it is reused when it was made with the
        same width, dz and stress option and its times are the first snapshots' times; only
        snapshots added since (a run that went on) are coarse-grained, on the saved grid.
    lammps : dict, optional
        Keywords for :func:`dem.read_lammps_dump` (``length``, ``g``, ``dt``, ...).
    snapshots : sequence of dem.Snapshot, optional
        Every snapshot of our run in ``run_dir``, already in memory (e.g. kept by
        ``dem.simulate``'s ``on_snapshot``), so that none is read back; checked against the
        files' times. The result is the same.

    Returns
    -------
    xarray.Dataset
        Dims ``(t, z)``; see :func:`profiles_from_snapshots`.
    """
    snaps, times, attrs = _lazy_run(run_dir, t_min, t_max, lammps, snapshots)
    path = os.path.join(os.fspath(run_dir), PROFILES_FILE)
    ds = None
    if not recompute and z is None and os.path.exists(path):
        with xr.open_dataset(path, engine="h5netcdf") as old:
            same = (old.attrs.get("segcal_profiles_version") == _VERSION
                    and old.attrs.get("width") == width and old.attrs.get("dz") == dz
                    and old.attrs.get("stress_option", "auto") == stress)
            n_old = old.sizes.get("t", 0)
            if same and n_old <= len(times) and np.allclose(old.t.values, times[:n_old]):
                if n_old == len(times):
                    return old.load()
                # a run that went on: coarse-grain only the new snapshots, on the old grid
                new = snaps[n_old:]
                grid = old.z.values
                need = default_grid(new, dz, width)
                if need[0] >= grid[0] - 1e-9 and need[-1] <= grid[-1] + 1e-9:
                    extra = profiles_from_snapshots(new, z=grid, dz=dz, width=width,
                                                    stress=stress, attrs=attrs)
                    ds = xr.concat([old.load(), extra], dim="t", data_vars="all",
                                   combine_attrs="override")
                    ds.attrs["n_snapshots"] = len(times)
    if ds is None:
        ds = profiles_from_snapshots(snaps[:], z=z, dz=dz, width=width, stress=stress, attrs=attrs)
    ds.attrs["stress_option"] = stress
    if save:
        tmp = path + ".tmp"
        # lossless gzip: the grid reaches far above the surface, where the fields are zero
        # (a 3000-unit run was ~150 MB uncompressed)
        encoding = {k: {"zlib": True, "complevel": 4} for k, v in ds.data_vars.items() if v.ndim}
        ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding)
        os.replace(tmp, path)
    return ds


# --------------------------------------------------------------------------- averages
_VOLUMES = ("volume_small", "volume_large", "volume")


def _window(ds, t_min, t_max):
    t_min = -np.inf if t_min is None else t_min
    t_max = np.inf if t_max is None else t_max
    sel = ds.sel(t=slice(t_min, t_max))
    if sel.sizes["t"] == 0:
        raise ValueError(f"window [{t_min}, {t_max}]: holds no output time (the run covers "
                         f"t = {float(ds.t[0]):g} .. {float(ds.t[-1]):g})")
    return sel


def _ratio_phi(ds):
    vol = ds["volume"]
    return (ds["volume_small"] / vol.where(vol > 1e-6)).rename("phi")


def _refresh(out):
    """phi from mean volumes; velocity, kinetic stress, temperature about the mean velocity.

    Averaging each snapshot's kinetic stress would take fluctuations about each snapshot's
    own slab velocity and drop the momentum flux of the bed's breathing, which the balance
    with the weight needs; from the averaged momentum sums it is exact.
    """
    out["phi"] = _ratio_phi(out)
    if "momentum_flux_zz" not in out:
        return out
    rho = out["density"]
    safe = rho.where(rho > 1e-6 * out.attrs.get("particle_density", 6 / np.pi))
    p = {a: out[f"momentum_{a}"] for a in "xyz"}
    for a in "xyz":
        out[f"velocity_{a}"] = p[a] / safe
    kin = {a: out[f"momentum_flux_{a}{a}"] - (p[a] ** 2 / safe).fillna(0.0) for a in "xyz"}
    out["stress_zz_kinetic"] = kin["z"]
    out["stress_xz_kinetic"] = out["momentum_flux_xz"] - (p["x"] * p["z"] / safe).fillna(0.0)
    out["temperature"] = (kin["x"] + kin["y"] + kin["z"]) / (3.0 * safe)
    if "stress_zz_contact" in out:
        out["stress_zz"] = out["stress_zz_contact"] + out["stress_zz_kinetic"]
        out["stress_xz"] = out["stress_xz_contact"] + out["stress_xz_kinetic"]
    return out


def time_average(ds, t_min=None, t_max=None):
    """Average a (t, z) profile set over ``t_min <= t <= t_max``; ``phi`` from mean volumes.

    Velocities, kinetic stress and temperature are recomputed from the averaged momentum
    sums, i.e. as fluctuations about the time-averaged velocity (Weinhart et al. 2012).

    Returns a Dataset over ``z`` (the ``com_*`` series are averaged too) with attrs
    ``t_min``, ``t_max``, ``n_times``.
    """
    sel = _window(ds, t_min, t_max)
    out = _refresh(sel.mean("t", keep_attrs=True))
    out.attrs.update(t_min=float(sel.t[0]), t_max=float(sel.t[-1]), n_times=int(sel.sizes["t"]))
    return out


def block_average(ds, n_blocks, t_min=None, t_max=None):
    """Split the window into ``n_blocks`` consecutive blocks of output times and average each.

    Returns a Dataset with dims ``(block, z)`` (and the block's mean time ``t_block``). Blocks
    longer than the correlation time of the profiles are close to independent samples: the
    spread of fits over blocks gives an honest interval (:func:`compare.fit_peclet`).
    """
    if isinstance(n_blocks, bool) or not isinstance(n_blocks, (int, np.integer)) or n_blocks < 1:
        raise ValueError(f"n_blocks = {n_blocks!r}: must be an integer >= 1")
    sel = _window(ds, t_min, t_max)
    nt = sel.sizes["t"]
    if n_blocks > nt:
        raise ValueError(f"n_blocks = {n_blocks}: more than the {nt} output times in the window")
    edges = np.linspace(0, nt, n_blocks + 1).round().astype(int)
    blocks = []
    for a, b in zip(edges[:-1], edges[1:]):
        blk = sel.isel(t=slice(a, b))
        m = _refresh(blk.mean("t", keep_attrs=True))
        m = m.assign_coords(t_block=float(blk.t.mean()))
        blocks.append(m)
    return xr.concat(blocks, dim="block", combine_attrs="override")
