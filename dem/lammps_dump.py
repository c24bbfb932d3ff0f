"""Read the LAMMPS text dumps of ``shared/peers/in.chute_seg`` into :class:`dem.Snapshot`.

The deck writes ``dump custom`` / ``write_dump custom`` files with the columns
``id type diameter x y z vx vy vz`` in SI units; types 1 = small flowing, 2 = large flowing,
3 = fixed base. One file may hold several frames. This reader converts to the toolkit's
units (lengths in d_s, velocities in sqrt(g d_s), times in sqrt(d_s/g)) and returns the same
:class:`dem.Snapshot` that our DEM writes, so a LAMMPS run goes through the same
coarse-graining pipeline (:func:`dem.profiles`). A dump holds no contacts: the snapshots
have an empty contact list, and :func:`dem.profiles` then takes ``stress_zz`` from the weight
of the material above (exact in a steady uniform flow; ``attrs['stress_source']``).
"""

from __future__ import annotations

import glob
import math
import os
import re

import numpy as np

from dem.snapshots import SPECIES_BASE, SPECIES_LARGE, SPECIES_SMALL, Snapshot

__all__ = ["read_lammps_dump", "read_lammps_run"]

_POS = (("x", "y", "z"), ("xu", "yu", "zu"))
_SCALED = ("xs", "ys", "zs")


def _parse_frames(path):
    """Yield (timestep, box (3, 2), boundary, columns, rows) for each frame of a text dump."""
    with open(path) as f:
        lines = f.read().splitlines()
    k = 0
    while k < len(lines):
        if not lines[k].startswith("ITEM: TIMESTEP"):
            if lines[k].strip():
                raise ValueError(f"{path}: line {k + 1}: expected 'ITEM: TIMESTEP', got {lines[k][:40]!r}")
            k += 1
            continue
        step = int(lines[k + 1].split()[0])
        if not lines[k + 2].startswith("ITEM: NUMBER OF ATOMS"):
            raise ValueError(f"{path}: line {k + 3}: expected 'ITEM: NUMBER OF ATOMS'")
        n = int(lines[k + 3])
        head = lines[k + 4]
        if not head.startswith("ITEM: BOX BOUNDS"):
            raise ValueError(f"{path}: line {k + 5}: expected 'ITEM: BOX BOUNDS'")
        words = head.split()[3:]
        boundary = tuple(w for w in words if w not in ("xy", "xz", "yz"))
        box = np.array([[float(v) for v in lines[k + 5 + a].split()[:2]] for a in range(3)])
        cols = lines[k + 8].split()[2:]
        if not lines[k + 8].startswith("ITEM: ATOMS"):
            raise ValueError(f"{path}: line {k + 9}: expected 'ITEM: ATOMS'")
        body = lines[k + 9:k + 9 + n]
        if len(body) != n:
            raise ValueError(f"{path}: frame at step {step} is truncated ({len(body)} of {n} atoms)")
        rows = np.loadtxt(body, ndmin=2) if n else np.zeros((0, len(cols)))
        yield step, box, boundary, cols, rows
        k += 9 + n


