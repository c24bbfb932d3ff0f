"""Running the DEM: a scene's :class:`Simulation`, run directories (:func:`simulate`), and
:func:`simulate_particles` for any explicit particle set.

A run directory (docs/dem.md, "Run directory format") holds ``scene.toml``, snapshots at the
output interval, ``checkpoint.h5`` (state and contact history, written atomically at the
checkpoint interval and at the end) and ``log.txt``. Calling :func:`simulate` again on the same
directory resumes from the checkpoint and ends with the same bytes as an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import os
import time as _time
from dataclasses import dataclass

import numpy as np

from . import _kernels as K
from ._io import atomic_write_h5, fsync_paths
from .build import ParticleSet, build
from .engine import MODEL_CODES, STATE_ARRAYS, Engine
from .scene import Scene
from .snapshots import SPECIES_BASE, Snapshot, snapshot_path, write_snapshot

__all__ = ["Simulation", "simulate", "simulate_particles", "Trajectory", "set_threads"]

_CHECKPOINT_FORMAT = "segcal-dem-checkpoint-1"


def set_threads(threads):
    """Set numba's thread count (``None`` leaves it); returns the count in use."""
    import numba

    if threads is not None:
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ValueError(f"threads = {threads!r}: must be an integer >= 1")
        numba.set_num_threads(min(int(threads), numba.config.NUMBA_NUM_THREADS))
    return numba.get_num_threads()


#: List builds between renumberings of a scene's flowing particles by height (docs/dem.md, "Long
#: runs lose the bottom-up numbering"): the flow mixes them vertically, and with rows unrelated
#: to height the two threads' chunks share 40-50% of the pairs (3% sorted). A renumbering costs
#: about half a list build (3.5 ms against 6.3 ms for 8757 flowing particles, one thread), so at
#: every 16th build (every ~700 steps in the 83.3 x 5 box) it is ~0.5% of the run.
RENUMBER_EVERY = 16


def _engine_for_scene(scene: Scene, parts: ParticleSet, prime=True, threads=None) -> Engine:
    c = scene.contact
    n = len(parts.diameters)
    return Engine(parts.positions, np.zeros((n, 3)), np.zeros((n, 3)), parts.diameters, parts.n_flow,
                  model=c.model, k_n=c.k_n, gamma_n=c.gamma_n, k_t=c.k_t, gamma_t=c.gamma_t, mu=c.mu,
                  dt=scene.dt, box=(scene.box.length, scene.box.width), gravity=scene.box.gravity,
                  wall_z=scene.base.wall_z if scene.base.wall else None, skin=scene.numerics.skin,
                  max_overlap=scene.numerics.max_overlap,
                  lost_z=(scene.base.wall_z - 1.0) if scene.base.wall else -2.0,
                  renumber_every=RENUMBER_EVERY, prime=prime, threads=threads)


#: Coarser than this dt / t_c a Simulation warns: between here and the instability a chute runs
#: silently too fast (measured in docs/extremes.md).
COARSEST_TESTED_DT = 0.1


