"""The ``segcal`` command.

Each subcommand is a pair: ``_add_NAME(subparsers)`` declares its arguments and
``_run_NAME(args)`` does the work, importing what it needs lazily so that
``segcal --help`` stays fast. Register new subcommands in ``_COMMANDS``.
"""

from __future__ import annotations

import argparse
import sys

from compare.presets import PRESETS  # cheap: compare.presets imports dem only when a preset is built


# --------------------------------------------------------------------------- solve
def _add_solve(sub):
    p = sub.add_parser(
        "solve",
        help="solve the segregation-remixing equation (6) and plot phi(z, t)",
        description=(
            "Solve eq. (6) in 1D on zhat in [0, 1] with no-flux walls (FiPy), print the "
            "distance to the steady profile (7) and save a plot of phi(z, t)."
        ),
    )
    p.add_argument("--S-r", dest="S_r", type=float, default=7.35, help="segregation rate S_r (default 7.35)")
    p.add_argument("--D-r", dest="D_r", type=float, default=1.0, help="diffusion D_r (default 1)")
    p.add_argument("--phi0", type=float, default=0.5, help="uniform initial concentration (default 0.5)")
    p.add_argument("--t-end", type=float, default=None,
                   help="end time (default: 10 decay times of the slowest mode, steady to ~1e-4)")
    p.add_argument("--n-times", type=int, default=9, help="number of output times (default 9)")
    p.add_argument("--nz", type=int, default=200, help="number of cells (default 200)")
    p.add_argument("--scheme", default="auto", help="convection scheme (default auto)")
    p.add_argument("--out", default="solve.png", help="plot file (default solve.png); .nc saves the data")


def _run_solve(args):
    import numpy as np

    from continuum import solve, steady_profile

    if args.t_end is None:
        # the slowest mode about eq. (7) decays at D (pi^2 + P^2 / 4); shocks meet at 1 / S_r
        rate = args.D_r * np.pi**2 + args.S_r**2 / (4 * args.D_r) if args.D_r > 0 else args.S_r / 2
        args.t_end = 10.0 / rate if rate > 0 else 1.0
    times = np.linspace(0.0, args.t_end, args.n_times)
    phi = solve(args.S_r, args.D_r, args.phi0, times, nz=args.nz, scheme=args.scheme)
    if args.out.endswith(".nc"):
        phi.to_netcdf(args.out)
    else:
        _plot_solution(phi, args)
    if args.D_r > 0:
        steady = steady_profile(phi.z.values, args.phi0, args.S_r / args.D_r)
        err = float(np.max(np.abs(phi.isel(t=-1).values - steady)))
        print(f"P_s = {args.S_r / args.D_r:g}: max |phi(t_end) - eq. (7)| = {err:.3e}")
    print(f"wrote {args.out}")


def _plot_solution(phi, args):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from continuum import steady_profile

    fig, ax = plt.subplots(figsize=(5, 4))
    colors = plt.cm.viridis([i / max(phi.sizes["t"] - 1, 1) for i in range(phi.sizes["t"])])
    for color, t in zip(colors, phi.t.values):
        ax.plot(phi.sel(t=t).values, phi.z.values, color=color, label=f"t = {t:.3g}")
    if args.D_r > 0:
        ax.plot(steady_profile(phi.z.values, args.phi0, args.S_r / args.D_r), phi.z.values,
                "k--", label="eq. (7)")
    ax.set_xlabel(r"$\phi$ (small-particle concentration)")
    ax.set_ylabel(r"$\hat z$")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(0, 1)
    ax.set_title(f"eq. (6): $S_r$ = {args.S_r:g}, $D_r$ = {args.D_r:g}")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    plt.close(fig)


# --------------------------------------------------------------------------- render
def _add_render(sub):
    p = sub.add_parser(
        "render",
        help="off-screen snapshot of a DEM run at one time (PNG)",
        description=(
            "Render the particles of RUN_DIR at the stored time nearest to T with pyvista, off "
            "screen (no display, no GPU): large orange, small blue, base grey, the inclined "
            "periodic box outlined."
        ),
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="run directory (see docs/dem.md)")
    p.add_argument("--t", type=float, required=True, help="time in sqrt(d_s/g); the nearest snapshot is drawn")
    p.add_argument("--out", default="snapshot.png", help="PNG file (default snapshot.png)")
    p.add_argument("--size", default="1200x720", help="image WIDTHxHEIGHT in pixels (default 1200x720)")
    p.add_argument("--style", default="auto", choices=("auto", "spheres", "points"),
                   help="sphere meshes, points_gaussian imposters, or auto by particle count")


