"""Initial particles of a scene: the rough base and the flowing particles' packing.

Base (section 5 of the paper): fixed spheres of diameter ``base.diameter`` with centres on
z = 0, added at random positions without overlap (random sequential addition, periodic in x
and y) until ``base.max_misses`` attempts in a row fail; a flat wall lies below at
``base.wall_z``.

Flowing particles start in a slab above the base at solid fraction ``start.solid_fraction``:

- ``random``: independent uniform positions, no overlap check (the paper); the overlaps are
  then pushed apart geometrically (:func:`dem._kernels.relax_overlaps`) so the run does not
  start with an 'explosion' whose overlaps our dt check would refuse.
- ``mixed``: random sequential insertion without overlap; the species of each next particle
  drawn in proportion to how many of each are left (well mixed). If a late large particle
  finds no room, the insertion starts again with all large particles first (each still
  uniform over the whole slab), as the LAMMPS reference scene (gen_init.py) does.
- ``segregated``: the same, all small particles in the lower part of the slab, large above.
- ``profile``: the same, each species inserted into layers of the slab (about one large
  diameter thick) in the numbers that make the small particles' volume fraction follow the
  steady profile of eq. (7) at ``start.peclet``, with zhat the height in the slab.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .snapshots import SPECIES_BASE, SPECIES_LARGE, SPECIES_SMALL

__all__ = ["ParticleSet", "build", "random_base"]


@dataclass(frozen=True)
class ParticleSet:
    """Particles of a scene, flowing first then fixed base.

    Attributes
    ----------
    positions : ndarray (N, 3)  [d_s]
    diameters : ndarray (N,)    [d_s]
    species : ndarray (N,) int8 (0 small, 1 large, 2 base)
    n_flow : int
    """

    positions: np.ndarray
    diameters: np.ndarray
    species: np.ndarray
    n_flow: int

    @property
    def fixed(self) -> np.ndarray:
        return self.species == SPECIES_BASE


class _Grid:
    """Periodic (x, y) cell grid for overlap checks while inserting."""

    def __init__(self, L, W, cell):
        self.L, self.W = L, W
        self.nx = max(1, int(L // cell))
        self.ny = max(1, int(W // cell))
        self.cx, self.cy, self.cz = L / self.nx, W / self.ny, cell
        self.cells: dict = {}
        self.pos: list = []
        self.rad: list = []

    def _key(self, x, y, z):
        return (int(x // self.cx) % self.nx, int(y // self.cy) % self.ny, int(math.floor(z / self.cz)))

    def overlaps(self, x, y, z, r):
        i, j, k = self._key(x, y, z)
        seen = set()
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for dk in (-1, 0, 1):
                    c = ((i + di) % self.nx, (j + dj) % self.ny, k + dk)
                    if c in seen:
                        continue
                    seen.add(c)
                    for n in self.cells.get(c, ()):
                        px, py, pz = self.pos[n]
                        dx = x - px
                        dx -= self.L * round(dx / self.L)
                        dy = y - py
                        dy -= self.W * round(dy / self.W)
                        dz = z - pz
                        rr = r + self.rad[n]
                        if dx * dx + dy * dy + dz * dz < rr * rr:
                            return True
        return False

    def add(self, x, y, z, r):
        self.cells.setdefault(self._key(x, y, z), []).append(len(self.pos))
        self.pos.append((x, y, z))
        self.rad.append(r)


def random_base(length, width, diameter, max_misses, rng) -> np.ndarray:
    """Random sequential addition of fixed spheres (centres on z = 0) until ``max_misses`` misses in a row.

    Returns the (n_base, 3) centres.
    """
    grid = _Grid(length, width, diameter)
    r = 0.5 * diameter
    misses = 0
    while misses < max_misses:
        x, y = rng.uniform(0, length), rng.uniform(0, width)
        if grid.overlaps(x, y, 0.0, r):
            misses += 1
        else:
            grid.add(x, y, 0.0, r)
            misses = 0
    return np.array(grid.pos, dtype=float).reshape(-1, 3)


def _insert(order, base, scene, rng, tries=200000):
    """Random sequential insertion without overlap in ``order``; None if a particle found no room."""
    L, W = scene.box.length, scene.box.width
    dl = scene.particles.size_ratio
    n_all = len(order)
    pos = np.empty((n_all, 3))
    diam = np.empty(n_all)
    spec = np.empty(n_all, np.int8)
    grid = _Grid(L, W, max(dl, 1.0, scene.base.diameter))
    for b in base:
        grid.add(b[0], b[1], b[2], 0.5 * scene.base.diameter)
    for n, (sp, lo, hi) in enumerate(order):
        d = dl if sp else 1.0
        r = 0.5 * d
        for _ in range(tries):
            x, y, z = rng.uniform(0, L), rng.uniform(0, W), rng.uniform(lo, hi)
            if not grid.overlaps(x, y, z, r):
                break
        else:
            return None
        grid.add(x, y, z, r)
        pos[n] = (x, y, z)
        diam[n] = d
        spec[n] = SPECIES_LARGE if sp else SPECIES_SMALL
    return pos, diam, spec


def steady_fraction(z, phi0, peclet):
    """Eq. (7): the steady small-particle volume fraction at scaled height ``z`` in [0, 1].

    The logistic form of ``continuum.steady_profile`` (dem does not import continuum; a test
    checks that the two agree).
    """
    z = np.asarray(z, dtype=float)
    if peclet == 0.0:
        return np.full_like(z, phi0)
    # log(A / B) with A = 1 - e^{-phi0 P}, B = 1 - e^{-(1 - phi0) P}, without overflow
    log_ratio = np.log(-np.expm1(-phi0 * peclet)) - np.log(-np.expm1(-(1.0 - phi0) * peclet))
    arg = (phi0 - z) * peclet + log_ratio
    return 0.5 * (1.0 + np.tanh(0.5 * arg))


def _largest_remainder(total, weights):
    """Integers summing to ``total``, in proportion to ``weights``."""
    exact = total * weights / weights.sum()
    counts = np.floor(exact).astype(int)
    counts[np.argsort(counts - exact, kind="stable")[: total - counts.sum()]] += 1
    return counts


def _profile_order(ns, nl, phi0, peclet, z0, height, n_layers, rng):
    """Insertion order of the ``profile`` start: (species, z_low, z_high) per particle.

    Layer k of the slab (zhat in [k, k + 1] / n_layers) gets the share of each species'
    volume that eq. (7)'s layer mean of phi gives it; the layers hold equal volumes since
    eq. (7) averages to phi0. Entries are shuffled so neither species is inserted first.
    """
    edges = np.linspace(0.0, 1.0, n_layers + 1)
    sub = 64  # midpoint rule per layer: the profile is resolved where P_s <~ 64 n_layers
    zm = (edges[:-1, None] + (np.arange(sub) + 0.5)[None, :] / (sub * n_layers))
    phi_layer = steady_fraction(zm, phi0, peclet).mean(axis=1)
    n_small = _largest_remainder(ns, phi_layer)
    n_large = _largest_remainder(nl, 1.0 - phi_layer)
    lows, highs = z0 + height * edges[:-1], z0 + height * edges[1:]
    order = [(sp, lows[k], highs[k]) for sp, counts in ((0, n_small), (1, n_large))
             for k in range(n_layers) for _ in range(counts[k])]
    return [order[i] for i in rng.permutation(len(order))]


def build(scene) -> ParticleSet:
    """The initial particles of ``scene`` (deterministic in ``scene.seed``)."""
    rng = np.random.default_rng(scene.seed)
    L, W = scene.box.length, scene.box.width
    p = scene.particles
    ds, dl = 1.0, p.size_ratio
    ns, nl = p.n_small, p.n_large
    if scene.base.kind == "random":
        base = random_base(L, W, scene.base.diameter, scene.base.max_misses, rng)
        floor = 0.5 * scene.base.diameter
    else:
        base = np.zeros((0, 3))
        floor = scene.base.wall_z
    z0 = floor + 0.5 * dl + 0.05
    vs = math.pi / 6.0
    v_small, v_large = ns * vs * ds ** 3, nl * vs * dl ** 3
    phi = scene.start.solid_fraction
    height = (v_small + v_large) / (L * W * phi)
    kind = scene.start.kind

    if kind == "segregated":
        h_s = v_small / (L * W * phi)
        order = [(0, z0, z0 + h_s)] * ns + [(1, z0 + h_s, z0 + height)] * nl
    elif kind == "profile":
        order = _profile_order(ns, nl, v_small / (v_small + v_large), scene.start.peclet,
                               z0, height, max(1, int(height // dl)), rng)
    else:
        order = []
        ns_left, nl_left = ns, nl
        while ns_left + nl_left > 0:
            large = rng.uniform(0, ns_left + nl_left) < nl_left
            order.append((1 if large else 0, z0, z0 + height))
            if large:
                nl_left -= 1
            else:
                ns_left -= 1

    if kind == "random":
        pos = np.empty((ns + nl, 3))
        diam = np.empty(ns + nl)
        spec = np.empty(ns + nl, np.int8)
        for n, (sp, lo, hi) in enumerate(order):
            pos[n] = (rng.uniform(0, L), rng.uniform(0, W), rng.uniform(lo, hi))
            diam[n] = dl if sp else ds
            spec[n] = SPECIES_LARGE if sp else SPECIES_SMALL
    else:
        got = _insert(order, base, scene, rng, tries=20000)
        if got is None:
            # a late large particle found no room: insert all large ones first (positions are
            # uniform in their slab either way, so the mixture stays well mixed), as the LAMMPS
            # reference scene (gen_init.py) does
            order = [o for o in order if o[0] == 1] + [o for o in order if o[0] == 0]
            got = _insert(order, base, scene, np.random.default_rng([scene.seed, 1]))
        if got is None:
            raise ValueError(f"start.solid_fraction = {phi!r}: too dense to insert the particles "
                             "without overlap; lower it (0.3 works)")
        pos, diam, spec = got

    positions = np.concatenate([pos, base])
    diameters = np.concatenate([diam, np.full(len(base), scene.base.diameter)])
    species = np.concatenate([spec, np.full(len(base), SPECIES_BASE, np.int8)])
    if kind == "random":
        from . import _kernels as K

        radius = 0.5 * diameters
        used = K.relax_overlaps(positions, radius, ns + nl, len(positions), L, W,
                                scene.base.wall, scene.base.wall_z, 0.02, 20000)
        if used < 0:
            raise ValueError(f"start.solid_fraction = {phi!r}: random start overlaps could not be "
                             "relaxed; lower it")
    # number the flowing particles from the bottom up: a chute keeps its height order for a long
    # time, so index ranges are layers, the threads' chunks of rows work on their own layers
    # (2 threads: 1.5-1.7x instead of 1.3x on random order) and neighbours sit close in memory
    up = np.argsort(positions[: ns + nl, 2], kind="stable")
    for a in (positions, diameters, species):
        a[: ns + nl] = a[up]
    return ParticleSet(positions=positions, diameters=diameters, species=species, n_flow=ns + nl)