class Simulation:
    """One scene's DEM in memory.

    Parameters
    ----------
    scene : Scene
    threads : int, optional
        Numba threads (default: numba's; 1 below 1500 flowing particles). Every sum is taken in
        a fixed order: the same thread count gives the same bytes.

    Attributes
    ----------
    time : float
        Simulated time [sqrt(d_s/g)] = step_count * dt.
    positions, velocities, angular_velocities : ndarray (N, 3)
        The live state arrays (flowing particles first, then the base), in row order: the
        flowing particles are renumbered by height every ``RENUMBER_EVERY`` list builds, so a
        row holds different particles over a run (``ids`` says which).
    diameters, species : ndarray (N,)
        In the same row order (new arrays).
    ids : ndarray (N,)
        The particle number (index in :func:`dem.build`'s order) of every row. Snapshots and
        checkpoints are written in particle order, so a particle keeps its index in them.
    last_call : dict or None
        Set by :func:`simulate`: the ``steps`` its last call ran and their wall ``seconds``.
    """

    def __init__(self, scene: Scene, *, threads=None, _parts=None, _prime=True):
        if not isinstance(scene, Scene):
            raise ValueError(f"scene: must be a dem.Scene, got {type(scene).__name__}")
        if threads is not None:
            set_threads(threads)
        if scene.time.dt_over_tc > COARSEST_TESTED_DT:
            import warnings

            warnings.warn(
                f"time.dt_over_tc = {scene.time.dt_over_tc:g} is coarser than t_c / 10, the presets' "
                "step: a dense chute goes unstable (TimeStepTooLarge) from 0.21 with the as-run law "
                "and 0.48 with the caption law, and just below that it runs without an error but up "
                "to 83% faster (docs/extremes.md); the caption law at t_c 0.02 was measured sound at "
                "0.125 and 0.2 (docs/trade.md)", stacklevel=2)
        self.scene = scene
        self.parts = build(scene) if _parts is None else _parts   # in particle order
        self.engine = _engine_for_scene(scene, self.parts, prime=_prime, threads=threads)
        self.last_call = None

    # state views
    @property
    def ids(self) -> np.ndarray:
        return self.engine.order()

    @property
    def species(self) -> np.ndarray:
        return self.parts.species[self.engine.order()]

    @property
    def diameters(self) -> np.ndarray:
        return self.engine.diameters

    @property
    def positions(self):
        return self.engine.pos

    @property
    def velocities(self):
        return self.engine.vel

    @property
    def angular_velocities(self):
        return self.engine.omega

    @property
    def n_flow(self) -> int:
        return self.engine.n_flow

    @property
    def step_count(self) -> int:
        return self.engine.step_count

    @property
    def time(self) -> float:
        return self.engine.step_count * self.engine.dt

    @property
    def dt(self) -> float:
        return self.engine.dt

    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps of dt."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n = {n!r}: must be an integer >= 0")
        self.engine.step(int(n))

    def snapshot(self) -> Snapshot:
        """The current state as a :class:`dem.Snapshot` (positions wrapped into the box), in
        particle order (as :func:`dem.build` numbered them), whatever the rows' order."""
        e = self.engine
        ids = e.order()
        ci, cj, cf, cb = e.contacts()
        ci = ids[ci]
        cj = np.where(cj >= 0, ids[np.maximum(cj, 0)], cj)
        turn = (cj >= 0) & (cj < ci)   # each pair once with i < j by particle number (j = -1: the wall)
        ci, cj = np.where(turn, cj, ci), np.where(turn, ci, cj)
        cf = np.where(turn[:, None], -cf, cf)
        cb = np.where(turn[:, None], -cb, cb)
        s = self.scene
        return Snapshot(t=self.time, step=self.step_count, positions=_in_particle_order(e.wrapped_positions(), ids),
                        velocities=_in_particle_order(e.vel, ids),
                        angular_velocities=_in_particle_order(e.omega, ids),
                        diameters=self.parts.diameters.copy(), species=self.parts.species.copy(),
                        box_length=s.box.length, box_width=s.box.width, inclination=s.box.inclination,
                        wall_z=s.base.wall_z if s.base.wall else float("nan"),
                        contact_i=ci, contact_j=cj, contact_force=cf, contact_branch=cb)

    # checkpoints
    def save_checkpoint(self, path) -> None:
        """Write the full state (and contact history) atomically to ``path`` (HDF5)."""
        state = self.engine.state_dict()

        def w(f):
            f.attrs["format"] = _CHECKPOINT_FORMAT
            f.attrs["scene"] = self.scene.to_toml_string()
            # in particle order; the state arrays in row order, with their row -> particle "ids"
            f.create_dataset("diameters", data=self.parts.diameters)
            f.create_dataset("species", data=self.parts.species)
            for k, v in state.items():
                f.create_dataset(k, data=v)

        atomic_write_h5(path, w)

    @classmethod
    def from_checkpoint(cls, path, *, scene: Scene | None = None, threads=None) -> "Simulation":
        """Restore a simulation written by :meth:`save_checkpoint` (the stored scene unless given)."""
        import h5py

        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != _CHECKPOINT_FORMAT:
                raise ValueError(f"{path}: not a segcal DEM checkpoint")
            stored = Scene.from_toml_string(f.attrs["scene"])
            d = {k: f[k][()] for k in f.keys()}
        scene = stored if scene is None else scene
        species = d["species"]
        n_flow = int(np.sum(species != SPECIES_BASE))
        ids = np.concatenate([d.get("ids", np.arange(n_flow)), np.arange(n_flow, len(species))])
        parts = ParticleSet(positions=_in_particle_order(d["pos"], ids), diameters=d["diameters"],
                            species=species, n_flow=n_flow)
        sim = cls(scene, threads=threads, _parts=parts, _prime=False)
        sim.engine.load_state(d)   # the state in row order, with its ids
        sim.engine.vel[...] = d["vel"]
        sim.engine.omega[...] = d["omega"]
        return sim


