"""Stability at the extremes (issue 7, item 3): the driver behind docs/extremes.md.

One core, one Numba thread (``NUMBA_NUM_THREADS=1``); results go to ``runs/extremes/``
(ignored by git), one JSON per study::

    python benchmarks/extremes.py collision        # binary collisions: restitution, overlap vs dt/t_c
    python benchmarks/extremes.py dt               # dt/t_c scan on the quick chute (flowing, and from the start)
    python benchmarks/extremes.py run NAME [--t-end T]   # one scene of SCENES into runs/extremes/NAME
    python benchmarks/extremes.py fit NAME         # the pipeline on it: compare.reproduce.analyse_run, fit_profiles
    python benchmarks/extremes.py null NAME        # ratio 1: P_s of random relabellings of the same run
    python benchmarks/extremes.py state NAME       # mean velocity, energy, heights over time
    python benchmarks/extremes.py list             # the scenes

Every scene is :func:`extremes_base` (the ``quick`` preset as it was when these were measured,
on 2026-12-12 before issue 7 changed it: the authors' as-run contact law, dt = t_c/25) with the
changes listed in SCENES.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))
os.environ.setdefault("NUMBA_NUM_THREADS", "1")
OUT = os.path.join(ROOT, "runs", "extremes")


def extremes_base(size_ratio=2.0):
    """The scene docs/extremes.md was measured on: the ``quick`` preset of 2026-12-12 before
    issue 7 (benchmarks/dem_trade.py's ``OLD_QUICK``): the as-run law (t_c 0.0287, r_c 0.38,
    mu 0.8), dt = t_c/25, a 10 x 5 d_s box with 270 small particles, mixed start, t = 400.
    Written out here so that the presets' later changes do not move it (from 12-12 to 12-24 this
    script followed ``get_preset("quick")`` and ran the caption's law at dt = t_c/10)."""
    import dem

    return dem.Scene.paper_as_run(
        size_ratio, particles={"n_small": 270, "phi0": 0.5}, box={"length": 10.0, "width": 5.0, "inclination": 25.0},
        time={"dt_over_tc": 0.04, "t_end": 400.0, "output_interval": 4.0, "checkpoint_interval": 50.0},
        start={"kind": "mixed", "solid_fraction": 0.2})


def extremes_analysis():
    """The analysis docs/extremes.md's fits used: the ``quick`` preset's of 2026-12-12 (the
    Preset defaults then and now: width 0.5, dz 0.1, kappa 0.01, 5 interval blocks, the
    steady test over 8 blocks with a tail of at least a quarter, the window from the steady
    time), written out for the reason :func:`extremes_base` is: a Preset of its own on
    :func:`extremes_base`, so no field of a later ``quick`` reaches the fits."""
    from compare.presets import Preset

    return Preset("extremes", extremes_base(), width=0.5, dz=0.1, kappa=0.01, n_blocks=5,
                  steady={"n_blocks": 8, "min_tail": 0.25}, window=None)


def _scene(name):
    """:func:`extremes_base` with the changes of ``SCENES[name]``."""
    ratio, changes = SCENES[name]
    changes = dict(changes)
    changes["particles"] = {**changes.get("particles", {}), "size_ratio": float(ratio)}
    return extremes_base().replace(**changes)   # one replace: validated together


