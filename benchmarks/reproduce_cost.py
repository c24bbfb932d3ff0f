"""What a `segcal reproduce` preset costs: DEM particle-steps per second on this machine.

Runs a short piece (default t = 20, after a settling of t = 20) of a preset's scene at size
ratios 1.1 and 2.0 on one thread, prints flowing-particle-steps per second, and extrapolates
to the preset's ten runs on W workers (one thread each)::

    python benchmarks/reproduce_cost.py [--preset quick] [--t 20] [--workers 2]

The extrapolation assumes the cost per particle-step is the same at every ratio and along
the run (the settled, flowing state), and nothing else running on the machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".numba_cache"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--t", type=float, default=20.0, help="measured stretch [sqrt(d_s/g)]")
    ap.add_argument("--settle", type=float, default=20.0, help="unmeasured settling first")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)

    import dem
    from compare.presets import get_preset

    preset = get_preset(args.preset)
    rates = []
    for ratio in (1.1, 2.0):
        scene = preset.scene(ratio)
        sim = dem.Simulation(scene, threads=1)
        sim.step(int(round(args.settle / scene.dt)))
        n = int(round(args.t / scene.dt))
        t0 = time.perf_counter()
        sim.step(n)
        el = time.perf_counter() - t0
        rate = n * sim.n_flow / el
        rates.append(rate)
        print(f"{preset.name} ratio {ratio}: {sim.n_flow} flowing + {len(sim.diameters) - sim.n_flow} base, "
              f"dt = {scene.dt:.3g}, {n} steps in {el:.1f} s: {rate:.3g} flowing particle-steps/s (1 thread)")
    rate = min(rates)
    total = sum(preset.scene(r).n_flowing * round(preset.scene(r).time.t_end / preset.scene(r).dt)
                for r in preset.ratios)
    print(f"{preset.name}: {total:.3g} particle-steps for {len(preset.ratios)} runs; at {rate:.3g}/s on "
          f"{args.workers} workers about {total / rate / args.workers / 60:.1f} min of DEM")


if __name__ == "__main__":
    main()