def _in_particle_order(rows, ids):
    """A copy of the row-ordered array ``rows`` with particle ``ids[r]``'s entry at its number."""
    out = np.empty_like(rows)
    out[ids] = rows
    return out


# ----------------------------------------------------------------------------- run directory
class _Grid:
    """Event k (output or checkpoint) at step round(k * interval / dt): t_end = K * interval is hit."""

    def __init__(self, interval, dt):
        self.interval, self.dt = interval, dt

    def step_of(self, k):
        return int(round(k * self.interval / self.dt))

    def next_after(self, s):
        k = max(0, int(s * self.dt / self.interval) - 1)
        while self.step_of(k) <= s:
            k += 1
        return self.step_of(k)

    def index_at(self, s):
        """k if step s is event k, else None."""
        k = int(round(s * self.dt / self.interval))
        return k if self.step_of(k) == s else None


def _physics(scene: Scene) -> Scene:
    """The scene without the fields a resume may change (end time and output cadence)."""
    return scene.replace(time={"t_end": 0.0})


def _output(run_dir, k, sim, on_snapshot, unsynced):
    """Write snapshot k; its fsync waits in ``unsynced`` for the next checkpoint (:func:`_checkpoint`)."""
    snap = sim.snapshot()
    path = snapshot_path(run_dir, k)
    write_snapshot(path, snap, durable=False)
    unsynced.append(path)
    if on_snapshot is not None:
        on_snapshot(snap)


def _checkpoint(sim, path, unsynced):
    """The snapshots written since the last checkpoint on disk first, then the checkpoint: a
    checkpoint never stands for snapshots a crash of the machine could have lost."""
    fsync_paths(unsynced)
    unsynced.clear()
    sim.save_checkpoint(path)


