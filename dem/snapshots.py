"""Particle snapshots of a run directory: one HDF5 file per output time, and their reader.

Layout (see docs/dem.md, "Run directory format")::

    RUN_DIR/scene.toml                  the scene (dem.Scene TOML)
    RUN_DIR/checkpoint.h5               state + contact history, written atomically
    RUN_DIR/snapshots/snap_000000.h5    one file per output time, written atomically
    RUN_DIR/log.txt                     one line per event

Every snapshot holds all particles (flowing and base) in the same order (``ids`` = 0..N-1,
the order :func:`dem.build` made them), positions wrapped into the box, and the contact
list: for each touching pair ``(i, j)`` the total force on ``i`` from ``j`` and the
separation vector ``r_i - r_j`` with the periodic image resolved. A contact with the flat
wall has ``j = -1`` and branch ``r_i - c`` where ``c`` is the contact point on the wall.
"""

from __future__ import annotations

import glob
import os
import re
from dataclasses import dataclass

import numpy as np

from ._io import atomic_write_h5

__all__ = ["Snapshot", "Run", "open_run", "read_snapshots", "write_snapshot", "snapshot_path",
           "SPECIES_SMALL", "SPECIES_LARGE", "SPECIES_BASE"]

SPECIES_SMALL, SPECIES_LARGE, SPECIES_BASE = 0, 1, 2
_FORMAT = "segcal-dem-snapshot-1"


@dataclass(frozen=True)
class Snapshot:
    """All particles and contacts at one output time (paper units: d_s, sqrt(d_s/g), m_s).

    Attributes
    ----------
    t : float
        Time [sqrt(d_s/g)].
    step : int
        Time step number.
    positions, velocities, angular_velocities : ndarray (N, 3)
        Positions wrapped into [0, L) x [0, W) x R, velocities, angular velocities.
    diameters : ndarray (N,)
    species : ndarray (N,) int8
        0 small flowing, 1 large flowing, 2 fixed base.
    small, fixed : ndarray (N,) bool
        Small-particle mask (flowing small particles; base spheres are not counted) and the
        fixed (base, infinite-mass) mask.
    box_length, box_width, inclination : float
        Periodic lengths in x and y [d_s]; inclination [degrees].
    wall_z : float
        Height of the flat wall, NaN if none.
    contact_i, contact_j : ndarray (M,) int64
        Touching pairs, ``i`` flowing; ``j = -1`` is the flat wall.
    contact_force : ndarray (M, 3)
        Total contact force (normal + tangential) on ``i`` from ``j`` [m_s g].
    contact_branch : ndarray (M, 3)
        ``r_i - r_j`` with the periodic image resolved (for the wall: ``r_i - c``) [d_s].
    """

    t: float
    step: int
    positions: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray
    diameters: np.ndarray
    species: np.ndarray
    box_length: float
    box_width: float
    inclination: float
    wall_z: float
    contact_i: np.ndarray
    contact_j: np.ndarray
    contact_force: np.ndarray
    contact_branch: np.ndarray

    @property
    def small(self) -> np.ndarray:
        return self.species == SPECIES_SMALL

    @property
    def large(self) -> np.ndarray:
        return self.species == SPECIES_LARGE

    @property
    def fixed(self) -> np.ndarray:
        return self.species == SPECIES_BASE

    @property
    def box(self) -> tuple[float, float, float]:
        """(length, width, inclination [degrees])."""
        return (self.box_length, self.box_width, self.inclination)

    @property
    def masses(self) -> np.ndarray:
        """Masses [m_s]: d^3 (base particles too, though they never move)."""
        return self.diameters ** 3

    @property
    def n(self) -> int:
        return len(self.diameters)


def snapshot_path(run_dir, index: int) -> str:
    return os.path.join(os.fspath(run_dir), "snapshots", f"snap_{index:06d}.h5")


