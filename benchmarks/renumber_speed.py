#!/usr/bin/env python3
"""What renumbering the flowing particles by height would give a long run.

A long run's flow mixes the particles vertically, so the bottom-up numbering of ``dem.build``
is lost and the threads' chunks of rows interleave in space (docs/dem.md, "Long runs lose the
bottom-up numbering"). This times a checkpoint's DEM as the run left its particles and with
them sorted by height again, the two alternated, the list rebuilt and the tangential springs
reset in both (the same perturbation), and prints particle-steps per second::

    python3 benchmarks/renumber_speed.py CHECKPOINT.h5 [--threads 1 2] [--steps 1000] [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".numba_cache"))

import numpy as np  # noqa: E402

# the per-particle arrays of dem.engine.Engine that a renumbering permutes (the rest are
# recomputed by the rebuild and the priming force pass)
PER_PARTICLE = ("pos", "vel", "omega", "acc", "alpha", "radius", "diameters", "inv_mass", "inv_inertia", "wall_hist")


def rate(checkpoint, threads, steps, by_height):
    """Particle-steps per second of ``steps`` steps from the checkpoint."""
    import dem

    sim = dem.Simulation.from_checkpoint(checkpoint, threads=threads)
    e = sim.engine
    nf = e.n_flow
    if by_height:
        order = np.argsort(e.pos[:nf, 2], kind="stable")
        for name in PER_PARTICLE:
            a = getattr(e, name)
            a[:nf] = a[order]
    e._rebuild(carry=False)
    e._prime()
    sim.step(20)   # warm: compiled code loaded, first rebuilds
    t0 = time.perf_counter()
    sim.step(steps)
    return steps * nf / (time.perf_counter() - t0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", help="a segcal checkpoint.h5 (dem.simulate's run directory)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args(argv)
    if a.steps < 1 or a.repeat < 1 or min(a.threads) < 1:
        raise SystemExit(f"--steps {a.steps}, --repeat {a.repeat}, --threads {a.threads}: each must be >= 1")
    for rep in range(a.repeat):
        for by_height in (False, True):
            for thr in a.threads:
                r = rate(a.checkpoint, thr, a.steps, by_height)
                print(f"repetition {rep + 1}, {'sorted by height' if by_height else 'as the run left them'}, "
                      f"{thr} thread(s): {r:.3g} particle-steps/s", flush=True)


if __name__ == "__main__":
    main()
