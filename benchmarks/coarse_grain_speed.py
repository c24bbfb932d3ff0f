"""Speed of the coarse-graining (eqs. 3-5): ``dem.coarse_grain`` and ``dem.profiles_from_snapshots``
against a numpy peer (the band-matrix sums the toolkit used before its Numba kernels), side by
side in one run, with the largest difference between them.

The particle set is a snapshot of a run directory (``--run``; default a synthetic bed like a
``depth14-box20`` ratio-1.1 run: 1464 particles in a 20 x 5 d_s box, 16 d_s deep, ~1500
contacts), coarse-grained ``--repeat`` times on the preset's grid (dz 0.1, width 0.5)::

    python benchmarks/coarse_grain_speed.py [--run RUN_DIR] [--repeat 50]

Prints ms per snapshot for each and their ratio. Results: docs/profiles.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".numba_cache"))

import numpy as np  # noqa: E402
from scipy.special import ndtr  # noqa: E402

CUT = 8.0   # widths, as dem.coarse_grain


def _band(z, src, width):
    lo = np.searchsorted(z, src - CUT * width, side="left")
    hi = np.searchsorted(z, src + CUT * width, side="right")
    m = int((hi - lo).max()) if src.size else 0
    idx = lo[:, None] + np.arange(m)[None, :]
    valid = idx < hi[:, None]
    return np.where(valid, idx, 0), valid, hi


def numpy_gaussian_sums(z, src, weights, width):
    """The peer: Gaussians on a band matrix, one bincount per column."""
    idx, valid, _ = _band(z, src, width)
    g = np.where(valid, np.exp(-0.5 * ((z[idx] - src[:, None]) / width) ** 2) / (np.sqrt(2 * np.pi) * width), 0.0)
    return np.stack([np.bincount(idx.ravel(), weights=(g * weights[:, c, None]).ravel(), minlength=z.size)
                     for c in range(weights.shape[1])], axis=1)


def numpy_cdf_sums(z, src, weights, width):
    idx, valid, hi = _band(z, src, width)
    v = np.where(valid, ndtr((z[idx] - src[:, None]) / width), 0.0)
    out = []
    for c in range(weights.shape[1]):
        above = np.bincount(hi, weights=weights[:, c], minlength=z.size + 1)
        inside = np.bincount(idx.ravel(), weights=(v * weights[:, c, None]).ravel(), minlength=z.size)
        out.append(inside + np.cumsum(above)[: z.size])
    return np.stack(out, axis=1)


def synthetic_snapshot(seed=0, n=1464, length=20.0, width=5.0, depth=16.0, n_contacts=1500):
    import dem

    rng = np.random.default_rng(seed)
    small = rng.random(n) < 0.6
    pos = np.column_stack([rng.uniform(0, length, n), rng.uniform(0, width, n), rng.uniform(0.5, depth, n)])
    i = rng.integers(0, n, n_contacts)
    branch = rng.normal(scale=0.5, size=(n_contacts, 3))
    return dem.Snapshot(t=0.0, step=0, positions=pos, velocities=rng.normal(size=(n, 3)),
                        angular_velocities=np.zeros((n, 3)), diameters=np.where(small, 1.0, 1.1),
                        species=np.where(small, 0, 1).astype(np.int8), box_length=length, box_width=width,
                        inclination=25.0, wall_z=float("nan"), contact_i=i, contact_j=i,
                        contact_force=rng.normal(size=(n_contacts, 3)), contact_branch=branch)


def _time(f, repeat):
    f()   # compile / warm
    t0 = time.perf_counter()
    for _ in range(repeat):
        out = f()
    return (time.perf_counter() - t0) / repeat * 1e3, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", default=None, help="a run directory (its middle snapshot); default synthetic")
    ap.add_argument("--repeat", type=int, default=50)
    args = ap.parse_args(argv)

    import dem
    from dem.coarse_grain import _cdf_sums, _weighted_sums
    from dem.profiles import default_grid

    if args.run:
        run = dem.open_run(args.run)
        snap = run[len(run) // 2]
    else:
        snap = synthetic_snapshot()
    z = default_grid([snap])
    zp = snap.positions[:, 2]
    w = 0.5
    rng = np.random.default_rng(1)
    weights = rng.normal(size=(zp.size, 11))   # the 11 columns coarse_grain sums with velocities
    ends = np.concatenate([zp[snap.contact_i] - snap.contact_branch[:, 2], zp[snap.contact_i]])
    forces = np.concatenate([snap.contact_force, -snap.contact_force])
    print(f"{zp.size} particles, {snap.contact_i.size} contacts, {z.size} heights, {args.repeat} repetitions")
    rows = []
    for label, fast, peer in (
            ("Gaussian sums (11 columns)", lambda: _weighted_sums(z, zp, weights, w),
             lambda: numpy_gaussian_sums(z, zp, weights, w)),
            ("CDF sums (3 columns, contact ends)", lambda: _cdf_sums(z, ends, forces, w),
             lambda: numpy_cdf_sums(z, ends, forces, w))):
        t_fast, a = _time(fast, args.repeat)
        t_peer, b = _time(peer, args.repeat)
        diff = float(np.max(np.abs(a - b)) / np.max(np.abs(b)))
        rows.append((label, t_fast, t_peer, diff))
    t_cg, _ = _time(lambda: dem.coarse_grain(
        snap.positions, snap.diameters, snap.small, area=snap.box_length * snap.box_width, z=z, width=w,
        velocities=snap.velocities, fixed=snap.fixed,
        contacts={"i": snap.contact_i, "force": snap.contact_force, "branch": snap.contact_branch}), args.repeat)
    many = [dataclasses.replace(snap, t=float(k)) for k in range(20)]
    t_prof, _ = _time(lambda: dem.profiles_from_snapshots(many), max(1, args.repeat // 10))
    print("| sums | Numba [ms] | numpy peer [ms] | peer / Numba | largest difference (of the largest value) |")
    print("|---|---|---|---|---|")
    for label, t_fast, t_peer, diff in rows:
        print(f"| {label} | {t_fast:.2f} | {t_peer:.2f} | {t_peer / t_fast:.1f}x | {diff:.1e} |")
    print(f"dem.coarse_grain (a Dataset): {t_cg:.2f} ms a snapshot; "
          f"dem.profiles_from_snapshots: {t_prof / len(many):.2f} ms a snapshot (20 at once)")


if __name__ == "__main__":
    main()
