"""P_s against the size ratio of several complete sets (sweeps or reproductions), side by side.

Each set is a directory with a ``results.csv`` (``segcal reproduce`` or a ``segcal sweep``
over ``size_ratio``). Prints, ratio by ratio, each set's P_s and its ratio to a reference set
(the first unless ``--reference``) and to the paper's eq. (13) curve (P_max 7.35, k 5.21), and
draws them with that curve::

    python benchmarks/depth_compare.py "quick, 10 d_s=runs/quick" "14 d_s, 20 d_s box=runs/d14" \\
        --reference "14 d_s, 20 d_s box" --out docs/img/depth_compare.png

Results: docs/trade.md, "P_s against the depth".
"""

from __future__ import annotations

import argparse
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def _load(path):
    import pandas as pd

    table = pd.read_csv(os.path.join(path, "results.csv"))
    ratio = table["particles.size_ratio"] if "particles.size_ratio" in table else table["size_ratio"]
    out = {}
    for r, row in zip(ratio, table.to_dict("records")):
        ok = str(row.get("status", "ok")) == "ok" or bool(row.get("steady", False))
        out[round(float(r), 9)] = (row["peclet"] if ok else math.nan, row.get("peclet_ci_low", math.nan),
                                   row.get("peclet_ci_high", math.nan))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sets", nargs="+", metavar="LABEL=DIR", help="a set of runs: its label and directory")
    ap.add_argument("--reference", help="label of the set the others are divided by (default: the first)")
    ap.add_argument("--out", help="write the plot here (PNG; a PDF beside it)")
    a = ap.parse_args(argv)

    import numpy as np

    from compare.figures.fig6_peclet import PAPER_FIT, saturation

    sets = {}
    for item in a.sets:
        label, sep, path = item.partition("=")
        if not sep:
            raise SystemExit(f"sets: {item!r} must be LABEL=DIR")
        sets[label] = _load(path)
    ref = a.reference or next(iter(sets))
    if ref not in sets:
        raise SystemExit(f"--reference {ref!r}: not one of {', '.join(map(repr, sets))}")
    ratios = sorted(set().union(*sets.values()))
    others = [s for s in sets if s != ref]
    print("| d_l/d_s | " + " | ".join(sets) + f" | paper's eq. (13) | {', '.join(others)} over {ref} | "
          f"{', '.join(sets)} over eq. (13) |")
    print("|---" * (len(sets) + 4) + "|")
    for r in ratios:
        paper = float(saturation(r, *PAPER_FIT))
        vals = [sets[s].get(r, (math.nan,))[0] for s in sets]
        base = sets[ref].get(r, (math.nan,))[0]
        by_ref = ", ".join(f"{v / base:.2f}" if math.isfinite(v) and math.isfinite(base) else "-"
                           for s, v in zip(sets, vals) if s != ref)
        by_paper = ", ".join(f"{v / paper:.2f}" if math.isfinite(v) else "-" for v in vals)
        print(f"| {r:g} | " + " | ".join(f"{v:.3g}" if math.isfinite(v) else "-" for v in vals)
              + f" | {paper:.3g} | {by_ref} | {by_paper} |")
    if a.out:
        from compare.figures._common import save   # Agg; PNG and PDF at the figures' resolution
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5.6, 3.8))
        x = np.linspace(1.0, 2.05, 200)
        ax.plot(x, saturation(x, *PAPER_FIT), "--", color="0.45", label="paper's eq. (13)")
        for n, (label, data) in enumerate(sets.items()):
            rs = sorted(r for r in data if math.isfinite(data[r][0]))
            p = np.array([data[r][0] for r in rs])
            lo = np.array([data[r][1] for r in rs])
            hi = np.array([data[r][2] for r in rs])
            ax.errorbar(np.array(rs) + 0.006 * (n - len(sets) / 2), p,
                        yerr=np.vstack([np.nan_to_num(p - lo), np.nan_to_num(hi - p)]), fmt="o-", ms=4,
                        capsize=2, lw=1, label=label)
        ax.set_xlabel(r"$d_l / d_s$")
        ax.set_ylabel(r"$P_s$ (eq. 7, full depth)")
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=7)
        fig.tight_layout()
        png, pdf = save(fig, os.path.dirname(a.out) or ".", os.path.splitext(os.path.basename(a.out))[0])
        print(f"wrote {png} and {pdf}")


if __name__ == "__main__":
    main()
