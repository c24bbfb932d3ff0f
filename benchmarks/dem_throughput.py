#!/usr/bin/env python3
"""DEM throughput: segcal's Numba DEM against LAMMPS on the paper's scene, side by side.

Particle-steps per second (flowing particles) on the periodic chute at size ratio 2 (5000
small + 625 large, the caption's contact law: r_c 0.6, t_c 0.005 sqrt(d_s/g), mu 0.5,
dt = t_c/50, the same k and gamma for every pair), from a settled flowing state, on 1 and 2
threads, in the same run as LAMMPS (``../shared/peers/in.chute_seg``, model ``granular``,
1 and 2 MPI ranks) from the same state, and a trivially parallel loop and a streaming one on
1 and 2 threads (what the machine gives two threads at that moment). Prints the ratios and
the memory per particle.

    python3 benchmarks/dem_throughput.py --state settled.data          # a LAMMPS data file
    python3 benchmarks/dem_throughput.py --settle 40000                # settle first (with our DEM)
    python3 benchmarks/dem_throughput.py --state settled.data --numbering mixed   # as late in a long run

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


def engine_order(types, x, numbering="height"):
    """Engine slot -> particle of the data file: flowing particles from the bottom up (as
    dem.build numbers them), then the base (type 3). ``numbering="mixed"``: the flowing
    particles in a random order (seed 0), as a long run leaves them (the flow mixes them
    vertically; docs/dem.md, "Long runs lose the bottom-up numbering")."""
    flow = types != 3
    if numbering == "mixed":
        up = np.random.default_rng(0).permutation(np.flatnonzero(flow))
    else:
        up = np.flatnonzero(flow)[np.argsort(x[flow, 2], kind="stable")]
    return np.concatenate([up, np.flatnonzero(~flow)])


def engine_from_state(types, diam, x, v, w, box_si, threads, scene, numbering="height", engine_class=None):
    """A dem Engine (or ``engine_class``, another version's: dem_kernel_ab.py) on the LAMMPS
    state (SI -> d_s, sqrt(d_s/g) units), renumbering by height as a scene's run does
    (dem.simulate.RENUMBER_EVERY)."""
    from dem.engine import Engine
    from dem.simulate import RENUMBER_EVERY

    Engine = engine_class or Engine

    tv = np.sqrt(D_S / G)
    flow = types != 3
    order = engine_order(types, x, numbering)
    L = (box_si["x"][1] - box_si["x"][0]) / D_S
    W = (box_si["y"][1] - box_si["y"][0]) / D_S
    c = scene.contact
    pos = x[order] / D_S
    pos[:, 0] -= box_si["x"][0] / D_S
    pos[:, 1] -= box_si["y"][0] / D_S
    return Engine(pos, v[order] * tv / D_S, w[order] * tv, diam[order] / D_S, int(flow.sum()),
                  model=c.model, k_n=c.k_n, gamma_n=c.gamma_n, k_t=c.k_t, gamma_t=c.gamma_t, mu=c.mu,
                  dt=scene.dt, box=(L, W), gravity=scene.box.gravity, wall_z=-0.25, skin=scene.numerics.skin,
                  max_overlap=scene.numerics.max_overlap, lost_z=-1.25, renumber_every=RENUMBER_EVERY,
                  threads=threads)


def run_lammps(lmp, peers, workdir, datafile, scene_prefix, nsteps, np_ranks=1):
    mpi = ["mpirun", "-np", str(np_ranks)] if np_ranks > 1 else []
    cmd = mpi + [lmp, "-in", str(peers / "in.chute_seg"), "-var", "scene", scene_prefix, "-var", "model", "granular",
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
    # LAMMPS's own estimate of the arrays it allocated (per rank; avg over ranks), in bytes
    m = re.search(r"Per MPI rank memory allocation \(min/avg/max\) = [\d.]+ \| ([\d.]+) \| [\d.]+ Mbytes", out.stdout)
    mem = float(m.group(1)) * 2**20 * np_ranks if m else float("nan")
    # CPU seconds of the timed loop: loop wall time times the CPU share LAMMPS reports (per rank)
    return loop, loop * min(cpu_share, 1.0) * np_ranks, mem


def interleaved_ratios(runs, rounds=5):
    """For each named ``run(thr)`` of ``runs``: the time of ``run(1)`` over that of ``run(2)``
    (on 1 and 2 Numba threads, back to back in alternating order, so the host's drift cancels in
    each ratio), ``rounds`` times, every run once a round, so that the runs' ratios of one round
    saw the same host; after one warm call of each. Returns {name: [ratio per round]}."""
    import numba

    before = numba.get_num_threads()
    ratios = {name: [] for name in runs}
    try:
        for run in runs.values():
            for thr in (1, 2):
                numba.set_num_threads(thr)
                run(thr)
        for rnd in range(rounds):
            for name, run in runs.items():
                t = {}
                for thr in ((1, 2) if rnd % 2 == 0 else (2, 1)):
                    numba.set_num_threads(thr)
                    t0 = time.perf_counter()
                    run(thr)
                    t[thr] = time.perf_counter() - t0
                ratios[name].append(t[1] / t[2])
    finally:
        numba.set_num_threads(before)
    return ratios


def two_thread_speedup(run, blocks=5):
    """Median of :func:`interleaved_ratios` of ``run(thr)`` alone."""
    return float(np.median(interleaved_ratios({"run": run}, blocks)["run"]))


def trivial_loop(n=12_000_000):
    """``run(thr)`` of a trivially parallel Numba loop (no memory traffic, no shared data): on 2
    threads against 1, the most any threaded code can get from this machine at that moment."""
    from numba import njit, prange  # main() imported dem first, which set GOMP_SPINCOUNT

    @njit(parallel=True)
    def work(n, k):
        out = np.zeros(k)
        for c in prange(k):
            acc = 0.0
            for i in range(n):
                acc += math.sin(i * 1e-7 + c)
            out[c] = acc
        return out

    return lambda thr: work(n, 2)


def streaming_loop(n_rows, n_pass=400):
    """``run(thr)`` of a loop shaped like the DEM's step without its contacts: two parallel
    regions a pass over ``n_rows`` rows of 320 bytes read and 96 written (the closing pass's
    traffic; the state fits in cache as the DEM's does): what the machine gives threaded code
    that streams its state and meets at barriers."""
    from numba import njit, prange

    @njit(parallel=True)
    def passes(a, b, n_pass):
        for _ in range(n_pass):
            for i in prange(a.shape[0]):
                s = 0.0
                for c in range(a.shape[1]):
                    s += a[i, c]
                b[i, 0] += 1e-9 * s
            for i in prange(a.shape[0]):
                for c in range(b.shape[1]):
                    b[i, c] = 0.999 * b[i, c] + a[i, c]

    a = np.random.default_rng(0).random((n_rows, 40))
    b = np.zeros((n_rows, 12))
    return lambda thr: passes(a, b, n_pass)


def print_rounds(rounds):
    """The 2-thread speedups of :func:`interleaved_ratios` over rounds of our DEM (blocks of 250
    steps), the trivially parallel loop and the streaming loop: each one's median and quartiles,
    our DEM's against the loop's of the same round (the host moves both within a minute), and
    our DEM's in the rounds where the loop got >= 1.9x (the host gave it two cores, or slowed its
    one-thread block: a noisy selection)."""
    from scipy.stats import spearmanr

    dem_r, loop_r = np.array(rounds["segcal"]), np.array(rounds["loop"])
    print(f"  2 threads against 1 in {len(dem_r)} interleaved rounds (each round: segcal 250 steps, the trivially "
          "parallel loop, the streaming loop; 1 and 2 threads back to back):")
    for name, label in (("segcal", "segcal"), ("loop", "trivially parallel loop"), ("stream", "streaming loop")):
        q1, q2, q3 = np.percentile(rounds[name], [25, 50, 75])
        print(f"    {label}: median {q2:.2f} (quartiles {q1:.2f}-{q3:.2f})")
    share = dem_r / loop_r
    rho = spearmanr(dem_r, loop_r)[0] if len(dem_r) > 2 else float("nan")
    print(f"    segcal's speedup / the loop's in the same round: median {np.median(share):.2f} (1.8x on a host that "
          f"gives 2.0x is 0.90); rank correlation of the two over rounds {rho:.2f}")
    full = dem_r[loop_r >= 1.9]
    print(f"    in the {len(full)} round(s) where the loop got >= 1.9x: segcal "
          + (f"median {np.median(full):.2f} ({full.min():.2f}-{full.max():.2f})" if len(full) else "-")
          + "   (target >= 1.8)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--state", help="LAMMPS data file of a settled flowing state (default: settle one)")
    ap.add_argument("--settle", type=int, default=100000, help="steps to settle with our DEM if no --state (100000)")
    ap.add_argument("--steps", type=int, default=5000, help="timed steps per code (5000)")
    ap.add_argument("--repeat", type=int, default=2, help="alternate the codes this many times (2)")
    ap.add_argument("--blocks", type=int, default=20,
                    help="then this many rounds of our DEM's 1- and 2-thread blocks of 250 steps, each beside the "
                         "two reference loops' (20; 0: skip)")
    ap.add_argument("--peers", default=str(ROOT.parent / "shared" / "peers"), help="folder of in.chute_seg and gen_init.py")
    ap.add_argument("--lmp", default=shutil.which("lmp") or "lmp", help="LAMMPS binary (pip install 'lammps[mpi]')")
    ap.add_argument("--model", default="friction", help="contact model for our DEM (friction)")
    ap.add_argument("--save-state", help="write the settled state here (LAMMPS data file)")
    ap.add_argument("--numbering", choices=("height", "mixed"), default="height",
                    help="our DEM's particle order: bottom-up as dem.build numbers a fresh scene (default), "
                         "or mixed as late in a long run (LAMMPS sorts its atoms itself)")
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
        # row -> particle of the data file: the constructor's order, then the engine's renumbering
        particle = engine_order(types, x)[e.order()]
        tv = math.sqrt(D_S / G)
        x, v, w = np.empty_like(x), np.empty_like(v), np.empty_like(w)
        x[particle] = e.wrapped_positions() * D_S + [box["x"][0], box["y"][0], 0.0]
        v[particle] = e.vel * D_S / tv
        w[particle] = e.omega / tv
        box = dict(box, z=(box["z"][0], max(box["z"][1], float(x[:, 2].max()) + 2 * D_S)))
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
    max_thr = min(2, numba.config.NUMBA_NUM_THREADS)
    have_lmp = bool(a.lmp and shutil.which(a.lmp))
    have_mpi = have_lmp and bool(shutil.which("mpirun"))
    res = {}    # name -> wall-clock particle-steps/s per repetition
    cpu = {}    # name -> particle-steps per CPU-second (robust on a shared machine)
    ideal = []  # speedup of a trivially parallel loop on 2 threads: what the machine gives
    stream = []  # ... and of a loop that streams the DEM's working set through two regions a pass
    mem = None
    lmp_mem = {}   # ranks -> LAMMPS's estimate of its arrays, bytes (all ranks)
    for rep in range(a.repeat):
        for thr in range(1, max_thr + 1):
            e = engine_from_state(types, diam, x, v, w, box, thr, scene, a.numbering)
            e.step(200)  # warm: compile/load, first rebuilds
            c0 = time.process_time()
            t0 = time.perf_counter()
            e.step(a.steps)
            el = time.perf_counter() - t0
            ec = time.process_time() - c0
            key = f"segcal {thr}"
            res.setdefault(key, []).append(n_flow * a.steps / el)
            cpu.setdefault(key, []).append(n_flow * a.steps / ec)
            mem = e.memory_bytes() / len(e.diameters)
            print(f"  segcal DEM, {thr} thread(s): {res[key][-1]:.3g} particle-steps/s wall, "
                  f"{cpu[key][-1]:.3g} per CPU-second ({e.istate[2]} list builds, "
                  f"{e.istate[3] / n_flow:.2f} pairs per flowing particle)", flush=True)
        for ranks in ((1, 2) if have_mpi else (1,) if have_lmp else ()):
            loop, loop_cpu, lmp_mem[ranks] = run_lammps(a.lmp, peers, work, str(state), "r2", a.steps, np_ranks=ranks)
            key = f"LAMMPS {ranks}"
            res.setdefault(key, []).append(n_flow * a.steps / loop)
            cpu.setdefault(key, []).append(n_flow * a.steps / loop_cpu)
            print(f"  LAMMPS granular, {ranks} MPI rank(s): {res[key][-1]:.3g} particle-steps/s wall, "
                  f"{cpu[key][-1]:.3g} per CPU-second", flush=True)
        if max_thr > 1:
            ideal.append(two_thread_speedup(trivial_loop()))
            stream.append(two_thread_speedup(streaming_loop(n_flow)))
            print(f"  trivially parallel loop, 2 threads: {ideal[-1]:.2f}x; streaming loop {stream[-1]:.2f}x",
                  flush=True)

    # our DEM's 1-thread over 2-thread time block by block, each round beside the two loops'
    rounds = {}
    if max_thr > 1 and a.blocks > 0:
        pair = {thr: engine_from_state(types, diam, x, v, w, box, thr, scene, a.numbering) for thr in (1, 2)}
        rounds = interleaved_ratios({"segcal": lambda thr: pair[thr].step(250),   # (each engine sets its threads)
                                     "loop": trivial_loop(3_000_000), "stream": streaming_loop(n_flow)}, a.blocks)

    def ratio(num, den, table=res):
        """Median over repetitions of the ratio within each one (the runs were back to back)."""
        if num not in table or den not in table:
            return float("nan")
        return float(np.median([n / d for n, d in zip(table[num], table[den])]))

    print(f"\nbest of {a.repeat} (particle-steps per second, flowing particles; {a.numbering} numbering; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; GOMP_SPINCOUNT={os.environ.get('GOMP_SPINCOUNT')}):")
    for k in sorted(res):
        print(f"  {k:>10}: {max(res[k]):.3g} wall   {max(cpu[k]):.3g} per CPU-second")
    print(f"  ratio segcal (1 thread) / LAMMPS (1 core), median over repetitions: "
          f"{ratio('segcal 1', 'LAMMPS 1'):.2f} wall-clock, {ratio('segcal 1', 'LAMMPS 1', cpu):.2f} per CPU-second"
          "   (target >= 1.5)")
    if max_thr > 1:
        print(f"  speedup on 2 threads (median): segcal {ratio('segcal 2', 'segcal 1'):.2f}   (target >= 1.8); "
              f"LAMMPS on 2 MPI ranks {ratio('LAMMPS 2', 'LAMMPS 1'):.2f}; "
              f"a trivially parallel loop {np.median(ideal):.2f} (what the machine gives), a loop streaming "
              f"the DEM's working set through two regions a pass {np.median(stream):.2f}")
        if rounds:
            print_rounds(rounds)
        print(f"  segcal 2 threads / LAMMPS 2 ranks: {ratio('segcal 2', 'LAMMPS 2'):.2f} wall-clock")
        print(f"  2-thread work efficiency (1-thread CPU time / 2-thread CPU time): "
              f"{ratio('segcal 2', 'segcal 1', cpu):.2f}")
    print(f"  memory: {mem:.0f} bytes per particle (segcal state + neighbour table)"
          + (f"; LAMMPS (its own 'Per MPI rank memory allocation', summed over ranks) "
             + ", ".join(f"{b / len(types):.0f} bytes per atom on {r} rank(s)" for r, b in sorted(lmp_mem.items()))
             if lmp_mem else ""))
    shutil.rmtree(work, ignore_errors=True)
    return {k: max(v) for k, v in res.items()}


if __name__ == "__main__":
    main()
