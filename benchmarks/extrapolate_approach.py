"""Can a short run's approach to the steady state be extrapolated? The gap and P_s.

The deep runs' cost is the slow approach at the small size ratios (t ~ 5000 at 1.1). Late in
the approach eq. (6) relaxes in its slowest mode, so every profile should go as
f(t) = f_inf - A exp(-t / tau). For each run directory (its ``profiles.nc``, as `segcal
reproduce` writes it) and each cut T, over t in [50, T], this fits

- the gap between the large and small centres of mass (its own tau), and
- the small and large volume profiles height by height with one common tau (least squares
  over a grid of tau, linear in f_inf and A at each height); eq. (7) is then fitted
  (:func:`compare.fit_profiles`, HAC interval) to the limit profile in place of the cut's
  last quarter,

and prints each, and the raw value of the cut's last quarter, over the run's own final value
(the last quarter of the whole run)::

    python benchmarks/extrapolate_approach.py RUNS_DIR [--cuts 1500 2000 3000 4000]

Results: docs/trade.md ("Extrapolating the approach to the steady state").
"""

from __future__ import annotations

import argparse
import glob
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

T0 = 50.0   # after the slab has landed


def gap_limit(t, gap, cut):
    """(gap_inf, tau) of gap_inf - A exp(-t/tau) fitted over [T0, cut]."""
    import numpy as np
    from scipy.optimize import curve_fit

    m = (t >= T0) & (t <= cut)
    p, _ = curve_fit(lambda t, g, a, tau: g - a * np.exp(-t / tau), t[m], gap[m],
                     p0=(1.1 * gap[m][-1], gap[m][-1], cut / 3), maxfev=20000)
    return p[0], p[2]


def volume_limits(ds, cut, taus=None):
    """(tau, small, large): the limit volume profiles of a + b exp(-t/tau) at every height, one
    tau for all (the one of least squared residual on a log grid, 100 ... 10000)."""
    import numpy as np

    taus = np.geomspace(100.0, 10000.0, 61) if taus is None else taus
    part = ds.sel(t=slice(T0, cut))
    t = part.t.values
    y = np.concatenate([part["volume_small"].values, part["volume_large"].values], axis=1)
    best = None
    for tau in taus:
        a = np.stack([np.ones_like(t), np.exp(-t / tau)], axis=1)
        coef = np.linalg.lstsq(a, y, rcond=None)[0]
        sse = float(np.sum((y - a @ coef) ** 2))
        if best is None or sse < best[0]:
            best = (sse, float(tau), np.clip(coef[0], 0.0, None))
    nz = ds.sizes["z"]
    return best[1], best[2][:nz], best[2][nz:]


def peclet_of_last_quarter(ds, cut, limits=None):
    """P_s of eq. (7) over the last quarter of [0, cut]; with ``limits`` (small, large volume
    profiles) those stand in for the quarter's volumes (flow bounds from its stress, density)."""
    from compare.fit import fit_profiles

    part = ds.sel(t=slice(None, cut))
    t = part.t.values
    q = t >= 0.75 * cut
    if limits is not None:
        part = part.copy()
        for name, limit in zip(("volume_small", "volume_large"), limits):
            v = part[name].values.copy()
            v[q] = limit
            part[name] = (("t", "z"), v)
    return fit_profiles(part, window=(float(t[q][0]), float(t[-1])), n_blocks=1)["f"].peclet


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", help="a folder of run directories (e.g. DIR/runs of segcal reproduce)")
    ap.add_argument("--cuts", type=float, nargs="+", default=[1500.0, 2000.0, 3000.0, 4000.0])
    a = ap.parse_args(argv)

    import xarray as xr

    print("| run | final gap [d_s], P_s | cut | gap raw / final | gap extrapolated / final (tau) "
          "| P_s raw / final | P_s extrapolated / final (tau) |")
    print("|---|---|---|---|---|---|---|")
    for path in sorted(glob.glob(os.path.join(a.runs, "*", "profiles.nc"))):
        ds = xr.open_dataset(path)
        t = ds.t.values
        gap = (ds["com_large"] - ds["com_small"]).values
        end = float(t[-1])
        final_gap = gap[t >= 0.75 * end].mean()
        final_pe = peclet_of_last_quarter(ds, end)
        name = os.path.basename(os.path.dirname(path)).split("-")[0]
        for cut in [c for c in a.cuts if c < end]:
            raw = gap[(t >= 0.75 * cut) & (t <= cut)].mean()
            g, g_tau = gap_limit(t, gap, cut)
            tau, small, large = volume_limits(ds, cut)
            pe_raw = peclet_of_last_quarter(ds, cut)
            pe = peclet_of_last_quarter(ds, cut, (small, large))
            print(f"| {name} | {final_gap:.2f}, {final_pe:.2f} | {cut:g} | {raw / final_gap:.3f} | "
                  f"{g / final_gap:.3f} ({g_tau:.0f}) | {pe_raw / final_pe:.3f} | {pe / final_pe:.3f} ({tau:.0f}) |",
                  flush=True)


if __name__ == "__main__":
    main()