def read_lammps_dump(path, *, length=0.6e-3, g=9.8, dt=None, inclination=25.0,
                     wall_z=math.nan, small_types=(1,), large_types=(2,), fixed_types=(3,)):
    """Read one LAMMPS text dump (all its frames) as :class:`dem.Snapshot` objects.

    Parameters
    ----------
    path : str or path-like
        A ``dump custom`` text file with at least ``id type diameter`` and positions
        (``x y z``, ``xu yu zu`` or scaled ``xs ys zs``); ``vx vy vz`` optional (else zero).
    length : float, optional
        The length unit d_s in the dump's units [m]; 0.6e-3 for the peers' SI scene.
    g : float, optional
        Gravity in the dump's units [m/s^2]; velocities become v / sqrt(g d_s).
    dt : float, optional
        LAMMPS time step [s]; with it ``t = step * dt / sqrt(d_s / g)``, else ``t = step``.
    inclination : float, optional
        Slope [degrees] (a dump does not record it); 25 in the peers' deck.
    wall_z : float, optional
        Height of the flat wall below the base [d_s] (-0.25 in the peers' scene); NaN if none.
    small_types, large_types, fixed_types : tuple of int
        LAMMPS atom types of each species.

    Returns
    -------
    list of dem.Snapshot
        One per frame, particles sorted by LAMMPS id, no contacts, zero angular velocities.
    """
    for name, v in (("length", length), ("g", g)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} = {v!r}: must be a finite number > 0")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r}: must be a finite number > 0 (or None)")
    tunit = math.sqrt(length / g)
    vunit = math.sqrt(g * length)
    out = []
    for step, box, _boundary, cols, rows in _parse_frames(os.fspath(path)):
        col = {c: rows[:, a] for a, c in enumerate(cols)}
        missing = [c for c in ("id", "type", "diameter") if c not in col]
        if missing:
            raise ValueError(f"{path}: dump lacks the column(s) {missing}; has {cols}")
        order = np.argsort(col["id"], kind="stable")
        for names in _POS:
            if all(c in col for c in names):
                pos = np.column_stack([col[c] for c in names])
                break
        else:
            if all(c in col for c in _SCALED):
                pos = box[:, 0] + np.column_stack([col[c] for c in _SCALED]) * (box[:, 1] - box[:, 0])
            else:
                raise ValueError(f"{path}: dump lacks positions (x y z, xu yu zu or xs ys zs); has {cols}")
        vel = (np.column_stack([col[c] for c in ("vx", "vy", "vz")])
               if all(c in col for c in ("vx", "vy", "vz")) else np.zeros_like(pos))
        types = col["type"].astype(int)
        species = np.full(types.size, -1, dtype=np.int8)
        species[np.isin(types, small_types)] = SPECIES_SMALL
        species[np.isin(types, large_types)] = SPECIES_LARGE
        species[np.isin(types, fixed_types)] = SPECIES_BASE
        if np.any(species < 0):
            bad = sorted(set(types[species < 0].tolist()))
            raise ValueError(f"{path}: atom types {bad} are in none of small_types={small_types}, "
                             f"large_types={large_types}, fixed_types={fixed_types}")
        lo = box[:2, 0]
        p = (pos[order] - np.array([lo[0], lo[1], 0.0])) / length
        L, W = (box[0, 1] - box[0, 0]) / length, (box[1, 1] - box[1, 0]) / length
        p[:, 0] %= L
        p[:, 1] %= W
        out.append(Snapshot(
            t=float(step * dt / tunit) if dt is not None else float(step),
            step=int(step),
            positions=p,
            velocities=vel[order] / vunit,
            angular_velocities=np.zeros_like(p),
            diameters=col["diameter"][order] / length,
            species=species[order],
            box_length=float(L), box_width=float(W), inclination=float(inclination),
            wall_z=float(wall_z),
            contact_i=np.zeros(0, np.int64), contact_j=np.zeros(0, np.int64),
            contact_force=np.zeros((0, 3)), contact_branch=np.zeros((0, 3)),
        ))
    return out


def _natural_key(path):
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", os.fspath(path))]


def read_lammps_run(paths, **kwargs):
    """All frames of several dumps (a list of paths or one glob pattern), in time order.

    Keyword arguments go to :func:`read_lammps_dump`. Frames with the same step (e.g. the
    end of one file and the start of the next) are kept once.
    """
    if isinstance(paths, (str, os.PathLike)):
        found = sorted(glob.glob(os.fspath(paths)), key=_natural_key)
        if not found:
            raise ValueError(f"paths = {os.fspath(paths)!r}: no file matches")
        paths = found
    frames = {}
    for p in paths:
        for snap in read_lammps_dump(p, **kwargs):
            frames.setdefault(snap.step, snap)
    return [frames[s] for s in sorted(frames)]