# name: (size ratio, Scene.replace keywords). The quick box is 10 x 5 d_s, 270 small particles
# and equal volume large (about 10 d_s deep), as-run contact law, dt = t_c / 25, mixed start.
SCENES = {
    "ratio1": (1.0, {}),
    "ratio1-seed1": (1.0, {"seed": 1}),
    # width 5 is refused at ratio 3 (needs >= 2 (3 + skin) = 6.2); 10 x 7 with the same depth:
    # 270 * 70 / 50 = 378 small, 14 large
    "ratio3": (3.0, {"box": {"width": 7.0}, "particles": {"n_small": 378}}),
    "mu0": (2.0, {"contact": {"mu": 0.0}, "time": {"t_end": 100.0}}),
    "rc0.99": (2.0, {"contact": {"r_c": 0.99}, "time": {"t_end": 100.0}}),
    "rc1": (2.0, {"contact": {"r_c": 1.0}, "time": {"t_end": 100.0}}),
    # phi0 extremes at ratio 2 in a 20 x 5 box (twice the quick area, the same depth: 1080
    # small-particle volumes), with phi0 = 0.5 in the same box for comparison
    "phi0.1": (2.0, {"box": {"length": 20.0}, "particles": {"n_small": 108, "phi0": 0.1}}),
    "phi0.5": (2.0, {"box": {"length": 20.0}, "particles": {"n_small": 540, "phi0": 0.5}}),
    "phi0.9": (2.0, {"box": {"length": 20.0}, "particles": {"n_small": 972, "phi0": 0.9}}),
}


def _write(path, record):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(record, f, indent=1, default=float)
    print(f"wrote {path}")


# ----------------------------------------------------------------------------- collisions
def pair_limit(r_c, mass_factor=1.0):
    """Largest stable dt / t_c of one linear spring-dashpot contact under the engine's scheme.

    Velocity-Verlet with the damping on the half-step velocity is, per contact,
    u' = (1 - 2 eta dt) u - w^2 dt x, x' = x + dt u': stable while w^2 dt^2 + 4 eta dt <= 4.
    With w^2 t_c^2 = pi^2 + ln^2 r_c and eta t_c = -ln r_c (the small-small pair, whose
    reduced mass sets t_c) that is dt / t_c <= 2 / (sqrt(pi^2 + 2 ln^2 r_c) + |ln r_c|).
    ``mass_factor`` f scales w^2 and eta (f = 1/2: a small particle on a fixed one; f > 1:
    the stiffer collective modes of a dense packing): dt / t_c <= 2 / (f L + sqrt(f^2 L^2 + f A)).
    """
    L = -math.log(r_c)
    A = math.pi ** 2 + L * L
    f = float(mass_factor)
    return 2.0 / (f * L + math.sqrt(f * f * L * L + f * A))


def collision(args):
    """Head-on binary collisions (normal model, no gravity): effective restitution and overlap,
    averaged over ``PHASES`` contact-onset phases (where in a step the contact starts)."""
    import numpy as np

    import dem

    law = _scene("ratio1").contact   # the quick preset's (as-run) law: r_c 0.38, t_c 0.0287
    c = dem.Contact(model="normal", r_c=law.r_c, t_c=law.t_c, mu=law.mu)
    pairs = {"small-small": (1.0, 1.0, False), "small-large(2)": (1.0, 2.0, False),
             "small-fixed": (1.0, 1.0, True)}
    fractions = [0.02, 0.04, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 1.0]
    phases = 8
    rows = []
    for name, (d1, d2, fixed) in pairs.items():
        for v in (1.0, 5.0):
            for x in fractions:
                dt = x * c.t_c
                row = {"pair": name, "v": v, "dt_over_tc": x}
                e, ov, errors = [], [], []
                for k in range(phases):
                    gap = (k + 0.5) / phases * v * dt + 1e-9   # contact starts k/phases into a step
                    x2 = 0.5 * (d1 + d2) + gap
                    pos = [[0.0, 0.0, 0.0], [x2, 0.0, 0.0]]
                    vel = [[v, 0.0, 0.0], [0.0, 0.0, 0.0]] if fixed else [[0.5 * v, 0, 0], [-0.5 * v, 0, 0]]
                    t_end = gap / v + 4.0 * c.t_c * math.sqrt(max(d1, d2) ** 3) + 4 * dt
                    try:
                        traj = dem.simulate_particles(pos, vel, [d1, d2], contact=c, t_end=t_end, dt=dt,
                                                      every=1, fixed=[False, fixed])
                    except dem.DemError as err:
                        errors.append(f"{type(err).__name__}: {str(err)[:160]}")
                        continue
                    p, u = traj.positions, traj.velocities
                    sep = p[:, 1, 0] - p[:, 0, 0]
                    ov.append(float(np.max(0.5 * (d1 + d2) - sep) / min(d1, d2)))
                    e.append(float((u[-1, 1, 0] - u[-1, 0, 0]) / v))
                row.update(n_ok=len(e), n_error=len(errors), error=errors[0] if errors else "",
                           restitution=float(np.mean(e)) if e else None,
                           restitution_range=[float(min(e)), float(max(e))] if e else None,
                           max_overlap=float(max(ov)) if ov else None)
                rows.append(row)
                print({k: (round(v_, 3) if isinstance(v_, float) else v_) for k, v_ in row.items() if k != "error"},
                      row["error"][:90])
    _write(os.path.join(OUT, "collision.json"), {
        "r_c": c.r_c, "t_c": c.t_c, "phases": phases, "rows": rows,
        "pair_limit": {"small-small": pair_limit(c.r_c), "small-fixed": pair_limit(c.r_c, 0.5),
                       "small-large(2)": pair_limit(c.r_c, 0.5 / (8.0 / 9.0)),
                       "dense, f = 2": pair_limit(c.r_c, 2.0), "dense, f = 3": pair_limit(c.r_c, 3.0)}})


