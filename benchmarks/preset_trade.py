"""The presets' cost against their accuracy: end-to-end minutes and P_s over a reference preset's.

Issues 6 and 7 ask for a default preset that finishes ``segcal reproduce`` in 15 minutes on 2
cores with every P_s within 10% of the ``paper`` preset's. This draws where each measured preset
stands against both at once, from two small tables of measured values (committed, each row
naming the docs section it comes from):

- ``docs/data/preset_peclet.csv``: ``preset, seeds, size_ratio, peclet, source``: one row per
  set, or per mean of sets (``seeds`` lists them: the row's weight in the preset's mean);
- ``docs/data/preset_minutes.csv``: ``preset, minutes_low, minutes_high, source``: the
  end-to-end minutes measured on the 2-core machines (their hosts differ 1.5x step for step).

Prints, preset by preset, P_s over the reference's (the weighted mean of its rows, ratio by
ratio; by default the caption's contact law, ``depth18-box20-tc01``'s two seeds carried 1.5x
further, where P_s stopped rising) with the ratios outside the tolerance marked, and draws it
(left: against the size ratio; right: the spread over the ratios against the minutes, log
scale, the reference's own seeds over their mean at its minutes)::

    python benchmarks/preset_trade.py --out docs/img/preset_trade.png

Results: docs/trade.md, "The caption's law carried once more; the presets against it".
"""

from __future__ import annotations

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
DATA = os.path.join(HERE, "..", "docs", "data")


def _weight(seeds) -> int:
    """How many sets a row stands for: the entries of its ``seeds`` list (``"0,1,2"`` -> 3)."""
    return len([s for s in str(seeds).split(",") if s.strip()])


def preset_means(table):
    """``{preset: {size_ratio: P_s}}``: each preset's rows averaged ratio by ratio, weighted by
    the sets each row stands for."""
    out = {}
    for (preset, ratio), rows in table.groupby(["preset", table.size_ratio.round(6)], sort=False):
        w = rows.seeds.map(_weight).astype(float)
        out.setdefault(preset, {})[float(ratio)] = float((rows.peclet * w).sum() / w.sum())
    return out


def over_reference(means, reference):
    """``{preset: {size_ratio: P_s / reference's}}`` at the ratios both have (not the reference)."""
    if reference not in means:
        raise SystemExit(f"--reference {reference!r}: no rows of that preset (have: {', '.join(means)})")
    ref = means[reference]
    return {p: {r: v / ref[r] for r, v in sorted(m.items()) if r in ref}
            for p, m in means.items() if p != reference}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peclet", default=os.path.join(DATA, "preset_peclet.csv"), help="P_s table (CSV)")
    ap.add_argument("--minutes", default=os.path.join(DATA, "preset_minutes.csv"), help="minutes table (CSV)")
    ap.add_argument("--reference", default="depth18-box20-tc01 x1.5",
                    help="the preset the others are divided by (default: the caption's contact law at t_c 0.01, "
                         "depth18-box20-tc01's runs carried 1.5x further, two seeds)")
    ap.add_argument("--tolerance", type=float, default=0.10, help="allowed |P_s / reference - 1| (default 0.10)")
    ap.add_argument("--budget", type=float, default=15.0, help="allowed end-to-end minutes (default 15)")
    ap.add_argument("--out", help="write the plot here (PNG; a PDF beside it)")
    a = ap.parse_args(argv)
    if not 0 < a.tolerance < 1:
        raise SystemExit(f"--tolerance = {a.tolerance}: must be in (0, 1)")

    import numpy as np
    import pandas as pd

    table = pd.read_csv(a.peclet)
    minutes = pd.read_csv(a.minutes).set_index("preset")
    means = preset_means(table)
    q = over_reference(means, a.reference)
    ref_rows = table[table.preset == a.reference]
    print(f"P_s over {a.reference!r} (weighted mean of {len(ref_rows.groupby('seeds'))} row sets), "
          f"tolerance {a.tolerance:.0%}, budget {a.budget:g} min; * outside the tolerance")
    ratios = sorted({r for m in q.values() for r in m})
    print("| preset | minutes | " + " | ".join(f"{r:g}" for r in ratios) + " | range | mean | both? |")
    print("|---" * (len(ratios) + 5) + "|")
    summary = {}
    for p, by in q.items():
        lo, hi = (minutes.loc[p, "minutes_low"], minutes.loc[p, "minutes_high"]) if p in minutes.index \
            else (np.nan, np.nan)
        vals = np.array(list(by.values()))
        outside = np.abs(vals - 1) > a.tolerance
        both = bool(not outside.any() and hi <= a.budget)
        summary[p] = dict(minutes=(lo, hi), min=vals.min(), max=vals.max(), mean=vals.mean(),
                          n_outside=int(outside.sum()), both=both)
        cells = " | ".join(f"{by[r]:.2f}{'*' if abs(by[r] - 1) > a.tolerance else ''}" if r in by else ""
                           for r in ratios)
        span = f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
        print(f"| {p} | {span} | {cells} | {vals.min():.2f}-{vals.max():.2f} | {vals.mean():.2f} | "
              f"{'yes' if both else 'no'} |")
    if a.out:
        _plot(a, q, summary, table, means, minutes)
    return summary


