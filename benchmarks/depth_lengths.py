"""How long a run at the paper's depth must be: P_s and the steady time against the run length.

The long runs of ``dem_trade.py`` at the paper's depth (``--base reduced``: the ``depth-22*``
and ``candidate-depth22*`` settings, 600 small particles in 10 x 5 d_s, and the 5 x 5 d_s
box) are cut at t_end = 500, 1000, 1500, ... and analysed as `segcal reproduce` analyses a
run that ends there (steady-state test, averaging window from the steady time to t_end, the
eq. (7) fit; not steady: fitted over the last quarter and flagged). A run cut at T is the run
a shorter t_end would have made: the trajectory up to T does not depend on t_end (resume
gives the same bytes), so no new DEM is needed.

It also draws the gap between the large and small centres of mass against time for those
runs and, where they exist, for the literal ``paper`` preset's runs (``--base paper``: the
83.3 x 5 d_s box, t_c 0.005, dt = t_c/50, random start), which checks that the reduced chute
at the paper's depth follows the paper preset's segregation in time, not only at the end::

    python benchmarks/depth_lengths.py [--out runs/trade] [--img-dir docs/img]

Writes ``OUT/reduced/depth_lengths.csv``, prints the table (markdown), and draws
``depth_lengths_com.png`` and ``depth_lengths_peclet.png`` into ``--img-dir``.
"""

from __future__ import annotations

import argparse
import glob
import itertools
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".numba_cache"))

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
PAPER_FIT = (7.35, 5.21)   # the paper's P_max and k of eq. (13), for reference
#: the table's columns by default (a subset of CUTS)
TABLE_CUTS = (1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 4000.0, 6000.0, 8000.0)
CUTS = (250.0, 500.0, 750.0, 1000.0, 1250.0, 1500.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0, 5000.0, 6000.0, 8000.0,
        10000.0, 12000.0, 16000.0)

#: run groups: label -> glob (or globs) of settings under OUT/reduced (or OUT/paper for the paper preset)
GROUPS = {
    "deep, dt t_c/50": "reduced/depth-22-long*",
    "deep, dt t_c/10": "reduced/candidate-depth22-dt10-long-seed*",
    "deep 1.1, dt t_c/10": "reduced/candidate-depth22-dt10-1.1-*",
    "deep, other ratios, dt t_c/10": "reduced/candidate-depth22-dt10-other-ratios",
    "deep 5 x 5 box, dt t_c/10": "reduced/candidate-depth22-dt10-box5-seed*",
    "deep 40 x 5 box, dt t_c/10": "reduced/candidate-depth22-dt10-box40*",
    "deep 20 x 5 box, dt t_c/10": "reduced/candidate-depth22-dt10-box20-seed*",
    "deep 1.1, 20 x 5 box, dt t_c/10": "reduced/candidate-depth22-dt10-box20-1.1",
    "deep 83.3 x 5 box, dt t_c/10": ("reduced/candidate-depth22-dt10-box83", "reduced/candidate-depth22-dt10-box83-seed*"),
    "deep 1.1, 83.3 x 5 box, dt t_c/10": ("reduced/candidate-depth22-dt10-box83-1.1",
                                          "reduced/candidate-depth22-dt10-box83-1.1-long"),
    "deep, profile start (eq. 7 at 0.6x eq. 13)": "reduced/candidate-depth22-dt10-profile-low*",
    "deep, profile start (eq. 7 at 1.4x eq. 13)": "reduced/candidate-depth22-dt10-profile-high*",
    "deep 1.1, profile start (0.6x, 1.4x eq. 13)": "reduced/candidate-depth22-dt10-profile-1.1*",
    "deep, dt t_c/5": "reduced/candidate-depth22-dt5-seed*",
    "deep 1.1, dt t_c/5": "reduced/candidate-depth22-dt5-1.1-*",
    "paper preset": "paper/base",
    # the two complete `segcal reproduce --preset paper-depth` sets (docs/reproduce.md), where present
    "paper-depth set, engine -3": "../paper-depth",
    "paper-depth set, engine -4": "../paper-depth-e4",
    "paper-depth set at dt t_c/5": "../paper-depth-dt5",
    "paper-depth-box20 set": "../paper-depth-box20",
    # quick's half-depth chute carried past its old run lengths (2026-12-22, seeds 0 and 1)
    "quick chute, long runs": "../quick-long",
    # the same at the trade study's reference step dt = t_c/50 (seeds 0 and 1 at 1.1, 1.5, 2.0)
    "quick chute at dt t_c/50": "../quick-dt50",
}