# ----------------------------------------------------------------------------- dt scan
def _stats(sim):
    import numpy as np

    n = sim.n_flow
    v = sim.velocities[:n]
    m = sim.diameters[:n] ** 3
    return {"vx": float(np.average(v[:, 0], weights=m)),
            "ke": float(0.5 * np.sum(m * np.sum(v * v, axis=1)) / m.sum()),
            "vmax": float(np.sqrt(np.max(np.sum(v * v, axis=1)))),
            "com": float(np.average(sim.positions[:n, 2], weights=m)),
            "overlap": float(np.max(sim.engine.ovr)) if n else 0.0}


def _advance(sim, t_run, chunk=1.0):
    """Run ``t_run`` in chunks of ``chunk``; (status, message, elapsed, per-chunk stats)."""
    import numpy as np

    import dem

    steps = max(1, int(round(chunk / sim.dt)))
    done, trace = 0.0, []
    while done < t_run - 1e-12:
        try:
            sim.step(steps)
        except dem.DemError as err:
            return type(err).__name__, str(err), done, trace
        done += steps * sim.dt
        s = _stats(sim)
        trace.append({"t": done, **s})
        if not all(np.isfinite(list(s.values()))):
            return "NaN (not raised)", "", done, trace
    return "ok", "", done, trace