def _run_render(args):
    from dem.render import render_run

    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size must be WIDTHxHEIGHT, e.g. 1200x720, got {args.size!r}") from None
    _, t = render_run(args.run_dir, args.t, out=args.out, window_size=(width, height), style=args.style)
    print(f"wrote {args.out} (t = {t:g})")


# --------------------------------------------------------------------------- profiles
def _add_profiles(sub):
    p = sub.add_parser(
        "profiles",
        help="coarse-grain a run into depth profiles (eqs. 3-5); steady state; Figs. 3, 5",
        description=(
            "Coarse-grain every snapshot of RUN_DIR (our DEM, or LAMMPS text dumps) into "
            "phi, volume fractions, density and stress_zz over z (RUN_DIR/profiles.nc), test the "
            "centres of mass for steady state, print b, s_f, s_d (eqs. 11-12) and write Figs. 3 "
            "and 5 into RUN_DIR/figures."
        ),
    )
    p.add_argument("run_dir", help="run directory")
    p.add_argument("--width", type=float, default=0.5, help="Gaussian width, d_s (default 0.5)")
    p.add_argument("--dz", type=float, default=0.1, help="grid spacing, d_s (default 0.1)")
    p.add_argument("--kappa", type=float, default=0.01, help="eqs. 11-12 cut-off (default 0.01)")
    p.add_argument("--recompute", action="store_true", help="ignore an existing profiles.nc")
    p.add_argument("--out-dir", default=None, help="figure folder (default RUN_DIR/figures)")


def _run_profiles(args):
    from compare.steady import profiles_command

    profiles_command(args.run_dir, width=args.width, dz=args.dz, kappa=args.kappa,
                     recompute=args.recompute, out_dir=args.out_dir)


# --------------------------------------------------------------------------- fit
def _add_fit(sub):
    p = sub.add_parser(
        "fit",
        help="fit P_s of eq. (7) to a run's steady profile, with 95%% intervals; Fig. 4",
        description=(
            "Average RUN_DIR's profiles over its steady window (from the centre-of-mass test), "
            "fit eq. (7) for zhat_f and zhat_d, print P_s with its 95%% interval, write "
            "RUN_DIR/fit.json and Fig. 4. Exits with status 3 if the run is not steady."
        ),
    )
    p.add_argument("run_dir", help="run directory")
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), default=None,
                   help="averaging window (default: steady state to the end)")
    p.add_argument("--n-blocks", type=int, default=5, help="time blocks for the interval (default 5)")
    p.add_argument("--kappa", type=float, default=0.01, help="eqs. 11-12 cut-off (default 0.01)")
    p.add_argument("--width", type=float, default=0.5, help="Gaussian width, d_s (default 0.5)")
    p.add_argument("--dz", type=float, default=0.1, help="grid spacing, d_s (default 0.1)")
    p.add_argument("--force", action="store_true", help="fit the last quarter even if not steady")
    p.add_argument("--peclet-tolerance", type=float, default=None, metavar="F",
                   help="steady test's drift tolerance as this fraction of P_s by eq. (7) (0.2 "
                        "suits quiet, large-box runs) instead of 10%% of the centre-of-mass gap; "
                        "docs/profiles.md")
    p.add_argument("--out-dir", default=None, help="figure folder (default RUN_DIR/figures)")
    p.add_argument("--transient", action="store_true",
                   help="fit S_r and D_r jointly to the transient (eq. 6) instead: each profile "
                        "scaled by its own base and surface; --window is then the fitted time range")
    p.add_argument("--max-profiles", type=int, default=20,
                   help="--transient: at most this many profiles, evenly spread (default 20)")
    p.add_argument("--scaling", choices=("f", "d"), default="f",
                   help="--transient: surface s_f (eq. 11) or s_d (eq. 12) (default f)")
    p.add_argument("--phi-initial", type=float, default=None,
                   help="--transient: uniform phi at the first time (a well-mixed start); "
                        "default: the first profile")


