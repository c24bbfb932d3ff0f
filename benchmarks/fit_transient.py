"""Wall time of compare.fit_transient for 20 profiles x 100 points (target: under 60 s).

Synthetic data: eq. (6) solved by continuum.solve at high resolution (nz = 400,
time_tol = 1e-5) from the well-mixed phi0 = 0.5 at S_r = 7.35, D_r = 1 (P_s = 7.35), 20 times
over one segregation time and a half, interpolated onto 100 zhat points, plus noise smoothed
over 2 points (as coarse-graining makes it). Prints the fit, its cost split into solves of
eq. (6) (number, seconds per solve, time steps and Newton sweeps of one solve) and the rest.

    python benchmarks/fit_transient.py [--backend scipy|fipy] [--nz 100] [--time-tol T] [--noise 0.01]

(--time-tol default: the fit's, 1e-6 for scipy, 1e-3 for fipy.)
"""

import argparse
import time

import numpy as np
import xarray as xr
from scipy.ndimage import gaussian_filter1d


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nz", type=int, default=100)
    ap.add_argument("--backend", choices=("scipy", "fipy"), default="scipy")
    ap.add_argument("--time-tol", type=float, default=None)
    ap.add_argument("--noise", type=float, default=0.01)
    ap.add_argument("--profiles", type=int, default=20)
    ap.add_argument("--points", type=int, default=100)
    args = ap.parse_args()
    if args.time_tol is None:
        args.time_tol = 1e-6 if args.backend == "scipy" else 1e-3

    from compare.fit_transient import fit_transient
    from continuum import solve

    S, D, phi0 = 7.35, 1.0, 0.5
    times = np.linspace(0.0, 1.5 / S * 4, args.profiles + 1)  # t0 (initial) + profiles
    truth = solve(S, D, phi0, times, nz=400, time_tol=1e-5)
    z = (np.arange(args.points) + 0.5) / args.points
    clean = np.array([np.interp(z, truth.z.values, r) for r in truth.values])
    rng = np.random.default_rng(0)
    e = np.array([gaussian_filter1d(rng.normal(0, 1, z.size + 40), 2.0, mode="wrap")[20:-20]
                  for _ in times])
    data = xr.DataArray(clean + e / e.std() * args.noise, dims=("t", "z"),
                        coords={"t": times, "z": z}, attrs={"correlation_length": 2.0 / args.points})

    # one solve at the fit's settings, for the time per solve (after one warm-up call)
    solve(S, D, phi0, times[:2], nz=args.nz, time_tol=args.time_tol, backend=args.backend)
    tic = time.perf_counter()
    one = solve(S, D, phi0, times, nz=args.nz, time_tol=args.time_tol, sweep_tol=1e-9,
                backend=args.backend)
    t_one = time.perf_counter() - tic
    tic = time.perf_counter()
    fit = fit_transient(data, phi_initial=phi0, nz=args.nz, time_tol=args.time_tol,
                        backend=args.backend)
    wall = time.perf_counter() - tic
    print(f"data: {times.size - 1} profiles x {z.size} points after t0, noise sd {args.noise}")
    print(fit.summary())
    print(f"errors: S_r {fit.S_r / S - 1:+.2%}, D_r {fit.D_r / D - 1:+.2%}; truth in 95%: "
          f"S_r {fit.ci95_S_r[0] <= S <= fit.ci95_S_r[1]}, D_r {fit.ci95_D_r[0] <= D <= fit.ci95_D_r[1]}")
    print(f"fit wall time {wall:.1f} s (target < 60 s)")
    print(f"  solves of eq. (6): {fit.n_solves} taking {fit.solve_seconds:.1f} s "
          f"({fit.solve_seconds / wall:.0%} of the wall time); by stage {fit.model_settings['stage_solves']}")
    if args.backend == "fipy":
        print(f"  one solve (fipy, nz = {args.nz}, time_tol = {args.time_tol:g}): {t_one:.2f} s, "
              f"{one.attrs['steps']} steps, {one.attrs['sweeps']} Newton sweeps, "
              f"{1e3 * t_one / one.attrs['sweeps']:.1f} ms per sweep")
    else:
        print(f"  one solve (scipy BDF, nz = {args.nz}, rtol = atol = {args.time_tol:g}): "
              f"{1e3 * t_one:.1f} ms, {one.attrs.get('rhs_calls')} right-hand-side calls")
    print(f"  rest (noise model, interpolation, optimiser): {wall - fit.solve_seconds:.1f} s")


if __name__ == "__main__":
    main()