def write_snapshot(path, snap: Snapshot, *, durable=True) -> None:
    """Write one snapshot atomically (HDF5); fsynced unless ``durable`` is False (then the
    caller fsyncs it later: :func:`dem._io.fsync_paths`)."""

    def w(f):
        f.attrs["format"] = _FORMAT
        for key in ("t", "step", "box_length", "box_width", "inclination", "wall_z"):
            f.attrs[key] = getattr(snap, key)
        for key in ("positions", "velocities", "angular_velocities", "diameters", "species",
                    "contact_i", "contact_j", "contact_force", "contact_branch"):
            f.create_dataset(key, data=np.ascontiguousarray(getattr(snap, key)))

    atomic_write_h5(path, w, durable=durable)


def read_snapshot(path) -> Snapshot:
    """Read one snapshot file."""
    import h5py

    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != _FORMAT:
            raise ValueError(f"{path}: not a segcal DEM snapshot")
        kw = {k: f.attrs[k] for k in ("box_length", "box_width", "inclination", "wall_z")}
        kw = {k: float(v) for k, v in kw.items()}
        kw["t"] = float(f.attrs["t"])
        kw["step"] = int(f.attrs["step"])
        for key in ("positions", "velocities", "angular_velocities", "diameters", "species",
                    "contact_i", "contact_j", "contact_force", "contact_branch"):
            kw[key] = f[key][()]
    return Snapshot(**kw)


#: path -> ((st_mtime_ns, st_size, st_ino), t): the times read so far in this process
_TIMES: dict = {}


def snapshot_time(path) -> float:
    """The time of one snapshot file (its ``t`` attribute), remembered for this process while
    the file's modification time, size and inode stay the same (a rewritten file is read
    again). Opening each of a run's 1600 files took ~0.15 s a call, and an analysis with its
    figures asked for a run's times up to four times."""
    st = os.stat(path)
    stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
    hit = _TIMES.get(path)
    if hit is not None and hit[0] == stamp:
        return hit[1]
    import h5py

    with h5py.File(path, "r") as f:
        t = float(f.attrs["t"])
    _TIMES[path] = (stamp, t)
    return t


class Run:
    """A run directory opened for reading: ``.scene``, ``.times``, ``len()``, ``[k]``, iteration."""

    def __init__(self, run_dir):
        self.run_dir = os.fspath(run_dir)
        if not os.path.isdir(self.run_dir):
            raise ValueError(f"run_dir = {self.run_dir!r}: not a directory")
        files = glob.glob(os.path.join(self.run_dir, "snapshots", "snap_*.h5"))
        keyed = []
        for p in files:
            m = re.search(r"snap_(\d+)\.h5$", p)
            if m:
                keyed.append((int(m.group(1)), p))
        self.paths = [p for _, p in sorted(keyed)]
        self._times = None

    @property
    def scene(self):
        from .scene import Scene

        return Scene.from_toml(os.path.join(self.run_dir, "scene.toml"))

    @property
    def times(self) -> np.ndarray:
        """Output times [sqrt(d_s/g)], increasing (:func:`snapshot_time` of each file)."""
        if self._times is None:
            self._times = np.array([snapshot_time(p) for p in self.paths])
        return self._times

    def __len__(self):
        return len(self.paths)

    def __getitem__(self, k) -> Snapshot:
        return read_snapshot(self.paths[k])

    def __iter__(self):
        for p in self.paths:
            yield read_snapshot(p)

    def at(self, t: float) -> Snapshot:
        """The snapshot nearest to time ``t``."""
        if not self.paths:
            raise ValueError(f"{self.run_dir}: no snapshots")
        return self[int(np.argmin(np.abs(self.times - t)))]


def open_run(run_dir) -> Run:
    """Open a run directory for reading (lazy: a snapshot is read when indexed)."""
    return Run(run_dir)


def read_snapshots(run_dir, t_min: float = -np.inf, t_max: float = np.inf) -> list[Snapshot]:
    """All snapshots of a run with ``t_min <= t <= t_max``, in time order."""
    run = Run(run_dir)
    return [run[k] for k, t in enumerate(run.times) if t_min <= t <= t_max]
