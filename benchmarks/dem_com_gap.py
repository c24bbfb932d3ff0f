#!/usr/bin/env python3
"""Physics check against LAMMPS: the gap between large and small centres of mass (Fig. 3).

The ratio-2 scene of DESIGN.md measured with LAMMPS (the as-run contact law, a 20 x 5 d_s box
of the paper's depth, 1200 small + 150 large): the large-minus-small centre-of-mass gap was
1.3, 3.7, 5.2, 6.2, 7.2, 7.8, 8.2 d_s at t = 90, 200, 300, 400, 500, 600, 700 sqrt(d_s/g) and
about 9.0-9.4 from t = 1000 on. This script runs our DEM on the same scene and prints the gap.

    python3 benchmarks/dem_com_gap.py --t-end 200 [--threads 2] [--out RUN_DIR]
"""

import argparse
import os
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))

LAMMPS_GAP = {90: 1.3, 200: 3.7, 300: 5.2, 400: 6.2, 500: 7.2, 600: 7.8, 700: 8.2, 1000: 9.0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end", type=float, default=200.0)
    ap.add_argument("--every", type=float, default=10.0, help="print interval (10)")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--start", default="mixed", help="mixed | random | segregated")
    a = ap.parse_args(argv)
    import dem

    scene = dem.Scene.paper_as_run(2.0, particles={"n_small": 1200}, box={"length": 20.0},
                                   start={"kind": a.start})
    sim = dem.Simulation(scene, threads=a.threads)
    n = sim.n_flow
    small = sim.species[:n] == dem.snapshots.SPECIES_SMALL
    print(f"{n} flowing ({small.sum()} small), dt = {sim.dt:.4g}; t, gap z_l - z_s [d_s], LAMMPS gap, mean vx")
    t0 = time.perf_counter()
    steps = int(round(a.every / sim.dt))
    while sim.time < a.t_end - 1e-9:
        sim.step(steps)
        z = sim.positions[:n, 2]
        small = sim.species[:n] == dem.snapshots.SPECIES_SMALL   # rows are renumbered by height
        gap = z[~small].mean() - z[small].mean()
        ref = LAMMPS_GAP.get(int(round(sim.time)), "")
        print(f"t = {sim.time:8.2f}  gap = {gap:6.2f}  {ref!s:>5}  vx = {sim.velocities[:n, 0].mean():6.2f}"
              f"   ({n * sim.step_count / (time.perf_counter() - t0):.3g} particle-steps/s)", flush=True)


if __name__ == "__main__":
    main()