def _run_fit(args):
    from compare.fit import fit_command
    from compare.steady import NotSteadyError

    if args.transient:
        from compare.fit_transient import transient_command

        transient_command(args.run_dir, window=args.window, max_profiles=args.max_profiles,
                          scaling=args.scaling, phi_initial=args.phi_initial, kappa=args.kappa,
                          width=args.width, dz=args.dz, out_dir=args.out_dir)
        return
    try:
        steady = None if args.peclet_tolerance is None else {"peclet_tolerance": args.peclet_tolerance}
        fit_command(args.run_dir, window=args.window, n_blocks=args.n_blocks, kappa=args.kappa,
                    width=args.width, dz=args.dz, force=args.force, out_dir=args.out_dir,
                    steady_kwargs=steady)
    except NotSteadyError as err:
        print(f"segcal fit: {args.run_dir}: NOT STEADY, not fitted: {err}", file=sys.stderr)
        raise SystemExit(3) from None


# --------------------------------------------------------------------------- run
def _add_run(sub):
    p = sub.add_parser(
        "run",
        help="run the DEM of a scene into a run directory (resumes if it holds a checkpoint)",
        description=(
            "Run the Numba DEM of SCENE (a TOML file, or a preset: paper[:RATIO], "
            "paper-as-run[:RATIO], tiny) into --out: scene.toml, snapshots/, checkpoint.h5, log.txt. "
            "Running again on the same directory resumes (a later --t-end extends the run)."
        ),
    )
    p.add_argument("scene", help="scene TOML file, or paper[:RATIO] | paper-as-run[:RATIO] | tiny")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--t-end", type=float, default=None, help="end time in sqrt(d_s/g) (default: the scene's)")
    p.add_argument("--threads", type=int, default=None, help="Numba threads (default: all; 1 below 1500 particles)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _scene_from_arg(text):
    import os

    import dem

    if os.path.exists(text) or text.endswith(".toml"):
        return dem.Scene.from_toml(text)
    name, _, ratio = text.partition(":")
    presets = {"paper": dem.Scene.paper, "paper-as-run": dem.Scene.paper_as_run, "tiny": dem.Scene.tiny}
    if name not in presets:
        raise ValueError(f"scene = {text!r}: not a file, nor one of {', '.join(presets)}")
    try:
        return presets[name](float(ratio)) if ratio else presets[name]()
    except ValueError as err:
        raise ValueError(f"scene = {text!r}: {err}") from None


def _run_run(args):
    import dem

    scene = _scene_from_arg(args.scene)
    sim = dem.simulate(scene, args.out, t_end=args.t_end, progress=not args.no_progress, threads=args.threads)
    print(f"{args.out}: t = {sim.time:.6g} (step {sim.step_count}), {sim.n_flow} flowing particles")


# --------------------------------------------------------------------------- export
def _add_export(sub):
    p = sub.add_parser(
        "export",
        help="write a DEM snapshot as VTK (.vtp) for ParaView",
        description="Write the snapshot of RUN_DIR nearest to --t as VTK PolyData (.vtp).",
    )
    p.add_argument("run_dir", help="run directory written by `segcal run`")
    p.add_argument("--t", type=float, default=None, help="time in sqrt(d_s/g) (default: the last snapshot)")
    p.add_argument("--out", default=None, help="output file (default RUN_DIR/snap_T.vtp)")


def _run_export(args):
    import os

    import dem
    from dem.vtk_export import write_vtp

    run = dem.open_run(args.run_dir)
    if len(run) == 0:
        raise ValueError(f"run_dir = {args.run_dir!r}: has no snapshots")
    snap = run[-1] if args.t is None else run.at(args.t)
    out = args.out or os.path.join(args.run_dir, f"snap_t{snap.t:.6g}.vtp")
    write_vtp(out, snap)
    print(f"wrote {out} (t = {snap.t:.6g}, {snap.n} particles)")


# --------------------------------------------------------------------------- reproduce
def _add_reproduce(sub):
    p = sub.add_parser(
        "reproduce",
        help="the paper's Figs. 2-6 and P_s table: ten size ratios, DEM to eq. (13)",
        description=(
            "Run the size ratios 1.1 ... 2.0 of a preset through the DEM (Dask), coarse-grain, "
            "find the steady time, fit P_s of eq. (7) for zhat_f and zhat_d and eq. (13), and "
            "write fig2_snapshots ... fig6_peclet (PNG, PDF), results.csv and results.json into "
            "--out. Finished runs are reused, unfinished ones resumed. Exit status 3 if a run "
            "did not get steady (flagged, not fitted), 4 if a run failed. See docs/reproduce.md."
        ),
    )
    p.add_argument("--preset", default="quick", choices=PRESETS,
                   help="quick (default: a 10 x 5 d_s box 14 d_s deep, ~12 min on 2 cores, within 10%% of the "
                        "caption's contact law at every ratio), depth10 (quick until 2026-12-24: the same box 10 d_s "
                        "deep, ~7 min, P_s up to 1.3x the caption's law's), depth14-box20 (14 d_s "
                        "deep in a 20 d_s box, ~15.5 min), depth18-box20 (~17.5 d_s deep in it, 1.3-1.7x depth14-box20's "
                        "time), depth18-box20-tc01 (the same at t_c 0.01, the caption's contact law, longer runs: ~1 h), "
                        "paper-depth (the paper's depth in a 10 d_s box, "
                        "~34 min), paper-depth-box20 (the same in a 20 d_s box, closer to the paper's box, "
                        "~67 min), paper, paper-as-run; docs/reproduce.md")
    p.add_argument("--out", default="reproduce", help="output directory (default ./reproduce)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="existing Dask scheduler (default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores)")
    p.add_argument("--threads-per-run", type=int, default=None,
                   help="Numba threads per run (default cores / workers)")
    p.add_argument("--fit-unsteady", action="store_true",
                   help="fit runs that are not steady over their last quarter (still flagged)")
    p.add_argument("--no-render", action="store_true", help="skip Fig. 2 (pyvista snapshots)")
    p.add_argument("--realisations", type=int, default=1, metavar="N",
                   help="runs per ratio (the preset's seed + 0 .. N-1; N times the cost): results.csv gives their mean "
                        "with an interval widened by their scatter, runs.csv each run (default 1)")
    p.add_argument("--extend", type=int, default=None, metavar="N",
                   help="up to N times, carry runs that are not steady, whose window's halves still "
                        "differ, or whose P_s interval rests on fewer than 3 independent blocks, 1.5x "
                        "further from their checkpoints and analyse again (default: the preset's, 1 for "
                        "quick, depth10 and the depth*-box20 presets, 0 for the others)")
    p.add_argument("--t-end-factor", type=float, default=1.0, metavar="F",
                   help="every run F times as long as the preset says (rounded up to its output interval): "
                        "run again with the same --out, a finished set's runs continue from their "
                        "checkpoints (default 1)")
    p.add_argument("--dry-run", action="store_true", help="list the runs and their planned cost, and exit")


def _exit_status(rep, arrested_ok=False):
    """4: a run or its analysis failed; 3: a run is not steady (or, unless ``arrested_ok``, its
    flow stopped); 0: otherwise. A sweep passes ``arrested_ok``: one that crosses the angle
    of repose stops flows on purpose, and its table and plot say where."""
    runs = [a.row for a in rep.analyses.values()]   # every run's own row (realisations too)
    if any(r["status"] in ("run failed", "analysis failed") for r in runs):
        return 4
    if any(not r["steady"] and not (arrested_ok and r["status"].startswith("arrested")) for r in runs):
        return 3
    return 0


def _run_reproduce(args):
    from compare.presets import get_preset
    from compare.realisations import check_realisations
    from compare.reproduce import reproduce, scaled_lengths

    if args.dry_run:
        preset = get_preset(args.preset)
        scenes = scaled_lengths(preset.scenes(check_realisations(args.realisations)), args.t_end_factor)
        reached = _reached(scenes, args.out)
        for name, scene in scenes.items():
            print(name, _cost_text(scene) + _reached_text(reached[name], scene.time.t_end))
        print(f"{len(scenes)} runs, preset {preset.name!r}, out {args.out}")
        print(_plan_text(list(scenes.values()), 1, args.workers))
        print(_left_text(scenes, reached, args.out, args.workers))
        return
    rep = reproduce(args.preset, args.out, scheduler=args.scheduler, workers=args.workers,
                    threads_per_run=args.threads_per_run, fit_unsteady=args.fit_unsteady,
                    render=not args.no_render, realisations=args.realisations, extend=args.extend,
                    t_end_factor=args.t_end_factor)
    code = _exit_status(rep)
    if code:
        raise SystemExit(code)


# --------------------------------------------------------------------------- sweep
def _add_sweep(sub):
    p = sub.add_parser(
        "sweep",
        help="any Scene field over a list or grid (SWEEP.toml); a table of P_s",
        description=(
            "Run the scenes of SWEEP.toml ([sweep] field = [values], mode grid or zip, a base "
            "preset, [scene] fixed changes) on Dask and write results.csv (the swept fields, "
            "then the columns of segcal reproduce) and results.json into --out. Exit status as "
            "segcal reproduce's (4: a run failed, 3: a run is not steady), but a flow that stopped "
            "(arrested) is a result here, not a failure. See docs/reproduce.md."
        ),
    )
    p.add_argument("spec", metavar="SWEEP.toml", help="the sweep file")
    p.add_argument("--out", default=None, help="output directory (default: the file's out, else sweep-STEM)")
    p.add_argument("--preset", default=None, choices=PRESETS,
                   help="base preset (default: the file's, else quick)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="existing Dask scheduler")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores)")
    p.add_argument("--threads-per-run", type=int, default=None, help="Numba threads per run")
    p.add_argument("--fit-unsteady", action="store_true", help="fit runs that are not steady (flagged)")
    p.add_argument("--extend", type=int, default=None, metavar="N",
                   help="as segcal reproduce's (default: the base preset's, 1 for quick and depth10)")
    p.add_argument("--realisations", type=int, default=1, metavar="N",
                   help="runs per point (seeds seed .. seed+N-1), combined into its row; runs.csv each run")
    p.add_argument("--t-end-factor", type=float, default=1.0, metavar="F",
                   help="every run F times as long as the file says (rounded up to its output interval): "
                        "run again with the same --out, a finished set's runs continue from their "
                        "checkpoints (default 1)")
    p.add_argument("--dry-run", action="store_true", help="list the runs and their planned cost, and exit")


def _run_sweep(args):
    from compare.reproduce import sweep
    from compare.sweep_spec import load_spec

    spec = load_spec(args.spec, preset=args.preset)
    if args.dry_run:
        _print_plan(spec, args)
        return
    rep = sweep(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                threads_per_run=args.threads_per_run, fit_unsteady=args.fit_unsteady, extend=args.extend,
                realisations=args.realisations, t_end_factor=args.t_end_factor)
    code = _exit_status(rep, arrested_ok=True)
    if code:
        raise SystemExit(code)


#: The DEM rate the dry run turns particle-steps into minutes with [flowing particle-steps/s a
#: run, one thread]: 2-core hosts of this kind ran the presets' chutes (t_c 0.02) at 3.4-6e6
#: (docs/reproduce.md); the rate depends on the contact law too: in the same chute 3.8e6 at
#: t_c 0.05, 8.4e6 at 0.005 (more or fewer pairs in contact a step; docs/trade.md, "Contact
#: stiffness at ~17.5 d_s"). ``segcal reproduce`` and ``segcal sweep`` print the rate of the host
#: they ran on.
PLAN_RATE = 4.0e6


def _cost_text(scene):
    """One run's planned cost: flowing particles, run length, flowing particle-steps."""
    from compare.sweep import _particle_steps

    return f"({scene.n_flowing} flowing, t_end {scene.time.t_end:g}: {_particle_steps(scene):.3g} particle-steps)"


def _plan_text(scenes, copies, workers):
    """The planned cost of ``scenes`` (each run ``copies`` times) on ``workers`` (None: cores)."""
    import os

    from compare.sweep import _particle_steps

    total = copies * sum(_particle_steps(s) for s in scenes)
    workers = workers or os.cpu_count() or 1
    core_min = total / PLAN_RATE / 60.0
    return (f"planned: {total:.3g} flowing particle-steps before any extension; at {PLAN_RATE:.2g} a run "
            f"(hosts of this kind: 3.4-6e6 at the presets' t_c 0.02, more for stiffer contacts, less for "
            f"softer; the rate a run reports is your host's) about {core_min:.0f} "
            f"core-minutes of DEM, {core_min / min(workers, len(scenes) * copies):.0f} min on "
            f"{workers} worker{'s' if workers != 1 else ''}")


def _reached(scenes, out):
    """``{name: time its run in out has reached}`` (0 where there is none yet; may pass t_end)."""
    from compare.reproduce import run_dirs, time_reached

    return {name: time_reached(d, scenes[name])[0] for name, d in run_dirs(scenes, out).items()}


def _reached_text(t, t_end):
    if t > t_end:   # carried further before (an extension, a longer --t-end-factor): reused, cut
        return f"; run to t = {t:g} already, past its {t_end:g} (reused, analysed to {t_end:g})"
    return f"; run to t = {t:g} already" if t > 0 else ""


def _left_text(scenes, reached, out, workers):
    """What is left of the plan after the runs ``out`` already holds (resumed, not redone)."""
    import os

    from compare.sweep import _particle_steps

    if not any(reached.values()):
        return f"nothing of it in {out} yet"
    left = sum(_particle_steps(s) * (1 - min(reached[n], s.time.t_end) / s.time.t_end)   # past t_end: none left
               for n, s in scenes.items())
    core_min = left / PLAN_RATE / 60.0
    busy = min(workers or os.cpu_count() or 1, max(1, sum(reached[n] < s.time.t_end for n, s in scenes.items())))
    return (f"left after what {out} holds: {left:.3g} flowing particle-steps, about {core_min:.0f} core-minutes, "
            f"{core_min / busy:.0f} min on {busy} worker{'s' if busy != 1 else ''} (runs resume from their checkpoints)")


def _print_plan(spec, args):
    """``segcal sweep --dry-run``: each run's point and planned cost, then the whole sweep's."""
    from compare.realisations import realisation_scenes
    from compare.reproduce import scaled_lengths

    out = args.out or spec.out
    scenes = scaled_lengths(spec.scenes(), args.t_end_factor)
    runs = realisation_scenes(scenes, args.realisations)
    reached = _reached(runs, out)
    for (name, point), scene in zip(zip(spec.names, spec.points), scenes.values()):
        done = max(reached[run] for run in realisation_scenes({name: scene}, args.realisations))
        print(name, " ".join(f"{k}={v!r}" for k, v in point.items()),
              _cost_text(scene) + _reached_text(done, scene.time.t_end))
    each = f" x {args.realisations} realisations" if args.realisations > 1 else ""
    print(f"{len(spec.points)} runs{each} ({spec.mode}), base preset {spec.preset.name!r}, out {out}")
    print(_plan_text(list(scenes.values()), args.realisations, args.workers))
    print(_left_text(runs, reached, out, args.workers))


# --------------------------------------------------------------------------- main
_COMMANDS = {
    "solve": (_add_solve, _run_solve),
    "render": (_add_render, _run_render),
    "profiles": (_add_profiles, _run_profiles),
    "fit": (_add_fit, _run_fit),
    "run": (_add_run, _run_run),
    "export": (_add_export, _run_export),
    "reproduce": (_add_reproduce, _run_reproduce),
    "sweep": (_add_sweep, _run_sweep),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="segcal",
        description=(
            "Particle-size segregation in granular chute flow: DEM, coarse-graining, the "
            "segregation-remixing equation and its calibration (Thornton et al. 2012)."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add, _ in _COMMANDS.values():
        add(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 1
    try:
        _COMMANDS[args.command][1](args)
    except ValueError as err:  # bad input: say what, no traceback
        print(f"segcal {args.command}: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
