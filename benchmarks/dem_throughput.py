#!/usr/bin/env python3
"""DEM throughput: segcal's Numba DEM against LAMMPS on the paper's scene, side by side.

Particle-steps per second (flowing particles) on the periodic chute at size ratio 2 (5000
small + 625 large, the caption's contact law: r_c 0.6, t_c 0.005 sqrt(d_s/g), mu 0.5,
dt = t_c/50, the same k and gamma for every pair), from a settled flowing state, on 1 and 2
threads, in the same run as LAMMPS (``../shared/peers/in.chute_seg``, model ``granular``,
one core) from the same state. Prints the ratio and the memory per particle.

    python3 benchmarks/dem_throughput.py --state settled.data          # a LAMMPS data file
    python3 benchmarks/dem_throughput.py --settle 40000                # settle first (with our DEM)

Without ``--state`` the scene comes from ``gen_init.py --ratio 2`` and is settled with our
DEM for ``--settle`` steps (the slab has landed and flows after ~80k steps at this dt), then written as a
LAMMPS data file so both codes start from the same particles and velocities. Tangential
history is not carried into either code (LAMMPS data files do not hold it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))

D_S, RHO, G = 0.6e-3, 2400.0, 9.8


def read_lammps_data(path):
    """(ids, types, diameters, x, v, omega, box) in SI from a LAMMPS atom_style sphere data file."""
    lines = pathlib.Path(path).read_text().splitlines()
    box = {}
    atoms, vels = {}, {}
    sec = None
    for ln in lines:
        s = ln.split("#")[0].strip()
        m = re.match(r"([-\d.eE+]+)\s+([-\d.eE+]+)\s+([xyz])lo\s+[xyz]hi", s)
        if m:
            box[m.group(3)] = (float(m.group(1)), float(m.group(2)))
            continue
        if s in ("Atoms", "Velocities"):
            sec = s
            continue
        if not s or re.match(r"^[A-Za-z]", s):
            if s and not s[0].isdigit():
                sec = None if s not in ("Atoms", "Velocities") else s
            continue
        parts = s.split()
        if sec == "Atoms":
            atoms[int(parts[0])] = [float(p) for p in parts[1:7]]
        elif sec == "Velocities":
            vels[int(parts[0])] = [float(p) for p in parts[1:7]]
    ids = np.array(sorted(atoms))
    a = np.array([atoms[i] for i in ids])
    v = np.array([vels.get(i, [0.0] * 6) for i in ids])
    return ids, a[:, 0].astype(int), a[:, 1], a[:, 3:6], v[:, :3], v[:, 3:6], box


def write_lammps_data(path, types, diam, x, v, w, box):
    n = len(types)
    with open(path, "w") as f:
        f.write("segcal DEM state\n\n%d atoms\n3 atom types\n\n" % n)
        for c in "xyz":
            f.write("%.12g %.12g %slo %shi\n" % (box[c][0], box[c][1], c, c))
        f.write("\nAtoms # sphere\n\n")
        for i in range(n):
            f.write("%d %d %.17g %.10g %.17g %.17g %.17g\n" % (i + 1, types[i], diam[i], RHO, *x[i]))
        f.write("\nVelocities\n\n")
        for i in range(n):
            f.write("%d %.17g %.17g %.17g %.17g %.17g %.17g\n" % (i + 1, *v[i], *w[i]))


def engine_from_state(types, diam, x, v, w, box_si, threads, scene):
    """A dem Engine on the LAMMPS state (SI -> d_s, sqrt(d_s/g) units)."""
    from dem.engine import Engine

    tv = np.sqrt(D_S / G)
    flow = types != 3
    order = np.concatenate([np.flatnonzero(flow), np.flatnonzero(~flow)])
    L = (box_si["x"][1] - box_si["x"][0]) / D_S
    W = (box_si["y"][1] - box_si["y"][0]) / D_S
    c = scene.contact
    pos = x[order] / D_S
    pos[:, 0] -= box_si["x"][0] / D_S
    pos[:, 1] -= box_si["y"][0] / D_S
    return Engine(pos, v[order] * tv / D_S, w[order] * tv, diam[order] / D_S, int(flow.sum()),
                  model=c.model, k_n=c.k_n, gamma_n=c.gamma_n, k_t=c.k_t, gamma_t=c.gamma_t, mu=c.mu,
                  dt=scene.dt, box=(L, W), gravity=scene.box.gravity, wall_z=-0.25, skin=scene.numerics.skin,
                  max_overlap=scene.numerics.max_overlap, lost_z=-1.25, threads=threads)


def run_lammps(lmp, peers, workdir, datafile, scene_prefix, nsteps, np_ranks=1):
    cmd = [lmp, "-in", str(peers / "in.chute_seg"), "-var", "scene", scene_prefix, "-var", "model", "granular",
           "-var", "datafile", datafile, "-var", "nrun", str(nsteps), "-var", "dumpend", "0",
           "-var", "thermo", str(nsteps), "-log", "none"]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError("LAMMPS failed:\n" + out.stdout[-3000:] + out.stderr[-3000:])
    m = re.search(r"Loop time of ([\d.eE+-]+) on", out.stdout)
    loop = float(m.group(1)) if m else wall
    m = re.search(r"([\d.]+)% CPU use", out.stdout)
    cpu_share = float(m.group(1)) / 100 if m else (cpu1.ru_utime - cpu0.ru_utime) / wall
    # CPU seconds of the timed loop: loop wall time times the CPU share LAMMPS reports for it
    return loop, loop * min(cpu_share, 1.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--state", help="LAMMPS data file of a settled flowing state (default: settle one)")
    ap.add_argument("--settle", type=int, default=100000, help="steps to settle with our DEM if no --state (100000)")
    ap.add_argument("--steps", type=int, default=5000, help="timed steps per code (5000)")
    ap.add_argument("--repeat", type=int, default=2, help="alternate the codes this many times (2)")
    ap.add_argument("--peers", default=str(ROOT.parent / "shared" / "peers"), help="folder of in.chute_seg and gen_init.py")
    ap.add_argument("--lmp", default=shutil.which("lmp") or "lmp", help="LAMMPS binary (pip install 'lammps[mpi]')")
    ap.add_argument("--model", default="friction", help="contact model for our DEM (friction)")
    ap.add_argument("--save-state", help="write the settled state here (LAMMPS data file)")
    a = ap.parse_args(argv)

    import numba

    import dem

    peers = pathlib.Path(a.peers)
    work = pathlib.Path(tempfile.mkdtemp(prefix="dem_bench_"))
    for f in ("in.chute_seg", "gen_init.py"):
        shutil.copy(peers / f, work / f)
    subprocess.run([sys.executable, "gen_init.py", "--ratio", "2", "--out", "r2"], cwd=work, check=True,
                   capture_output=True)
    info = json.loads((work / "r2.json").read_text())
    scene = dem.Scene.paper(2.0, contact={"model": a.model})
    assert abs(info["k_n"] * D_S / (info["m_s"] * G) / scene.contact.k_n - 1) < 1e-6, "k_n mismatch with LAMMPS scene"

    if a.state:
        ids, types, diam, x, v, w, box = read_lammps_data(a.state)
    else:
        ids, types, diam, x, v, w, box = read_lammps_data(work / "r2.data")
        e = engine_from_state(types, diam, x, v, w, box, None, scene)
        t0 = time.perf_counter()
        e.step(a.settle)
        print(f"settled {a.settle} steps with our DEM in {time.perf_counter() - t0:.1f} s", flush=True)
        inv = np.argsort(np.concatenate([np.flatnonzero(types != 3), np.flatnonzero(types == 3)]))
        tv = math.sqrt(D_S / G)
        pos = e.wrapped_positions()[inv] * D_S
        pos[:, 0] += box["x"][0]
        pos[:, 1] += box["y"][0]
        x, v, w = pos, e.vel[inv] * D_S / tv, e.omega[inv] / tv
        box = dict(box, z=(box["z"][0], max(box["z"][1], float(pos[:, 2].max()) + 2 * D_S)))
    state = work / "state.data"
    write_lammps_data(state, types, diam, x, v, w, box)
    if a.save_state:
        shutil.copy(state, a.save_state)
    n_flow = int((types != 3).sum())
    zs = x[types != 3, 2] / D_S
    print(f"state: {n_flow} flowing + {int((types == 3).sum())} base; flowing z in [{zs.min():.2f}, {zs.max():.2f}] d_s, "
          f"mean vx = {np.mean(v[types != 3, 0]) / math.sqrt(G * D_S):.3f} sqrt(g d_s)")

    if not a.state and a.settle < 80000:
        print(f"  warning: --settle {a.settle} is too short for the slab to land; the numbers are not "
              "for a dense flow", flush=True)
    max_thr = numba.config.NUMBA_NUM_THREADS
    res = {"lammps": [], 1: [], 2: []}      # wall-clock particle-steps/s
    cpu = {"lammps": [], 1: []}              # per CPU-second (robust on a shared machine)
    mem = None
    for rep in range(a.repeat):
        for thr in (1, 2):
            if thr > max_thr:
                continue
            e = engine_from_state(types, diam, x, v, w, box, thr, scene)
            e.step(200)  # warm: compile/load, first rebuilds
            c0 = time.process_time()
            t0 = time.perf_counter()
            e.step(a.steps)
            el = time.perf_counter() - t0
            ec = time.process_time() - c0
            res[thr].append(n_flow * a.steps / el)
            if thr == 1:
                cpu[1].append(n_flow * a.steps / ec)
            else:
                cpu.setdefault("work2", []).append(ec)   # CPU seconds of both threads together
                cpu.setdefault("work1", []).append(a.steps * n_flow / cpu[1][-1] if cpu[1] else float("nan"))
            mem = e.memory_bytes() / len(e.diameters)
            print(f"  segcal DEM, {thr} thread(s): {res[thr][-1]:.3g} particle-steps/s wall"
                  + (f", {cpu[1][-1]:.3g} per CPU-second" if thr == 1 else "")
                  + f" ({e.istate[2]} list builds, {e.istate[3] / n_flow:.2f} pairs per flowing particle)", flush=True)
        if a.lmp and shutil.which(a.lmp):
            loop, loop_cpu = run_lammps(a.lmp, peers, work, str(state), "r2", a.steps)
            res["lammps"].append(n_flow * a.steps / loop)
            cpu["lammps"].append(n_flow * a.steps / loop_cpu)
            print(f"  LAMMPS granular, 1 core: {res['lammps'][-1]:.3g} particle-steps/s wall, "
                  f"{cpu['lammps'][-1]:.3g} per CPU-second", flush=True)
    best = {k: max(v) for k, v in res.items() if v}
    bcpu = {k: max(v) for k, v in cpu.items() if v and k in ("lammps", 1)}
    print(f"\nbest of {a.repeat} (particle-steps per second, flowing particles; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores):")
    for k, v in best.items():
        name = "LAMMPS 1 core" if k == "lammps" else f"segcal {k} thread(s)"
        extra = f"   {bcpu[k]:.3g} per CPU-second" if k in bcpu else ""
        print(f"  {name:>20}: {v:.3g} wall{extra}")
    if res["lammps"] and res[1]:
        # ratios within each repetition (the codes ran back to back), then their median
        wall = np.median([o / l for o, l in zip(res[1], res["lammps"])])
        per_cpu = np.median([o / l for o, l in zip(cpu[1], cpu["lammps"])])
        print(f"  ratio segcal (1 thread) / LAMMPS (1 core), median over repetitions: {wall:.2f} wall-clock, "
              f"{per_cpu:.2f} per CPU-second   (target >= 1.5)")
    if res[1] and res[2]:
        sp = np.median([b / o for o, b in zip(res[1], res[2])])
        print(f"  speedup on 2 threads (median): {sp:.2f}   (target >= 1.8; needs 2 idle cores)")
        if cpu.get("work2"):
            eff = np.median([w1 / w2 for w1, w2 in zip(cpu["work1"], cpu["work2"])])
            print(f"  2-thread work efficiency (1-thread CPU time / 2-thread CPU time): {eff:.2f}; "
                  f"on 2 idle cores the speedup is at most {2 * eff:.2f}")
    print(f"  memory: {mem:.0f} bytes per particle (segcal state + neighbour table)")
    shutil.rmtree(work, ignore_errors=True)
    return best


if __name__ == "__main__":
    main()