def _runs(out: Path, groups=None):
    """(group, setting, run_dir, finished, scene) for every run directory of the groups; of runs that
    continue one another (``extends``: the same scene and seed, a later t_end) only the
    longest, which holds the shorter one's trajectory."""
    import dem

    longest = {}
    for group, pattern in GROUPS.items():
        if groups is not None and group not in groups:
            continue
        patterns = (pattern,) if isinstance(pattern, str) else pattern
        for setting in sorted(p for pat in patterns for p in glob.glob(str(out / pat))):
            for run_dir in sorted(glob.glob(os.path.join(setting, "runs", "*"))):
                if not os.path.exists(os.path.join(run_dir, "scene.toml")):
                    continue
                scene = dem.Scene.from_toml(os.path.join(run_dir, "scene.toml"))
                key = (group, scene.replace(time={"t_end": 0.0}))
                n = len(glob.glob(os.path.join(run_dir, "snapshots", "*.h5")))
                if key not in longest or n > longest[key][0]:
                    longest[key] = (n, (group, os.path.basename(setting), run_dir,
                                        os.path.exists(os.path.join(run_dir, "sweep.json")), scene))
    return [v for _, v in longest.values()]


def _profiles(run_dir, finished, preset):
    import dem

    # a finished run has its profiles.nc (the sweep task wrote it); a running one is read as is
    return dem.profiles(run_dir, width=preset.width, dz=preset.dz, save=finished)


def analyse(out: Path, peclet_tolerance=None, groups=None):
    import numpy as np

    from compare.presets import get_preset
    from compare.reproduce import analyse_profiles

    preset = get_preset("paper")   # the analysis settings are the same in every preset
    if peclet_tolerance is not None:   # the steady test's tolerance as a fraction of P_s
        preset = preset.replace(steady={**preset.steady, "peclet_tolerance": peclet_tolerance})
    rows, series = [], []
    for group, setting, run_dir, finished, scene in _runs(out, groups):
        ds = _profiles(run_dir, finished, preset)
        t = ds.t.values
        gap = ds["com_large"].values - ds["com_small"].values
        ratio = float(scene.particles.size_ratio)
        series.append({"group": group, "setting": setting, "ratio": ratio, "t": t, "gap": gap})
        start = scene.start.kind if scene.start.peclet is None else f"eq. 7 at {scene.start.peclet:g}"
        for cut in [c for c in CUTS if c <= t[-1] + 1e-9] or [float(t[-1])]:
            part = ds.sel(t=slice(None, cut))
            a = analyse_profiles(part, preset, size_ratio=ratio, name=setting, fit_unsteady=True).row
            tail = (t >= 0.75 * cut) & (t <= cut)
            rows.append({"group": group, "setting": setting, "size_ratio": ratio, "seed": scene.seed,
                         "start": start,
                         "t_end": cut, "run_end": float(t[-1]), "finished": finished,
                         "peclet": a["peclet"], "peclet_ci_low": a["peclet_ci_low"],
                         "peclet_ci_high": a["peclet_ci_high"], "steady": bool(a["steady"]),
                         "steady_time": a["steady_time"], "status": a["status"],
                         "gap_tail": float(np.mean(gap[tail])),
                         "run_dir": run_dir})
    return rows, series


