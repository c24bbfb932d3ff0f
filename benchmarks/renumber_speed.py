#!/usr/bin/env python3
"""What renumbering the flowing particles by height (dem.simulate.RENUMBER_EVERY) gives a long run.

A long run's flow mixes the particles vertically, so the bottom-up numbering of ``dem.build``
is lost and the threads' chunks of rows interleave in space (docs/dem.md, "Long runs lose the
bottom-up numbering"); the engine renumbers them by height every RENUMBER_EVERY list builds.
This times a checkpoint's DEM with renumbering off (as the checkpoint's rows are: an engine
before 2026.12.18-5 never renumbered) and on (renumbered at the first build, then every
RENUMBER_EVERY), the two alternated, and prints particle-steps per second::

    python3 benchmarks/renumber_speed.py CHECKPOINT.h5 [--threads 1 2] [--steps 1000] [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".numba_cache"))

def rate(checkpoint, threads, steps, renumber):
    """Particle-steps per second of ``steps`` steps from the checkpoint."""
    import dem
    from dem import _kernels as K

    sim = dem.Simulation.from_checkpoint(checkpoint, threads=threads)
    e = sim.engine
    every = e.renumber_every
    e.renumber_every = 1 if renumber else 0
    builds = e.istate[K.I_NBUILDS]
    while e.istate[K.I_NBUILDS] == builds:   # warm (compiled code loaded) up to the next build
        sim.step(10)
    e.renumber_every = every if renumber else 0
    t0 = time.perf_counter()
    sim.step(steps)
    return steps * e.n_flow / (time.perf_counter() - t0), cross_fraction(e)


def cross_fraction(engine, chunks=2):
    """Fraction of the listed flowing pairs whose rows fall in different chunks when the rows
    are split into ``chunks`` equal parts (what the threads' chunks share)."""
    import numpy as np

    i, j = engine.neighbour_pairs()
    flowing = j < engine.n_flow
    size = -(-engine.n_flow // chunks)
    return float(np.mean(i[flowing] // size != j[flowing] // size))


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
        for renumber in (False, True):
            for thr in a.threads:
                r, cross = rate(a.checkpoint, thr, a.steps, renumber)
                print(f"repetition {rep + 1}, {'renumbered' if renumber else 'rows as the checkpoint has them'}, "
                      f"{thr} thread(s): {r:.3g} particle-steps/s ({100 * cross:.0f}% of the flowing pairs "
                      "join the two halves of the rows)", flush=True)


if __name__ == "__main__":
    main()