def _plot(a, q, summary, table, means, minutes):
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, ScalarFormatter

    from compare.figures._common import save   # Agg; PNG and PDF at the figures' resolution

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax in (left, right):
        ax.axhspan(1 - a.tolerance, 1 + a.tolerance, color="0.9", zorder=0)
        ax.axhline(1, color="0.5", lw=0.8)
    for i, (p, by) in enumerate(q.items()):
        colour = f"C{i}"
        left.plot(list(by), list(by.values()), "o-", color=colour, ms=4, label=p)
        s = summary[p]
        lo, hi = s["minutes"]
        x = np.sqrt(lo * hi)
        right.errorbar(x, s["mean"], xerr=[[x - lo], [hi - x]], yerr=[[s["mean"] - s["min"]], [s["max"] - s["mean"]]],
                       fmt="o", color=colour, capsize=3, label=p)
    # the reference's own sets over their mean: how far one set of it lands
    ref = table[table.preset == a.reference]
    if a.reference in minutes.index and len(ref.groupby("seeds")) > 1:
        lo, hi = minutes.loc[a.reference, "minutes_low"], minutes.loc[a.reference, "minutes_high"]
        each = [g.peclet.values / np.array([means[a.reference][float(round(r, 6))] for r in g.size_ratio])
                for _, g in ref.groupby("seeds")]
        allq = np.concatenate(each)
        x = np.sqrt(lo * hi)
        right.errorbar(x, 1.0, xerr=[[x - lo], [hi - x]], yerr=[[1 - allq.min()], [allq.max() - 1]], fmt="s",
                       color="k", mfc="white", capsize=3, label=f"{a.reference}: each set / their mean")
    right.axvline(a.budget, color="0.3", ls="--", lw=0.8)
    right.set_xscale("log")
    right.xaxis.set_major_locator(FixedLocator([5, 10, 15, 20, 30, 45, 60, 90]))
    right.xaxis.set_major_formatter(ScalarFormatter())
    right.xaxis.set_minor_locator(NullLocator())
    right.xaxis.set_minor_formatter(NullFormatter())
    right.set_xlabel("end to end on 2 cores [min] (measured; hosts differ 1.5x)")
    right.set_ylabel("mean over the ratios (bar: their range)")
    right.legend(fontsize=7, loc="best")
    left.set_xlabel(r"$d_l/d_s$")
    left.set_ylabel(f"P_s / {a.reference}'s")
    left.legend(fontsize=7, loc="best")
    left.set_title(f"shaded: within {a.tolerance:.0%}", fontsize=9)
    right.set_title(f"target: inside the band at every ratio, left of {a.budget:g} min", fontsize=9)
    fig.tight_layout()
    png, pdf = save(fig, os.path.dirname(a.out) or ".", os.path.splitext(os.path.basename(a.out))[0])
    plt.close(fig)
    print(f"wrote {png} and {pdf}")


if __name__ == "__main__":
    main()