def dt_scan(args):
    import numpy as np

    import dem

    fractions = [float(f) for f in args.fractions.split(",")]
    rows = []
    t0 = time.process_time()
    steps_total = 0
    for seed in range(args.seeds):
        base = _scene_dt_base().replace(seed=seed)
        ckpt = os.path.join(OUT, "dt", f"flowing_seed{seed}_t{args.settle:g}.h5")
        os.makedirs(os.path.dirname(ckpt), exist_ok=True)
        if not os.path.exists(ckpt):
            sim = dem.Simulation(base, threads=1)
            sim.step(int(round(args.settle / sim.dt)))
            steps_total += sim.step_count * sim.n_flow
            sim.save_checkpoint(ckpt)
        if args.gammat is not None:
            base = base.replace(contact={"gammat_over_gamman": args.gammat})
        if args.law == "caption":
            # the as-run flowing state, switched to the caption's law (r_c 0.6, t_c 0.005, mu
            # 0.5) and run for ``--adapt`` at dt = t_c / 50 before the scan
            cap = os.path.join(OUT, "dt", f"flowing_seed{seed}_t{args.settle:g}_caption.h5")
            base = base.replace(contact={"r_c": 0.6, "t_c": 0.005, "mu": 0.5}, time={"dt_over_tc": 0.02})
            if args.gammat is not None:
                cap = cap.replace(".h5", f"_gammat{args.gammat:g}.h5")
            if not os.path.exists(cap):
                sim = dem.Simulation.from_checkpoint(ckpt, scene=base, threads=1)
                s0 = sim.step_count
                sim.step(int(round(args.adapt / sim.dt)))
                steps_total += (sim.step_count - s0) * sim.n_flow
                sim.save_checkpoint(cap)
            ckpt = cap
        for x in fractions:
            for start in ("flowing", "packing"):
                if start == "packing" and seed >= args.packing_seeds:
                    continue
                sc = base.replace(time={"dt_over_tc": x})
                if start == "flowing":
                    sim = dem.Simulation.from_checkpoint(ckpt, scene=sc, threads=1)
                    s0 = sim.step_count
                else:
                    try:
                        sim = dem.Simulation(sc, threads=1)
                    except dem.DemError as err:
                        rows.append({"seed": seed, "start": start, "dt_over_tc": x,
                                     "status": type(err).__name__, "message": str(err)[:400], "t_fail": 0.0})
                        continue
                    s0 = 0
                status, msg, done, trace = _advance(sim, args.t)
                steps_total += (sim.step_count - s0) * sim.n_flow
                row = {"seed": seed, "start": start, "dt_over_tc": x, "status": status,
                       "message": msg[:400], "t_fail": done if status != "ok" else None}
                if trace:
                    last = [r for r in trace if r["t"] > done - 10.0]
                    row.update({k: float(np.mean([r[k] for r in last])) for k in ("vx", "ke", "com")})
                    row["max_overlap"] = float(max(r["overlap"] for r in trace))
                    row["vmax"] = float(max(r["vmax"] for r in trace))
                rows.append(row)
                print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items() if k != "message"},
                      msg[:160])
    cpu = time.process_time() - t0
    _write(os.path.join(OUT, f"dt_scan{args.tag}.json"), {
        "scene": base.to_dict(), "law": args.law, "settle": args.settle, "t": args.t, "rows": rows,
        "cpu_s": cpu, "particle_steps": steps_total})


def _scene_dt_base():
    """The dt scan's chute: :func:`extremes_base` at ratio 1.5 (270 small + 80 large)."""
    return extremes_base(1.5)


# ----------------------------------------------------------------------------- runs
def run(args):
    import dem

    scene = _scene(args.name)
    if args.t_end is not None:
        scene = scene.replace(time={"t_end": float(args.t_end)})
    run_dir = os.path.join(OUT, args.name)
    t0, c0 = time.time(), time.process_time()
    status, msg = "ok", ""
    try:
        sim = dem.simulate(scene, run_dir, progress=False, threads=1)
        steps = sim.step_count
    except (dem.DemError, ValueError) as err:
        status, msg, steps = type(err).__name__, str(err), None
    rec = {"name": args.name, "status": status, "message": msg, "wall_s": time.time() - t0,
           "cpu_s": time.process_time() - c0, "steps": steps, "n_flowing": scene.n_flowing,
           "t_end": scene.time.t_end, "scene": scene.to_dict()}
    print(rec["status"], msg[:300], f"{rec['cpu_s']:.0f} s CPU")
    _write(os.path.join(OUT, f"{args.name}.run.json"), rec)


