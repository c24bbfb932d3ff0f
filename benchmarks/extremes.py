"""Stability at the extremes (issue 7, item 3): the driver behind docs/extremes.md.

One core, one Numba thread (``NUMBA_NUM_THREADS=1``); results go to ``runs/extremes/``
(ignored by git), one JSON per study::

    python benchmarks/extremes.py collision        # binary collisions: restitution, overlap vs dt/t_c
    python benchmarks/extremes.py dt               # dt/t_c scan on the quick chute (flowing, and from the start)
    python benchmarks/extremes.py run NAME [--t-end T]   # one scene of SCENES into runs/extremes/NAME
    python benchmarks/extremes.py fit NAME         # the pipeline on it: compare.reproduce.analyse_run, fit_profiles
    python benchmarks/extremes.py list             # the scenes

Every scene is the ``quick`` preset's (docs/reproduce.md) with the changes listed in SCENES.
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


def _scene(name):
    """The quick preset's scene with the changes of ``SCENES[name]``."""
    from compare.presets import get_preset

    ratio, changes = SCENES[name]
    changes = dict(changes)
    changes["particles"] = {**changes.get("particles", {}), "size_ratio": float(ratio)}
    return get_preset("quick").base.replace(**changes)   # one replace: validated together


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
def collision(args):
    """Head-on binary collisions (normal model, no gravity): effective restitution and overlap."""
    import numpy as np

    import dem

    law = _scene("ratio1").contact   # the quick preset's (as-run) law: r_c 0.38, t_c 0.0287
    c = dem.Contact(model="normal", r_c=law.r_c, t_c=law.t_c, mu=law.mu)
    pairs = {"small-small": (1.0, 1.0, False), "small-large(2)": (1.0, 2.0, False),
             "small-fixed": (1.0, 1.0, True)}
    fractions = [0.02, 0.04, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.637, 0.65, 0.7, 0.8, 1.0]
    rows = []
    for name, (d1, d2, fixed) in pairs.items():
        for v in (1.0, 5.0):
            for x in fractions:
                dt = x * c.t_c
                gap = 0.3 * v * dt + 1e-3          # start just apart, contact within a step or so
                x2 = 0.5 * (d1 + d2) + gap
                pos = [[0.0, 0.0, 0.0], [x2, 0.0, 0.0]]
                vel = [[v, 0.0, 0.0], [0.0, 0.0, 0.0]] if fixed else [[0.5 * v, 0, 0], [-0.5 * v, 0, 0]]
                t_end = gap / v + 4.0 * c.t_c * math.sqrt(max(d1, d2) ** 3) + 4 * dt
                row = {"pair": name, "v": v, "dt_over_tc": x}
                try:
                    traj = dem.simulate_particles(pos, vel, [d1, d2], contact=c, t_end=t_end, dt=dt,
                                                  every=1, fixed=[False, fixed])
                    p, u = traj.positions, traj.velocities
                    sep = p[:, 1, 0] - p[:, 0, 0]
                    ov = np.max(0.5 * (d1 + d2) - sep) / min(d1, d2)
                    v_after = u[-1, 1, 0] - u[-1, 0, 0]
                    row.update(status="ok", restitution=float(v_after / v), max_overlap=float(ov),
                               apart=bool(sep[-1] > 0.5 * (d1 + d2)))
                except dem.DemError as err:
                    row.update(status=type(err).__name__, message=str(err)[:300])
                rows.append(row)
                print(row)
    _write(os.path.join(OUT, "collision.json"), {"r_c": c.r_c, "t_c": c.t_c, "rows": rows})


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
        "scene": _scene_dt_base().to_dict(), "settle": args.settle, "t": args.t, "rows": rows,
        "cpu_s": cpu, "particle_steps": steps_total})


def _scene_dt_base():
    """The dt scan's chute: the quick preset's scene at ratio 1.5 (270 small + 80 large)."""
    from compare.presets import get_preset

    return get_preset("quick").scene(1.5)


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
    from compare.presets import get_preset
    from compare.reproduce import analyse_profiles

    preset = get_preset("quick")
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
    p = sub.add_parser("run")
    p.add_argument("name", choices=sorted(SCENES))
    p.add_argument("--t-end", type=float)
    p = sub.add_parser("fit")
    p.add_argument("name", choices=sorted(SCENES))
    sub.add_parser("list")
    args = ap.parse_args(argv)
    if args.cmd == "list":
        for name in SCENES:
            s = _scene(name)
            print(f"{name}: ratio {s.particles.size_ratio:g}, {s.particles.n_small} small + "
                  f"{s.particles.n_large} large, box {s.box.length:g} x {s.box.width:g}, mu {s.contact.mu:g}, "
                  f"r_c {s.contact.r_c:g}, t_end {s.time.t_end:g}")
        return
    {"collision": collision, "dt": dt_scan, "run": run, "fit": fit}[args.cmd](args)


if __name__ == "__main__":
    main()