def simulate(scene: Scene, run_dir, *, t_end: float | None = None, progress: bool = True,
             threads=None, on_snapshot=None) -> Simulation:
    """Run ``scene`` into ``run_dir``, resuming from its checkpoint if there is one.

    Parameters
    ----------
    scene : Scene
    run_dir : path
        Created if missing. If it holds a checkpoint of the same scene (any t_end), the run
        resumes from it.
    t_end : float, optional
        End time [sqrt(d_s/g)] (default ``scene.time.t_end``); may be later than a previous
        call's. If the run directory's checkpoint is already later, nothing is run: the
        returned Simulation is at the checkpoint's time and ``scene.toml`` keeps its t_end
        (the snapshots up to t_end are those a run stopped there would have written).
    progress : bool
        Show a tqdm bar (simulated time, particle-steps per second, time left).
    threads : int, optional
    on_snapshot : callable, optional
        Called with each :class:`dem.Snapshot` this call writes, after writing it (a resumed
        run's earlier snapshots are not passed again): e.g. to coarse-grain without reading
        the files back (``compare.reproduce.run_task``).

    Returns
    -------
    Simulation at the end time (or later, see ``t_end``), its ``last_call`` the ``steps`` this
    call ran and their wall ``seconds`` (the log's last line).
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene: must be a dem.Scene, got {type(scene).__name__}")
    if t_end is None:
        t_end = scene.time.t_end
    if not (isinstance(t_end, (int, float)) and np.isfinite(t_end) and t_end >= 0):
        raise ValueError(f"t_end = {t_end!r}: must be finite and >= 0")
    scene = scene.replace(time={"t_end": float(t_end)})
    run_dir = os.fspath(run_dir)
    os.makedirs(os.path.join(run_dir, "snapshots"), exist_ok=True)
    ckpt = os.path.join(run_dir, "checkpoint.h5")
    log = _Log(os.path.join(run_dir, "log.txt"))
    dt = scene.dt
    outs = _Grid(scene.time.output_interval, dt)
    cks = _Grid(scene.time.checkpoint_interval, dt)
    end_step = int(round(t_end / dt))
    unsynced = []   # snapshots written, not yet fsynced

    if os.path.exists(ckpt):
        old = Scene.from_toml(os.path.join(run_dir, "scene.toml"))
        if _physics(old) != _physics(scene):
            raise ValueError(f"run_dir = {run_dir!r}: holds a run of a different scene; use a new "
                             "directory (only time.t_end may change on resume)")
        sim = Simulation.from_checkpoint(ckpt, scene=scene, threads=threads)
        log.write(f"resume at step {sim.step_count} (t = {sim.time:.6g}), t_end = {t_end:g}")
        if sim.step_count > end_step:   # already further: scene.toml keeps the t_end the run went to
            log.write(f"the run is already past t_end = {t_end:g}: nothing to do")
            scene = old
    else:
        sim = Simulation(scene, threads=threads)
        log.write(f"start: {sim.n_flow} flowing + {len(sim.diameters) - sim.n_flow} base particles, "
                  f"dt = {dt:.6g}, model = {scene.contact.model}")
        _output(run_dir, 0, sim, on_snapshot, unsynced)
    scene.to_toml(os.path.join(run_dir, "scene.toml"))

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=float(end_step * dt), initial=float(sim.time), unit="t", unit_scale=False,
                   bar_format="{l_bar}{bar}| t = {n:.3g}/{total:.3g} [{elapsed}<{remaining}{postfix}]")
    t0 = _time.perf_counter()
    s0 = sim.step_count
    try:
        while sim.step_count < end_step:
            s = sim.step_count
            nxt = min(end_step, outs.next_after(s), cks.next_after(s),
                      s + max(1, int(2e6 // max(sim.n_flow, 1))))
            sim.step(nxt - s)
            s = sim.step_count
            k = outs.index_at(s)
            if k is not None:
                _output(run_dir, k, sim, on_snapshot, unsynced)
            if cks.index_at(s) is not None and s != end_step:
                _checkpoint(sim, ckpt, unsynced)
            if bar is not None:
                el = _time.perf_counter() - t0
                bar.n = float(sim.time)
                bar.set_postfix_str(f"{(s - s0) * sim.n_flow / max(el, 1e-9):.3g} particle-steps/s", refresh=False)
                bar.refresh()
    finally:
        if bar is not None:
            bar.close()
    if sim.step_count != s0 or not os.path.exists(ckpt):   # (nothing ran: the checkpoint stands)
        _checkpoint(sim, ckpt, unsynced)
    el = _time.perf_counter() - t0
    log.write(f"end at step {sim.step_count} (t = {sim.time:.6g}); {sim.step_count - s0} steps in {el:.3g} s")
    sim.last_call = {"steps": sim.step_count - s0, "seconds": el}
    return sim


class _Log:
    def __init__(self, path):
        self.path = path

    def write(self, line):
        with open(self.path, "a") as f:
            f.write(f"{_time.strftime('%Y-%m-%dT%H:%M:%S')} {line}\n")


# ----------------------------------------------------------------------------- explicit particles
@dataclass(frozen=True)
class Trajectory:
    """Output of :func:`simulate_particles`: arrays of shape (n_times, N, 3) and times (n_times,)."""

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray


def simulate_particles(positions, velocities, diameters, *, contact, t_end, dt=None, every=None,
                       fixed=None, gravity=(0.0, 0.0, 0.0), box=None, wall_z=None,
                       angular_velocities=None, skin=0.1, max_overlap=0.3, threads=None,
                       return_engine=False):
    """Simulate an explicit particle set (free space, or periodic in x and y).

    Parameters
    ----------
    positions, velocities : array_like (N, 3)
        [d_s], [sqrt(g d_s)].
    diameters : array_like (N,)
        [d_s]; masses are d^3.
    contact : dem.Contact
        Contact law (model, r_c and t_c of a small-small pair, ...).
    t_end : float
        End time [sqrt(d_s/g)].
    dt : float, optional
        Time step (default ``contact.t_c / 50``).
    every : int, optional
        Record every ``every`` steps (default: about 100 records).
    fixed : array_like (N,) bool, optional
        Particles of infinite mass that never move.
    gravity : (3,)
        Body acceleration [g].
    box : (L, W), optional
        Periodic lengths in x and y; None is free space.
    wall_z : float, optional
        A flat wall (infinite mass, same contact law) at this height.
    angular_velocities : array_like (N, 3), optional
    return_engine : bool
        Also return the :class:`dem.engine.Engine` (for inspection).

    Returns
    -------
    Trajectory (and the Engine if ``return_engine``); particle order as given.
    """
    from .scene import Contact

    if not isinstance(contact, Contact):
        raise ValueError(f"contact: must be a dem.Contact, got {type(contact).__name__}")
    pos = np.array(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or not np.all(np.isfinite(pos)):
        raise ValueError(f"positions: must be a finite (N, 3) array, got shape {pos.shape}")
    n = len(pos)
    vel = np.array(velocities, dtype=float).reshape(n, 3) if velocities is not None else np.zeros((n, 3))
    om = np.zeros((n, 3)) if angular_velocities is None else np.array(angular_velocities, float).reshape(n, 3)
    d = np.array(diameters, dtype=float).reshape(n)
    if not np.all(d > 0):
        raise ValueError("diameters: must all be > 0")
    fx = np.zeros(n, bool) if fixed is None else np.array(fixed, bool).reshape(n)
    if not (isinstance(t_end, (int, float)) and t_end >= 0):
        raise ValueError(f"t_end = {t_end!r}: must be >= 0")
    dt = contact.t_c / 50.0 if dt is None else float(dt)
    if not dt > 0:
        raise ValueError(f"dt = {dt!r}: must be > 0")
    n_steps = int(round(t_end / dt))
    if every is None:
        every = max(1, n_steps // 100)
    if threads is not None:
        set_threads(threads)
    # flowing first, fixed after
    order = np.concatenate([np.flatnonzero(~fx), np.flatnonzero(fx)])
    inv = np.argsort(order)
    offset = np.zeros(3)
    if box is None:
        span = np.ptp(pos[:, :2], axis=0) if n else np.zeros(2)
        size = float(max(200.0, 10 * span.max() + 10 * d.max()))
        L = W = size
        offset[:2] = 0.5 * size - pos[:, :2].mean(axis=0)
    else:
        L, W = (float(box[0]), float(box[1]))
        if min(L, W) < 2 * (d.max() + skin):
            raise ValueError(f"box = {box!r}: both lengths must be >= {2 * (d.max() + skin):g}")
    e = Engine((pos + offset)[order], vel[order], om[order], d[order], int((~fx).sum()), model=contact.model,
               k_n=contact.k_n, gamma_n=contact.gamma_n, k_t=contact.k_t, gamma_t=contact.gamma_t,
               mu=contact.mu, dt=dt, box=(L, W), gravity=tuple(float(g) for g in gravity), wall_z=wall_z,
               skin=skin, max_overlap=max_overlap, lost_z=-1e300, threads=threads)
    ts, ps, vs, ws = [], [], [], []

    def rec():
        ts.append(e.step_count * dt)
        p = e.pos - offset if box is not None else e.pos - offset
        ps.append(p[inv].copy())
        vs.append(e.vel[inv].copy())
        ws.append(e.omega[inv].copy())

    rec()
    done = 0
    while done < n_steps:
        k = min(every, n_steps - done)
        e.step(k)
        done += k
        rec()
    traj = Trajectory(t=np.array(ts), positions=np.array(ps), velocities=np.array(vs),
                      angular_velocities=np.array(ws))
    return (traj, e) if return_engine else traj
