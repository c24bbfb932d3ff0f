"""How far apart realisations of one scene land, against their single-run P_s intervals.

    python benchmarks/realisation_scatter.py RUN_DIR ... [--preset quick] [--at-preset-length]

Each run directory (any seeds and size ratios of one preset's scene) is analysed as
``segcal reproduce`` would (the preset's steady test, window and fits; with
``--at-preset-length`` cut at the preset's run length for its ratio, as a fresh run of the
preset would stop). Printed:

- each run's P_s and standard error, and the ratios' realisations combined by
  :func:`compare.realisations.combine_realisations` (mean, spread, widened interval);
- the scatter of the realisations against their own errors, pooled over the ratios (chi^2,
  dof, the Birge ratio: 1 if the single-run intervals were honest about another seed);
- the same test inside each run: its steady window's two halves fitted apart, z = (P_1 - P_2)
  / sqrt(se_1^2 + se_2^2) (``compare.fit.halves_z``, results.csv's ``peclet_halves_z``;
  mean z^2 about 1 if the block intervals are honest in time).
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np


def _analyse(run_dir, preset, at_preset_length):
    import dem
    from compare.reproduce import analyse_run, run_end

    scene = dem.Scene.from_toml(os.path.join(run_dir, "scene.toml"))
    ratio = scene.particles.size_ratio
    until = run_end(preset.scene(ratio).replace(seed=scene.seed)) if at_preset_length else None
    a = analyse_run(run_dir, preset, size_ratio=ratio, name=os.path.basename(run_dir), fit_unsteady=True,
                    until=until)
    return scene, a


def main(argv=None):
    from compare.presets import get_preset
    from compare.realisations import combine_realisations

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run directories")
    ap.add_argument("--preset", default="quick", help="the preset whose analysis (and lengths) apply")
    ap.add_argument("--at-preset-length", action="store_true", help="cut each run at the preset's t_end")
    args = ap.parse_args(argv)
    preset = get_preset(args.preset)
    rows, zs = [], []
    print(f"{'run':<58} {'ratio':>5} {'seed':>4} {'P_s':>7} {'se':>6} {'status':<20} {'halves z':>8}")
    for d in sorted(args.runs):
        scene, a = _analyse(d, preset, args.at_preset_length)
        z = a.row["peclet_halves_z"] if a.row["status"] == "ok" else math.nan
        zs.append(z)
        rows.append({**a.row, "seed": scene.seed})
        r = a.row
        print(f"{r['run'][:58]:<58} {r['size_ratio']:>5.2g} {scene.seed:>4} {r['peclet']:>7.3g} "
              f"{r['peclet_stderr']:>6.2g} {r['status']:<20} {z:>8.2f}", flush=True)
    out, scatter = combine_realisations(rows)
    print("\ncombined (compare.realisations):")
    print(f"{'ratio':>5} {'n':>2} {'mean P_s':>8} {'spread':>7} {'single-run se':>13} {'combined se':>11} {'95%':>16}")
    for r in out:
        single = r["peclet_stderr"] / scatter["peclet"]["factor"]
        print(f"{r['size_ratio']:>5.2g} {r['n_realisations']:>2} {r['peclet']:>8.3g} {r['peclet_spread']:>7.2g} "
              f"{single:>13.2g} {r['peclet_stderr']:>11.2g} [{r['peclet_ci_low']:.3g}, {r['peclet_ci_high']:.3g}]")
    sc = scatter["peclet"]
    print(f"\nbetween realisations: chi^2 {sc['chi2']:.3g} on {sc['dof']} dof, Birge ratio {sc['birge_ratio']:.3g} "
          f"(1: the single-run intervals cover another seed)")
    z = np.array([v for v in zs if np.isfinite(v)])
    if len(z):
        print(f"inside each run, its window's halves: {len(z)} runs, mean z^2 {np.mean(z ** 2):.3g}, mean z "
              f"{np.mean(z):.3g}, |z| > 1.96 in {np.mean(abs(z) > 1.96):.0%} (1, 0, 5% if honest in time)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