def fit(args):
    import numpy as np

    import dem
    from compare.fit import fit_profiles
    from compare.reproduce import analyse_profiles

    preset = extremes_analysis()
    run_dir = os.path.join(OUT, args.name)
    ds = dem.profiles(run_dir, width=preset.width, dz=preset.dz)
    an = analyse_profiles(ds, preset, name=args.name, fit_unsteady=True)
    row = {k: (v.item() if hasattr(v, "item") else v) for k, v in an.row.items()}
    rec = {"name": args.name, "row": row}
    t = ds.t.values
    rec["com"] = {k: [float(v) for v in ds[k].values[:: max(1, t.size // 25)]] for k in ("com_small", "com_large")}
    rec["com_t"] = [float(v) for v in t[:: max(1, t.size // 25)]]
    # the same fit with an absolute steady tolerance (at ratio 1 the COM gap is ~0)
    extra = {}
    for label, kw in (("pipeline", {}), ("tolerance0.1", {"tolerance": 0.1}), ("tolerance0.2", {"tolerance": 0.2})):
        try:
            res = fit_profiles(ds, n_blocks=preset.n_blocks, kappa=preset.kappa, require_steady=False,
                               steady_kwargs={**preset.steady, **kw})
        except Exception as err:  # noqa: BLE001 - reported
            extra[label] = {"error": f"{type(err).__name__}: {err}"}
            continue
        st = res["steady"]
        e = {"steady": bool(st.steady), "reason": st.reason, "window": list(res["window"]),
             "tau": res["tau"], "n_blocks_used": res["n_blocks_used"], "upper": st.upper,
             "tolerance": st.tolerance}
        for key in ("f", "d"):
            f = res[key]
            if f is None:
                continue
            se = f.stderr
            e[key] = {"peclet": f.peclet, "ci95": list(f.ci95), "stderr": se, "phi0": f.phi0,
                      "block_peclets": None if f.block_peclets is None else f.block_peclets.tolist(),
                      "ci95_hac": list(res[key + "_hac"].ci95), "ci95_iid": list(f.ci95_iid),
                      "rms_residual": float(np.sqrt(np.mean(f.residuals ** 2)))}
        bd = res["bounds"]
        e["bounds"] = {"b": float(bd.b), "s_f": float(bd.s_f), "s_d": float(bd.s_d)}
        extra[label] = e
    rec["fits"] = extra
    print(json.dumps(rec["row"], default=str, indent=0)[:2000])
    for k, e in extra.items():
        print(k, {kk: e.get(kk) for kk in ("steady", "window", "tau", "n_blocks_used")},
              (e.get("f") or {}).get("peclet"), (e.get("f") or {}).get("ci95"))
    _write(os.path.join(OUT, f"{args.name}.fit.json"), rec)


def null(args):
    """Size ratio 1: the species labels are physics-free, so any relabelling of the same
    trajectory is an equally valid realisation. Fit P_s (zhat_f, the pipeline's window and
    bounds) for ``--n`` random relabellings (the same permutation for every snapshot of the
    window, as frozen labels): the spread of P_s that no segregation gives in this box."""
    import numpy as np
    import xarray as xr

    import dem
    from compare.bounds import scale
    from compare.fit import fit_peclet

    preset = extremes_analysis()
    run_dir = os.path.join(OUT, args.name)
    with open(os.path.join(OUT, f"{args.name}.fit.json")) as f:
        rec = json.load(f)
    e = rec["fits"][args.which]
    (w0, w1), b, s_f = e["window"], e["bounds"]["b"], e["bounds"]["s_f"]
    ds = dem.profiles(run_dir, width=preset.width, dz=preset.dz)
    grid = ds.z.values
    sel = ds.sel(t=slice(w0, w1))
    vtot = sel["volume"].mean("t").values
    snaps = dem.read_snapshots(run_dir, t_min=w0, t_max=w1)
    s0 = snaps[0]
    flow = np.flatnonzero(~s0.fixed)
    labels = s0.small[flow].copy()
    area = s0.box_length * s0.box_width
    rng = np.random.default_rng(args.seed)
    t0 = time.process_time()

    def peclet(small_flow):
        small = np.zeros(len(s0.diameters), bool)
        small[flow] = small_flow
        vs = np.mean([dem.coarse_grain(sn.positions, sn.diameters, small, area=area, z=grid,
                                       width=preset.width, fixed=sn.fixed).volume_small.values
                      for sn in snaps], axis=0)
        phi = np.where(vtot > 1e-6, vs / np.where(vtot > 1e-6, vtot, 1.0), np.nan)
        da = xr.DataArray(phi, dims="z", coords={"z": grid}, name="phi")
        sc = scale(xr.Dataset({"phi": da}, attrs={"width": preset.width}), b, s_f)
        return fit_peclet(sc.z.values, sc.phi.values, correlation_length=sc.attrs.get("correlation_length"),
                          method="hac").peclet

    observed = peclet(labels)
    perms = [peclet(rng.permutation(labels)) for _ in range(args.n)]
    perms = np.array(perms)
    out = {"name": args.name, "which": args.which, "window": [w0, w1], "n_snapshots": len(snaps),
           "observed": observed, "permuted": perms.tolist(),
           "fraction_zero": float(np.mean(perms == 0.0)),
           "quantiles": dict(zip(("q50", "q90", "q95", "q99"), np.quantile(perms, [0.5, 0.9, 0.95, 0.99]).tolist())),
           "p_value": float(np.mean(perms >= observed)), "cpu_s": time.process_time() - t0}
    print({k: v for k, v in out.items() if k != "permuted"})
    _write(os.path.join(OUT, f"{args.name}.null.json"), out)


def state(args):
    """The flow's state over time from the snapshots: mass-weighted mean down-slope velocity,
    kinetic energy per unit mass, the centres of mass, the 99th percentile height."""
    import numpy as np

    import dem

    run = dem.open_run(os.path.join(OUT, args.name))
    rows = []
    for k in range(0, len(run), max(1, len(run) // args.rows)):
        sn = run[k]
        f = ~sn.fixed
        m = sn.diameters[f] ** 3
        v = sn.velocities[f]
        z = sn.positions[f, 2]
        rows.append({"t": float(sn.t), "vx": float(np.average(v[:, 0], weights=m)),
                     "ke": float(0.5 * np.sum(m * np.sum(v * v, axis=1)) / m.sum()),
                     "com_small": float(np.average(z[sn.small[f]], weights=m[sn.small[f]])),
                     "com_large": float(np.average(z[sn.large[f]], weights=m[sn.large[f]])),
                     "z99": float(np.quantile(z, 0.99)), "vmax": float(np.sqrt(np.max(np.sum(v * v, axis=1))))})
    for r in rows:
        print("  ".join(f"{k} {v:8.3f}" for k, v in r.items()))
    _write(os.path.join(OUT, f"{args.name}.state.json"), {"name": args.name, "rows": rows})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("collision")
    p = sub.add_parser("dt")
    p.add_argument("--fractions", default="0.04,0.1,0.2,0.3,0.4,0.5,0.55,0.6,0.65,0.7,0.8,1.0")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--packing-seeds", type=int, default=1)
    p.add_argument("--settle", type=float, default=60.0)
    p.add_argument("--t", type=float, default=20.0)
    p.add_argument("--tag", default="", help="suffix of the output file dt_scanTAG.json")
    p.add_argument("--law", choices=("as-run", "caption"), default="as-run",
                   help="caption: switch the flowing state to r_c 0.6, t_c 0.005, mu 0.5 first")
    p.add_argument("--adapt", type=float, default=10.0, help="caption: time run at t_c / 50 after the switch")
    p.add_argument("--gammat", type=float, help="contact.gammat_over_gamman for the scan (default: the law's, 1)")
    p = sub.add_parser("run")
    p.add_argument("name", choices=sorted(SCENES))
    p.add_argument("--t-end", type=float)
    p = sub.add_parser("fit")
    p.add_argument("name", choices=sorted(SCENES))
    p = sub.add_parser("null")
    p.add_argument("name", choices=sorted(SCENES))
    p.add_argument("--which", default="pipeline", help="the fit of NAME.fit.json whose window and bounds are used")
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p = sub.add_parser("state")
    p.add_argument("name", choices=sorted(SCENES))
    p.add_argument("--rows", type=int, default=25)
    sub.add_parser("list")
    args = ap.parse_args(argv)
    if args.cmd == "list":
        for name in SCENES:
            s = _scene(name)
            print(f"{name}: ratio {s.particles.size_ratio:g}, {s.particles.n_small} small + "
                  f"{s.particles.n_large} large, box {s.box.length:g} x {s.box.width:g}, mu {s.contact.mu:g}, "
                  f"r_c {s.contact.r_c:g}, t_end {s.time.t_end:g}")
        return
    {"collision": collision, "dt": dt_scan, "run": run, "fit": fit, "null": null, "state": state}[args.cmd](args)


if __name__ == "__main__":
    main()
