#!/usr/bin/env python3
"""What shorter runs would have given: a finished `segcal reproduce` directory's runs cut.

Each run of DIR (``results.json``: its preset and the scene of every run) is analysed as
`segcal reproduce` analyses a run that ends at ``fraction x t_end`` (rounded down to the
run's output interval): the steady test, the window from the steady time to the cut, the
eq. (7) fit, eq. (13) through the ratios steady at the cut. A run cut at T is the run a
shorter t_end would have made, byte for byte (the trajectory up to T does not depend on
t_end: resume gives the same bytes), so no new DEM is needed. Cost of the cut: the
particle-steps left out (the DEM is most of a set's time).

    python benchmarks/cut_runs.py DIR [--fractions 1 0.875 0.75 0.625]

Prints one markdown table: P_s [95%] (steady from) per ratio and fraction, the change
against the full runs, eq. (13), and the particle-steps of the set at each fraction.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".numba_cache"))


def cut_end(scene, fraction):
    """``fraction x t_end`` rounded down to the output interval, as a run end (reproduce's
    ``run_end`` of the shorter scene)."""
    from compare.reproduce import run_end

    every = scene.time.output_interval
    t = math.floor(scene.time.t_end * fraction / every + 1e-9) * every
    return t, run_end(scene.replace(time={"t_end": t}))


def cut_rows(runs, preset, fraction, *, fit_unsteady=False):
    """``[(t_cut, row)]`` of ``runs`` (``[(scene, run_dir, name)]``) each cut at ``fraction``
    of its t_end, analysed as `segcal reproduce` analyses a run of that length; and the
    set's flowing particle-steps to the cuts."""
    from compare.reproduce import analyse_run

    rows, steps = [], 0.0
    for scene, run_dir, name in runs:
        t, until = cut_end(scene, fraction)
        a = analyse_run(run_dir, preset, size_ratio=scene.particles.size_ratio, name=name, until=until,
                        fit_unsteady=fit_unsteady)
        rows.append((t, a.row))
        steps += scene.particles.n_flowing * round(t / scene.dt)
    return rows, steps


def main(argv=None):
    import dem
    from compare.presets import get_preset
    from compare.reproduce import fit_saturation_rows

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", help="a finished segcal reproduce directory")
    ap.add_argument("--fractions", type=float, nargs="+", default=[1.0, 0.875, 0.75, 0.625])
    args = ap.parse_args(argv)
    for f in args.fractions:
        if not 0 < f <= 1:
            ap.error(f"--fractions: each must be in (0, 1], got {f}")
    record = json.loads((Path(args.dir) / "results.json").read_text())
    preset = get_preset(record["preset"])
    runs = [(dem.Scene.from_dict(r["scene"]), r["run_dir"], r["name"]) for r in record["runs"] if r["ok"]]
    runs.sort(key=lambda r: r[0].particles.size_ratio)

    table, steps = {}, {}
    for f in args.fractions:
        table[f], steps[f] = cut_rows(runs, preset, f)
        print(f"# fraction {f:g} done", file=sys.stderr)

    full = {r["size_ratio"]: r["peclet"] for _, r in table[args.fractions[0]]}
    print("| d_l/d_s | " + " | ".join(f"x {f:g}" for f in args.fractions) + " |")
    print("|---|" + "---|" * len(args.fractions))
    for k, (scene, _, _) in enumerate(runs):
        ratio = scene.particles.size_ratio
        cells = []
        for f in args.fractions:
            t, r = table[f][k]
            if not r["fitted"]:
                cells.append(f"t = {t:g}: not steady")
                continue
            change = r["peclet"] / full[ratio] - 1 if math.isfinite(full.get(ratio, math.nan)) else math.nan
            cells.append(f"t = {t:g}: {r['peclet']:.3g} [{r['peclet_ci_low']:.3g}, {r['peclet_ci_high']:.3g}]"
                         f" ({r['steady_time']:.4g}{'' if r['steady'] else ', NOT steady'}) {change:+.1%}")
        print(f"| {ratio:g} | " + " | ".join(cells) + " |")
    sat_cells, step_cells = [], []
    for f in args.fractions:
        sat = fit_saturation_rows([r for _, r in table[f] if r["steady"] and r["fitted"]])
        sat_cells.append(f"{sat['P_max']:.3g}, {sat['k']:.3g}" if sat and "P_max" in sat else "-")
        step_cells.append(f"{steps[f]:.3g} ({steps[f] / steps[args.fractions[0]]:.2f})")
    print("| eq. (13) P_max, k | " + " | ".join(sat_cells) + " |")
    print("| particle-steps | " + " | ".join(step_cells) + " |")


if __name__ == "__main__":
    main()
