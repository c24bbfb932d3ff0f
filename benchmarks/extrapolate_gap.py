"""Can a short run's approach to the steady state be extrapolated? The centre-of-mass gap.

The deep runs' cost is the slow approach at the small size ratios (t ~ 5000 at 1.1). Late
in the approach, eq. (6) relaxes in its slowest mode, so the gap between the large and small
centres of mass should go as gap(t) = gap_inf - A exp(-t / tau). For each run directory
(its ``profiles.nc``, as `segcal reproduce` writes it) this fits that over t in [50, T] for
cuts T, and prints gap_inf and the raw gap over the cut's last quarter, each over the run's
own final gap (its last quarter)::

    python benchmarks/extrapolate_gap.py RUNS_DIR [--cuts 1000 2000 3000 4000]

A gap, not P_s: near saturation (P_s 5-7) P_s moves much more than the gap, so this says how
far the approach can be extrapolated, not that P_s can. Results: docs/trade.md.
"""

from __future__ import annotations

import argparse
import glob
import os


def approach(t, gap, cut, t0=50.0):
    """(gap_inf, tau) of gap_inf - A exp(-t/tau) fitted over [t0, cut]."""
    import numpy as np
    from scipy.optimize import curve_fit

    m = (t >= t0) & (t <= cut)
    p, _ = curve_fit(lambda t, g, a, tau: g - a * np.exp(-t / tau), t[m], gap[m],
                     p0=(1.1 * gap[m][-1], gap[m][-1], cut / 3), maxfev=20000)
    return p[0], p[2]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", help="a folder of run directories (e.g. DIR/runs of segcal reproduce)")
    ap.add_argument("--cuts", type=float, nargs="+", default=[1000.0, 1500.0, 2000.0, 3000.0, 4000.0])
    a = ap.parse_args(argv)

    import xarray as xr

    print("| run | final gap [d_s] | cut | raw / final | extrapolated / final | tau |")
    print("|---|---|---|---|---|---|")
    for run in sorted(glob.glob(os.path.join(a.runs, "*", "profiles.nc"))):
        ds = xr.open_dataset(run)
        t = ds.t.values
        gap = (ds["com_large"] - ds["com_small"]).values
        final = gap[t >= 0.75 * t[-1]].mean()
        name = os.path.basename(os.path.dirname(run)).split("-")[0]
        for cut in [c for c in a.cuts if c < t[-1]]:
            raw = gap[(t > 0.75 * cut) & (t <= cut)].mean()
            g, tau = approach(t, gap, cut)
            print(f"| {name} | {final:.2f} | {cut:g} | {raw / final:.3f} | {g / final:.3f} | {tau:.0f} |")


if __name__ == "__main__":
    main()
