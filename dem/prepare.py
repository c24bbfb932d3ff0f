"""A well-mixed start whose bulk flow is already steady: t = 0 of a segregation transient.

The paper could not fit S_r and D_r separately because its runs began from a random packing
that first had to fall, settle and accelerate: during that spin-up (of the order of 100
sqrt(d_s/g)) the flow was not the steady flow that eq. (6) assumes, and segregation was
already acting. :func:`prepare_mixed` makes the start the transient fit needs
(docs/transient.md):

1. the overlap-free, well-mixed packing of ``start.kind = "mixed"`` (:func:`dem.build`),
   with the true sizes;
2. run with *segregation suppressed*: every ``every`` steps, in each horizontal layer
   (height ``layer``), the mass-weighted mean vertical velocity of each species is set to
   that of the whole layer, w_i <- w_i - (W_species - W_layer). That removes exactly the
   segregation flux phi (w_s - w) of eq. (6) layer by layer and conserves the momentum of
   every layer; the down-slope and cross-slope motion, the fluctuations, the packing, the
   sizes and the contact law are untouched, so the bulk flow is the mixture's own.
   The relative drift rebuilds within a collision, so the velocity correction alone leaves
   the displacement made between two corrections (measured: the centre-of-mass gap crept
   at about 1/15 of the free rate). With ``correct_positions`` (default) the same is done
   to the displacements since the last correction: in each layer (by the height at the last
   correction) the mass-weighted mean vertical displacement of each species is set to the
   layer's, z_i <- z_i - (dZ_species - dZ_layer); shifts of order 1e-4 d_s (at most 0.015
   measured, in the dilute surface layer), which conserve each layer's centre of mass
   (docs/transient.md: measured before and after). Particles within reach of the base or
   the wall are left out of both corrections (``exclude_base``): corrected, they were driven
   into the hollows of the rough base;
3. continue until the bulk flow is steady: the mean down-slope velocity of the flowing
   particles changes between two consecutive windows of ``window`` by less than
   ``steady_tol`` of itself, twice in a row (or ``max_time`` is reached; then
   ``steady=False`` in the result, not hidden);
4. release: t = 0 is the time of the last correction. From then on nothing is imposed.

Why not the alternatives: label reshuffling needs equal sizes (swapping a small and a large
particle makes overlaps); an equal-size flow grown to the true sizes afterwards starts with
the rheology of the wrong particles and compacts while growing, so its bulk flow is not
steady at release, and segregation acts during the growth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .scene import Scene
from .snapshots import SPECIES_LARGE, SPECIES_SMALL

__all__ = ["PreparedStart", "prepare_mixed", "suppress_segregation", "suppress_displacement",
           "overlaps", "overlap_values"]


@dataclass
class PreparedStart:
    """Result of :func:`prepare_mixed`.

    Attributes
    ----------
    simulation : dem.Simulation
        At the release (continue it with ``simulation.step``); its clock reads ``t_release``.
    t_release : float
        Simulated time of the release [sqrt(d_s/g)]: t = 0 of the transient is this time.
    steady : bool
        Whether the bulk-flow test passed before ``max_time``.
    history : dict of ndarray
        ``t`` and the windowed mean down-slope velocity ``u`` [sqrt(g d_s)], the centres of
        mass of small and large particles ``com_small``, ``com_large`` [d_s] and the largest
        position shift of the window's corrections ``max_shift`` [d_s] (0 without
        ``correct_positions``).
    corrections : int
        Number of velocity corrections applied.
    """

    simulation: object
    t_release: float
    steady: bool
    history: dict = field(default_factory=dict)
    corrections: int = 0


def suppress_segregation(z, w, mass, small, layer):
    """Velocities with no net vertical motion of either species relative to its layer.

    Parameters
    ----------
    z, w, mass : ndarray (n,)
        Heights [d_s], vertical velocities and masses of the flowing particles.
    small : ndarray (n,) bool
        True for small particles.
    layer : float
        Layer height [d_s].

    Returns
    -------
    ndarray (n,)
        w - (W_species(layer) - W(layer)); the momentum of each layer is unchanged.
    """
    k = np.floor((z - z.min()) / layer).astype(np.int64)
    nb = int(k.max()) + 1
    out = w.copy()
    m_all = np.bincount(k, mass, nb)
    p_all = np.bincount(k, mass * w, nb)
    W = np.divide(p_all, m_all, out=np.zeros(nb), where=m_all > 0)
    for sp in (small, ~small):
        m = np.bincount(k[sp], mass[sp], nb)
        p = np.bincount(k[sp], mass[sp] * w[sp], nb)
        Ws = np.divide(p, m, out=np.zeros(nb), where=m > 0)
        out[sp] -= (Ws - W)[k[sp]]
    return out


def suppress_displacement(z, z_prev, mass, small, layer):
    """Heights with no net vertical displacement of either species relative to its layer.

    The displacements ``z - z_prev`` since the last correction, treated as
    :func:`suppress_segregation` treats velocities, the layers taken at ``z_prev``:
    z_i <- z_i - (dZ_species(layer) - dZ(layer)). Each layer's centre of mass is unchanged.
    """
    return z_prev + suppress_segregation(z_prev, z - z_prev, mass, small, layer)


def overlap_values(snapshot, wall_z=None):
    """Overlaps [d_s] of every pair within reach (flowing-flowing, flowing-base; <= 0: apart)
    and, when ``wall_z`` is finite, of every flowing particle with the wall (concatenated)."""
    from scipy.spatial import cKDTree

    pos = np.array(snapshot.positions, dtype=float)
    L, W = snapshot.box_length, snapshot.box_width
    pos[:, 0] %= L
    pos[:, 1] %= W
    r = 0.5 * np.asarray(snapshot.diameters, dtype=float)
    zspan = pos[:, 2].max() - pos[:, 2].min() + 4 * r.max() + 10.0
    shifted = pos.copy()
    shifted[:, 2] -= pos[:, 2].min() - 2 * r.max()
    tree = cKDTree(shifted, boxsize=(L, W, zspan * 2))
    pairs = tree.query_pairs(2 * r.max(), output_type="ndarray")
    flow = ~np.asarray(snapshot.fixed)
    pairs = pairs[flow[pairs[:, 0]] | flow[pairs[:, 1]]]
    d = shifted[pairs[:, 0]] - shifted[pairs[:, 1]]
    d[:, 0] -= L * np.round(d[:, 0] / L)
    d[:, 1] -= W * np.round(d[:, 1] / W)
    ov = r[pairs[:, 0]] + r[pairs[:, 1]] - np.linalg.norm(d, axis=1)
    if wall_z is not None and math.isfinite(wall_z):
        ov = np.concatenate([ov, r[flow] - (pos[flow, 2] - wall_z)])
    return ov


def overlaps(snapshot, wall_z=None):
    """Largest overlap of any pair (and with the wall) in a snapshot [d_s].

    Pairs found with a periodic k-d tree in x and y (flowing-flowing and flowing-base).
    Returns ``(max_overlap, n_pairs_over_1_percent)``.
    """
    ov = overlap_values(snapshot, wall_z)
    return (float(ov.max()) if ov.size else 0.0), int(np.sum(ov > 0.01))


def _near_base(sim, scene, margin=0.05):
    """A function of the flowing positions (nf, 3): True where a particle is within reach
    of a base particle or the wall (centre distance < r_i + r_b + margin)."""
    from scipy.spatial import cKDTree

    nf = sim.n_flow
    L, W = scene.box.length, scene.box.width
    base = np.array(sim.positions[nf:], dtype=float)
    r = 0.5 * np.asarray(sim.diameters, dtype=float)
    r_flow, r_base = r[:nf], r[nf:]
    wall = scene.base.wall_z if scene.base.wall else -math.inf
    if base.size == 0:
        return lambda p: p[:, 2] - r_flow < wall + margin
    zoff = base[:, 2].min() - 10.0
    span = base[:, 2].max() - zoff + 1e3
    base[:, 0] %= L
    base[:, 1] %= W
    base[:, 2] -= zoff
    tree = cKDTree(base, boxsize=(L, W, 2 * span))
    reach = r_flow.max() + r_base.max() + margin

    def near(p):
        q = np.array(p, dtype=float)
        q[:, 0] %= L
        q[:, 1] %= W
        q[:, 2] = np.clip(q[:, 2] - zoff, 0.0, span)
        dist, j = tree.query(q, k=1, distance_upper_bound=reach)
        hit = np.isfinite(dist)
        close = np.zeros(nf, bool)
        close[hit] = dist[hit] < r_flow[hit] + r_base[j[hit]] + margin
        return close | (p[:, 2] - r_flow < wall + margin)

    return near


def _correct_until_steady(sim, scene, max_time, window, steady_tol, every, layer, correct_positions,
                          exclude_base, min_time, progress):
    """prepare_mixed's loop: step, correct, test the bulk flow window by window.
    Returns (steady, history lists, number of corrections)."""
    nf = sim.n_flow
    d = np.asarray(sim.diameters[:nf], dtype=float)
    mass = d ** 3
    small = np.asarray(sim.species[:nf]) == SPECIES_SMALL
    large = np.asarray(sim.species[:nf]) == SPECIES_LARGE
    steps_per_window = max(every, int(round(window / sim.dt / every)) * every)
    hist = {"t": [], "u": [], "com_small": [], "com_large": [], "max_shift": []}
    z_prev = np.array(sim.positions[:nf, 2], dtype=float)
    near_base = _near_base(sim, scene) if exclude_base else None
    corrections, calm = 0, 0
    steady = False
    while True:
        u_sum, n_u, max_shift = 0.0, 0, 0.0
        for _ in range(steps_per_window // every):
            sim.step(every)
            v = sim.velocities
            pos = sim.positions
            z = pos[:nf, 2]
            free = ~near_base(pos[:nf]) if near_base is not None else np.ones(nf, bool)
            zf, sf, mf = z[free], small[free], mass[free]
            v[:nf, 2][free] = suppress_segregation(zf, v[:nf, 2][free], mf, sf, layer)
            if correct_positions:
                znew = suppress_displacement(zf, z_prev[free], mf, sf, layer)
                max_shift = max(max_shift, float(np.max(np.abs(znew - zf))))
                pos[np.flatnonzero(free), 2] = znew
            z_prev = np.array(pos[:nf, 2], dtype=float)
            corrections += 1
            u_sum += float(np.average(v[:nf, 0], weights=mass))
            n_u += 1
        z = sim.positions[:nf, 2]
        hist["t"].append(sim.time)
        hist["u"].append(u_sum / n_u)
        hist["com_small"].append(float(np.average(z[small], weights=mass[small])))
        hist["com_large"].append(float(np.average(z[large], weights=mass[large])) if large.any() else math.nan)
        hist["max_shift"].append(max_shift)
        if progress:
            print(f"prepare: t = {sim.time:8.2f}  u = {hist['u'][-1]:8.4f}  com gap = "
                  f"{hist['com_large'][-1] - hist['com_small'][-1]:+.3f}", flush=True)
        if len(hist["u"]) >= 2:
            u0, u1 = hist["u"][-2], hist["u"][-1]
            calm = calm + 1 if abs(u1 - u0) <= steady_tol * max(abs(u1), 1e-12) else 0
        if calm >= 2 and sim.time >= min_time:
            steady = True
            break
        if sim.time + window > max_time + 1e-9:
            break
    return steady, hist, corrections


def prepare_mixed(scene, *, max_time=300.0, window=10.0, steady_tol=0.02, every=10, layer=1.0,
                  correct_positions=True, exclude_base=True, min_time=None, threads=None,
                  progress=False,
                  simulation=None):
    """Run ``scene`` from its well-mixed packing to a steady bulk flow with segregation off.

    Parameters
    ----------
    scene : dem.Scene
        Its ``start.kind`` must be ``"mixed"`` (overlap-free, well mixed).
    max_time : float
        Longest preparation [sqrt(d_s/g)], > 0.
    window : float
        Averaging window of the steady-flow test [sqrt(d_s/g)], > 0 and <= max_time.
    steady_tol : float
        Relative change of the windowed mean down-slope velocity that counts as steady, in
        (0, 1).
    every : int
        Steps between velocity corrections, >= 1 (10 steps are dt * 10 = t_c / 5: the
        relative vertical velocity never builds up).
    layer : float
        Layer height of the correction [d_s], > 0 (one small diameter).
    correct_positions : bool
        Also remove each species' mean vertical displacement relative to its layer since
        the last correction (default; False: velocities only, the first version).
    exclude_base : bool
        Leave the particles within reach of the base particles or the wall (centre closer
        than the sum of radii + 0.05 d_s) out of both corrections (default). Corrected, a
        large particle sitting in a hollow of the rough base is pushed down with the mean
        upward drift of its species in the basal layer, which it cannot follow: measured at
        ratio 1.25, two large particles were driven into the base over 100 sqrt(d_s/g),
        one to a wall overlap of 0.35 d_s where it stayed wedged (docs/transient.md).
    min_time : float, optional
        Shortest preparation (default ``3 * window``).
    threads : int, optional
        Numba threads.
    progress : bool
        Print one line per window.
    simulation : dem.Simulation, optional
        Continue this one (e.g. an earlier preparation restored from its checkpoint) instead
        of building the scene's packing; ``max_time`` is then on its clock.

    Returns
    -------
    PreparedStart
    """
    from .simulate import Simulation

    if not isinstance(scene, Scene):
        raise ValueError(f"scene: must be a dem.Scene, got {type(scene).__name__}")
    if scene.start.kind != "mixed":
        raise ValueError(f"scene.start.kind = {scene.start.kind!r}: must be 'mixed' (the "
                         "overlap-free well-mixed packing)")
    for name, v in (("max_time", max_time), ("window", window), ("layer", layer)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} = {v!r}: must be a finite number > 0")
    if window > max_time:
        raise ValueError(f"window = {window!r}: must be <= max_time = {max_time!r}")
    if not (isinstance(steady_tol, (int, float)) and 0 < steady_tol < 1):
        raise ValueError(f"steady_tol = {steady_tol!r}: must be in (0, 1)")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every = {every!r}: must be an integer >= 1")
    min_time = 3 * window if min_time is None else float(min_time)

    sim = Simulation(scene, threads=threads) if simulation is None else simulation
    # the corrections follow each particle by its row from one call to the next: hold the rows
    keep = sim.engine.renumber_every
    sim.engine.renumber_every = 0
    try:
        steady, hist, corrections = _correct_until_steady(sim, scene, max_time, window, steady_tol, every, layer,
                                                          correct_positions, exclude_base, min_time, progress)
    finally:
        sim.engine.renumber_every = keep
    return PreparedStart(simulation=sim, t_release=sim.time, steady=steady,
                         history={k: np.array(v) for k, v in hist.items()},
                         corrections=corrections)
