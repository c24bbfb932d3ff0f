"""The steady test's two drift tolerances on synthetic deep-flow series: how often each calls
a still run steady, and how often a creeping one (docs/trade.md, "The steady test's tolerance
in P_s terms").

A flow 22 d_s deep (the paper's), centres of mass 9 d_s apart (ratio 2: P_s ~ 8 by eq. 7),
t = 0 .. 3000 every 10 (the paper-depth preset's output), AR(1) noise on each centre. The
default tolerance is 10 % of the gap (0.9 d_s); ``compare.steady.peclet_tolerance`` gives the
centre-of-mass shift of 10 % or 20 % in P_s (~0.16, 0.32 d_s). Each centre creeps outwards by 0.3 or 0.6
d_s over the run (P_s 8.0 -> 9.9 or 13.4 by its end). Prints the fraction called steady for
each noise level, creep and tolerance.

    python benchmarks/steady_tolerance.py [--runs 30]
"""

import argparse

import numpy as np

DEPTH, GAP = 22.0, 9.0
T = np.arange(0.0, 3000.0, 10.0)
#: (sd [d_s], correlation time [outputs]): the 10 x 5 d_s box measures 0.1-0.15 d_s; a box
#: N times larger has ~1/sqrt(N) of it (0.035 d_s: the 83.3 x 5 box)
NOISES = ((0.15, 10), (0.1, 5), (0.05, 5), (0.035, 5))
CREEPS = (0.0, 0.3, 0.6)   # d_s per centre over the run


def ar1(rng, n, sd, tau):
    a = np.exp(-1.0 / tau)
    w = rng.normal(0.0, 1.0, n)
    e = np.empty(n)
    e[0] = w[0]
    for i in range(1, n):
        e[i] = a * e[i - 1] + np.sqrt(1.0 - a * a) * w[i]
    return sd * e


def series(rng, creep, sd, tau):
    drift = creep * T / T[-1]
    return {"small": DEPTH / 2 - GAP / 2 - drift + ar1(rng, T.size, sd, tau),
            "large": DEPTH / 2 + GAP / 2 + drift + ar1(rng, T.size, sd, tau)}


def main(argv=None):
    from compare.steady import peclet_tolerance, steady_state

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30, help="realisations per cell (default 30)")
    args = ap.parse_args(argv)
    tol, peclet = peclet_tolerance(GAP, DEPTH)
    tol2 = peclet_tolerance(GAP, DEPTH, rel_peclet=0.2)[0]
    print(f"depth {DEPTH} d_s, gap {GAP} d_s: P_s {peclet:.2f}; tolerance: default {0.1 * GAP:.2f} d_s "
          f"(10% of the gap), P_s terms {tol:.3f} d_s (10% of P_s), {tol2:.3f} d_s (20%)")
    for creep in CREEPS[1:]:
        print(f"creep {creep} d_s per centre: P_s {peclet:.2f} -> {peclet_tolerance(GAP + 2 * creep, DEPTH)[1]:.2f} "
              f"over the run")
    print(f"{'noise sd':>9} {'tau':>4} {'creep':>6} {'default':>8} {'P_s 10%':>8} {'P_s 20%':>8}   (fraction "
          f"called steady, {args.runs} runs)")
    rng = np.random.default_rng(2026)
    for sd, tau in NOISES:
        for creep in CREEPS:
            runs = [series(rng, creep, sd, tau) for _ in range(args.runs)]
            plain = np.mean([steady_state(T, y).steady for y in runs])
            strict = np.mean([steady_state(T, y, tolerance=tol).steady for y in runs])
            loose = np.mean([steady_state(T, y, tolerance=tol2).steady for y in runs])
            print(f"{sd:9.3f} {tau:4d} {creep:6.2f} {plain:8.2f} {strict:8.2f} {loose:8.2f}")


if __name__ == "__main__":
    main()