def table(rows, cuts=TABLE_CUTS) -> str:
    """One line per run of the reduced chute: P_s cut at each t_end (``*``: not steady there),
    the steady time and the mean gap over the last quarter at the last cut (markdown)."""
    by_run = {}
    for r in rows:
        if r["group"] == "paper preset":   # stopped at t < 1000: in the plots only
            continue
        by_run.setdefault((r["group"], r["setting"], r["size_ratio"], r["run_dir"]), []).append(r)
    head = ["d_l/d_s", "runs", "seed", "start"] + [f"to {c:g}" for c in cuts] + ["steady from (last cut)", "gap, last quarter [d_s]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (group, _, ratio, _), rs in sorted(by_run.items(), key=lambda kv: (kv[0][2], kv[0][0], kv[1][0]["seed"], kv[0][3])):
        at = {r["t_end"]: r for r in rs}
        last = max(rs, key=lambda r: r["t_end"])
        cells = [f"{at[c]['peclet']:.3g}" + ("" if at[c]["steady"] else "*") if c in at else "" for c in cuts]
        if not last["finished"] and last["t_end"] >= last["run_end"]:
            cells[-1] = (cells[-1] + " " if cells[-1] else "") + f"(running, at {last['run_end']:g})"
        st = f"{last['steady_time']:.0f}" if last["steady"] else "not steady"
        lines.append(f"| {ratio:g} | {group} | {last['seed']} | {last['start']} | " + " | ".join(cells)
                     + f" | {st} | {last['gap_tail']:.2f} |")
    return "\n".join(lines)


def _grid(plt, n, cols=5):
    """A figure of n panels, at most ``cols`` a row; the unused panels hidden."""
    rows = -(-n // cols)
    c = min(n, cols)
    fig, axes = plt.subplots(rows, c, figsize=(3.2 * c, 3.0 * rows), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def plots(rows, series, img_dir: Path, tag=""):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from compare.fit import saturation_curve

    ratios = sorted({s["ratio"] for s in series})
    palette = ("k", "tab:blue", "tab:blue", "tab:green", "tab:orange", "tab:purple", "gold", "tab:cyan",
               "tab:pink", "tab:olive", "tab:olive", "navy", "navy", "tab:red", "tab:brown", "tab:gray",
               "tab:gray", "tab:red", "tab:purple")
    colours = dict(zip(GROUPS, itertools.cycle(palette)))   # cycled: a new group never lacks one
    fig, axes = _grid(plt, len(ratios))
    for ax, ratio in zip(axes, ratios):
        seen = set()
        for s in (s for s in series if s["ratio"] == ratio):
            lab = None if s["group"] in seen else s["group"]
            seen.add(s["group"])
            ax.plot(s["t"], s["gap"], color=colours[s["group"]], lw=1.2 if s["group"] == "paper preset" else 0.6,
                    label=lab)
        settled = [g for s in series if s["ratio"] == ratio for g in s["gap"][s["t"] > 25.0]]
        if settled:   # the dilute slab's gap before it lands on the base is off the scale
            ax.set_ylim(min(0.0, min(settled)) - 0.5, max(settled) + 1.0)
        ax.set_title(f"d_l/d_s = {ratio:g}", fontsize=8)
        ax.set_xlabel("t [sqrt(d_s/g)]", fontsize=8)
        ax.set_ylabel("COM large - COM small [d_s]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=5.5)
    fig.tight_layout()
    fig.savefig(img_dir / f"depth_lengths{tag}_com.png", dpi=130)
    plt.close(fig)

    fig, axes = _grid(plt, len(ratios))
    for ax, ratio in zip(axes, ratios):
        by_run = {}
        for r in (r for r in rows if r["size_ratio"] == ratio):
            by_run.setdefault((r["group"], r["setting"], r["run_dir"]), []).append(r)
        seen = set()
        for (group, _, _), rs in by_run.items():
            lab = None if group in seen else group
            seen.add(group)
            x = [r["t_end"] for r in rs]
            ax.plot(x, [r["peclet"] for r in rs], "-", color=colours[group], lw=0.6, label=lab)
            for r in rs:
                ax.plot(r["t_end"], r["peclet"], "o", ms=3.5, color=colours[group],
                        mfc=colours[group] if r["steady"] else "white")
        ax.axhline(float(saturation_curve(ratio, *PAPER_FIT)), color="grey", ls="--", lw=0.8,
                   label="the paper's eq. (13) fit")
        ax.set_title(f"d_l/d_s = {ratio:g}", fontsize=8)
        ax.set_xlabel("run cut at t_end [sqrt(d_s/g)]", fontsize=8)
        ax.set_ylabel("P_s (zhat_f); hollow: not steady", fontsize=8)
        ax.set_ylim(bottom=0)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=5.5)
    fig.tight_layout()
    fig.savefig(img_dir / f"depth_lengths{tag}_peclet.png", dpi=130)
    plt.close(fig)


def main(argv=None):
    import pandas as pd

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "runs", "trade"))
    ap.add_argument("--img-dir", default=os.path.join(ROOT, "docs", "img"))
    ap.add_argument("--peclet-tolerance", type=float, default=None,
                    help="steady test's drift tolerance as this fraction of P_s (compare.steady.peclet_tolerance) "
                         "instead of the presets' 10%% of the centre-of-mass gap; writes depth_lengths_ptol.csv, no plots")
    ap.add_argument("--groups", nargs="+", default=None, metavar="GROUP",
                    help=f"analyse only these run groups (of: {'; '.join(GROUPS)})")
    ap.add_argument("--cuts", nargs="+", type=float, default=list(TABLE_CUTS),
                    help=f"the table's columns, t_end of each cut (of {', '.join(f'{c:g}' for c in CUTS)})")
    ap.add_argument("--tag", default="",
                    help="suffix of the CSV and plot names (depth_lengths_TAG.csv ...); default none")
    args = ap.parse_args(argv)
    unknown = set(args.groups or ()) - set(GROUPS)
    if unknown:
        raise SystemExit(f"--groups: unknown {sorted(unknown)} (allowed: {'; '.join(GROUPS)})")
    tag = f"_{args.tag}" if args.tag else ""
    out = Path(args.out)
    rows, series = analyse(out, args.peclet_tolerance, args.groups)
    if not rows:
        raise SystemExit(f"no runs of {', '.join(map(str, GROUPS.values()))} under {out}")
    frame = pd.DataFrame(rows)
    csv = out / "reduced" / (f"depth_lengths{tag}.csv" if args.peclet_tolerance is None
                             else f"depth_lengths{tag}_ptol.csv")
    csv.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(csv.with_suffix(".tmp"), index=False)
    os.replace(csv.with_suffix(".tmp"), csv)
    print(table(rows, tuple(args.cuts)))
    if args.peclet_tolerance is not None:
        print(f"wrote {csv}")
        return
    img = Path(args.img_dir)
    img.mkdir(parents=True, exist_ok=True)
    plots(rows, series, img, tag)
    print(f"wrote {csv}, {img / f'depth_lengths{tag}_com.png'}, {img / f'depth_lengths{tag}_peclet.png'}")


if __name__ == "__main__":
    main()
