"""Coverage of compare.fit_transient's 95% intervals over noise seeds (the tests' synthetic data).

The set-up of tests/test_fit_transient.py: eq. (6) at S_r = 7.35, D_r = 1 from phi0 (truth by
continuum.solve, scipy BDF at 1e-10, nz = 400), 5 profiles after the start on 50 points,
noise of sd 0.003 smoothed over 2 points (coarse-graining-like). Two cases: phi0 = 0.5 fitted
from the first (noisy) profile, phi0 = 0.3 from the known well-mixed start. Prints, per case
and backend, the fraction of seeds whose interval covers the truth, the mean and spread of
the errors in standard errors and in percent, the largest error, and the time per fit.

    python benchmarks/fit_transient_coverage.py [--seeds 100] [--backend scipy|fipy] [--nz 48]
"""

import argparse
import math
import time

import numpy as np
import xarray as xr
from scipy.ndimage import gaussian_filter1d

S, D = 7.35, 1.0
TIMES = np.array([0.0, 0.03, 0.08, 0.16, 0.3, 0.55])
Z = np.linspace(0.01, 0.99, 50)
ELL = 2.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--backend", choices=("scipy", "fipy"), default="scipy")
    ap.add_argument("--nz", type=int, default=48)
    ap.add_argument("--sd", type=float, default=0.003)
    args = ap.parse_args()

    from compare.fit_transient import fit_transient
    from continuum import solve

    kw = {"nz": args.nz, "backend": args.backend}
    if args.backend == "fipy":
        kw["time_tol"] = 3e-3
    for phi0, start in ((0.5, None), (0.3, 0.3)):
        tr = solve(S, D, phi0, TIMES, nz=400, time_tol=1e-10, backend="scipy")
        clean = np.array([np.interp(Z, tr.z.values, r) for r in tr.values])
        cover = {"S_r": 0, "D_r": 0, "P_s": 0}
        zs = {"S_r": [], "D_r": []}
        errs = {"S_r": [], "D_r": []}
        tic = time.perf_counter()
        for seed in range(args.seeds):
            rng = np.random.default_rng(1000 + seed)
            e = np.array([gaussian_filter1d(rng.normal(0, 1, Z.size + 40), ELL, mode="wrap")[20:-20]
                          for _ in TIMES])
            data = xr.DataArray(clean + e / e.std() * args.sd, dims=("t", "z"),
                                coords={"t": TIMES, "z": Z},
                                attrs={"correlation_length": ELL * (Z[1] - Z[0])})
            f = fit_transient(data, phi_initial=start, **kw)
            for name, v, ci, truth in (("S_r", f.S_r, f.ci95_S_r, S), ("D_r", f.D_r, f.ci95_D_r, D),
                                       ("P_s", f.peclet, f.ci95_peclet, S / D)):
                cover[name] += ci[0] <= truth <= ci[1]
            for p, name, truth, v in ((0, "S_r", S, f.S_r), (1, "D_r", D, f.D_r)):
                zs[name].append((math.log(v) - math.log(truth)) / math.sqrt(f.covariance_log[p, p]))
                errs[name].append(100 * (v / truth - 1))
        per = (time.perf_counter() - tic) / args.seeds
        how = "from the first profile" if start is None else "well-mixed start given"
        print(f"phi0 = {phi0} ({how}), {args.backend}, nz = {args.nz}, {args.seeds} seeds, "
              f"{per:.2f} s per fit")
        for name in ("S_r", "D_r"):
            z, e = np.array(zs[name]), np.array(errs[name])
            print(f"  {name}: covered {cover[name]}/{args.seeds}; error/se mean {z.mean():+.2f} sd "
                  f"{z.std(ddof=1):.2f}; error mean {e.mean():+.2f}% sd {e.std(ddof=1):.2f}%, "
                  f"largest |error| {np.abs(e).max():.2f}%, within 2%: {np.sum(np.abs(e) < 2)}")
        print(f"  P_s: covered {cover['P_s']}/{args.seeds}")


if __name__ == "__main__":
    main()
