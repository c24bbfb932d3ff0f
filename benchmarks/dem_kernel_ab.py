"""A/B of two versions of the DEM kernels in one process, alternated in short blocks.

From one invocation of ``dem_throughput.py`` to the next this kind of host moves the two-thread
speedup by +-0.25 (docs/dem.md), so a change of a few percent cannot be seen there. Here both
versions step engines on the same settled state in the same process, block after block in
alternating order, and the median of the block-by-block time ratios cancels the host's drift.
The other version is the engine at a git revision (``dem/engine.py``, its kernels and the
modules they import), copied into a package of its own (a real module name, so that Numba can
cache it), whose ``Engine`` steps the other engines::

    python benchmarks/dem_kernel_ab.py --against HEAD~1 --state /tmp/settled_r2.data
    python benchmarks/dem_kernel_ab.py --against HEAD~1 --state STATE --threads 1 --blocks 16

STATE: a LAMMPS data file of a settled flowing state (``dem_throughput.py --save-state``).
The two versions need only share the ``Engine`` constructor and ``step``. Prints each
version's median time per step, the median block ratio, and whether the two ended with the
same bytes (every state array a checkpoint holds, the springs and the neighbour list).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))


# engine.py and what it imports, at any revision (_atomic.py: branch try/dynamic-claims)
ENGINE_FILES = ("engine.py", "_kernels.py", "_atomic.py", "errors.py")


def engine_at(rev, where):
    """``dem/engine.py`` at git revision ``rev`` (with ENGINE_FILES that exist there) as the
    package ``kernels_ab_<sha>``; returns (sha, its Engine class)."""
    sha = subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout.strip()
    pkg = pathlib.Path(where) / f"kernels_ab_{sha}"
    pkg.mkdir(parents=True, exist_ok=True)
    (pkg / "__init__.py").write_text("")
    for name in ENGINE_FILES:
        got = subprocess.run(["git", "show", f"{sha}:dem/{name}"], cwd=ROOT, capture_output=True, text=True)
        if got.returncode != 0:
            continue   # not there at that revision
        target = pkg / name
        if not target.exists() or target.read_text() != got.stdout:   # unchanged: Numba's cache stays valid
            target.write_text(got.stdout)
    if str(where) not in sys.path:
        sys.path.insert(0, str(where))
    return sha, importlib.import_module(f"kernels_ab_{sha}.engine").Engine


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", required=True, help="git revision of the other kernels (e.g. HEAD~1)")
    ap.add_argument("--state", required=True, help="LAMMPS data file of a settled state (dem_throughput.py --save-state)")
    ap.add_argument("--threads", type=int, default=2, help="Numba threads of both engines (2)")
    ap.add_argument("--blocks", type=int, default=30, help="blocks per version (30)")
    ap.add_argument("--steps", type=int, default=300, help="steps per block (300)")
    ap.add_argument("--model", default="friction", help="contact model (friction)")
    ap.add_argument("--modules", default=os.path.join(tempfile.gettempdir(), "segcal_kernel_ab"),
                    help="where the other version's package is written (kept, so Numba's cache is reused)")
    a = ap.parse_args(argv)
    for name, value, least in (("--threads", a.threads, 1), ("--blocks", a.blocks, 1), ("--steps", a.steps, 1)):
        if value < least:
            ap.error(f"{name} = {value}: must be >= {least}")

    import dem
    import dem.engine
    import dem_throughput as tp

    sha, other = engine_at(a.against, a.modules)
    versions = {"working tree": dem.engine.Engine, sha: other}
    scene = dem.Scene.paper(2.0, contact={"model": a.model})
    ids, types, diam, x, v, w, box = tp.read_lammps_data(a.state)
    engines = {}
    for name, engine_class in versions.items():
        engines[name] = tp.engine_from_state(types, diam, x, v, w, box, a.threads, scene, engine_class=engine_class)
        engines[name].step(10)   # compiles (or loads) this version's kernels
    times = {name: [] for name in versions}
    for b in range(a.blocks):
        names = list(versions) if b % 2 == 0 else list(versions)[::-1]
        for name in names:
            t0 = time.perf_counter()
            engines[name].step(a.steps)
            times[name].append((time.perf_counter() - t0) / a.steps * 1e6)
    base = np.array(times["working tree"])
    n_flow = engines["working tree"].n_flow
    print(f"{a.blocks} blocks of {a.steps} steps each, {a.threads} thread(s), {n_flow} flowing particles, "
          f"model {a.model}")
    for name in versions:
        t = np.array(times[name])
        print(f"  {name:>12}: median {np.median(t):7.1f} us/step ({n_flow / np.median(t) * 1e6:.3g} particle-steps/s; "
              f"blocks {t.min():.0f}-{t.max():.0f}); median block ratio to the working tree {np.median(t / base):.3f}")
    first, second = engines.values()
    names = [k for k in dem.engine.STATE_ARRAYS + ("hist", "nl_start", "nl_j")
             if isinstance(getattr(second, k, None), np.ndarray)]   # the state both versions keep

    def used(e, k):   # the neighbour table's slots in use (its size may differ between versions)
        a = getattr(e, k)
        return a[: int(e.nl_start[e.n_flow])] if k in ("hist", "nl_j") else a

    differ = [k for k in names if not np.array_equal(used(first, k), used(second, k))]
    print(f"  same bytes at the end: {not differ}" + (f" (differ: {', '.join(differ)})" if differ else
                                                      f" ({len(names)} state arrays compared)"))


if __name__ == "__main__":
    main()
