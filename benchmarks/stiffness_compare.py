"""P_s against the contact duration t_c (the stiffness knob), from sweeps over ``contact.t_c``.

Each directory is a ``segcal sweep`` over ``contact.t_c`` (and ``size_ratio``, optionally
``seed``). Prints, ratio by ratio and t_c by t_c, each run's P_s, their mean and that mean over
the reference t_c's mean (the presets' 0.02 unless ``--reference``), and draws P_s against t_c,
one panel line per size ratio::

    python benchmarks/stiffness_compare.py runs/d18tc-s0 runs/d18tc2 runs/d18tc3 \\
        --out docs/img/stiffness_d18.png

Results: docs/trade.md, "Contact stiffness at ~17.5 d_s".
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import defaultdict

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def _rows(path):
    """(size ratio, t_c, seed, P_s, low, high, velocity) of each steady run of one sweep's
    results.csv (velocity: the flow's mean down-slope speed, results.csv's ``velocity``)."""
    import pandas as pd

    table = pd.read_csv(os.path.join(path, "results.csv"))
    if "contact.t_c" not in table:
        raise SystemExit(f"{path}: results.csv has no contact.t_c column (not a sweep over t_c)")
    out = []
    for row in table.to_dict("records"):
        if str(row.get("status", "ok")) != "ok" and not bool(row.get("steady", False)):
            continue
        out.append((round(float(row["size_ratio"]), 9), float(row["contact.t_c"]), row.get("seed", 0),
                    float(row["peclet"]), float(row["peclet_ci_low"]), float(row["peclet_ci_high"]),
                    float(row["velocity"])))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", help="sweep directories (each with results.csv)")
    ap.add_argument("--reference", type=float, default=0.02, help="t_c the others are divided by")
    ap.add_argument("--out", help="write the plot here (PNG; a PDF beside it)")
    a = ap.parse_args(argv)

    import numpy as np

    runs = defaultdict(list)                       # (ratio, t_c) -> [(seed, P_s, low, high, velocity)]
    for path in a.dirs:
        for ratio, t_c, *run in _rows(path):
            runs[ratio, t_c].append(tuple(run))
    ratios = sorted({r for r, _ in runs})
    print("| d_l/d_s | t_c | runs: P_s [95%] (seed) | mean | over t_c = "
          f"{a.reference:g} | mean velocity [sqrt(g d_s)] |")
    print("|---|---|---|---|---|---|")
    for r in ratios:
        ref = runs.get((r, a.reference))
        ref_mean = np.mean([run[1] for run in ref]) if ref else np.nan
        for t_c in sorted(t for q, t in runs if q == r):
            got = runs[r, t_c]
            mean = np.mean([run[1] for run in got])
            each = ", ".join(f"{p:.2f} [{lo:.2f}, {hi:.2f}] ({s})" for s, p, lo, hi, _ in got)
            speed = np.mean([run[4] for run in got])
            print(f"| {r:g} | {t_c:g} | {each} | {mean:.2f} | {mean / ref_mean:.2f} | {speed:.2f} |")
    if a.out:
        from compare.figures._common import save   # Agg; PNG and PDF at the figures' resolution
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for i, r in enumerate(ratios):
            colour = f"C{i}"
            t_cs = sorted(t for q, t in runs if q == r)
            for t_c in t_cs:
                for _, p, lo, hi, _ in runs[r, t_c]:
                    ax.errorbar(t_c, p, yerr=[[p - lo], [hi - p]], fmt="o", color=colour, alpha=0.5, ms=4,
                                capsize=2)
            ax.plot(t_cs, [np.mean([run[1] for run in runs[r, t]]) for t in t_cs], "-", color=colour,
                    label=f"d_l/d_s = {r:g} (mean)")
        ax.set_xlabel(r"$t_c$ of a small-small collision [$\sqrt{d_s/g}$]  (dt = $t_c$/10)")
        ax.set_ylabel(r"$P_s$ (eq. 7 fit, 95% interval)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        png, pdf = save(fig, os.path.dirname(a.out) or ".", os.path.splitext(os.path.basename(a.out))[0])
        print(f"wrote {png} and {pdf}")


if __name__ == "__main__":
    main()
