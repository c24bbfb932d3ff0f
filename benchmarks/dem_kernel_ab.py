"""A/B of two versions of the DEM kernels in one process, alternated in short blocks.

From one invocation of ``dem_throughput.py`` to the next this kind of host moves the two-thread
speedup by +-0.25 (docs/dem.md), so a change of a few percent cannot be seen there. Here both
versions step engines on the same settled state in the same process, block after block in
alternating order, and the median of the block-by-block time ratios cancels the host's drift.
The other version is ``dem/_kernels.py`` at a git revision, copied into a package of its own
(a real module name, so that Numba can cache it); ``dem.engine`` calls its kernels through the
module global ``K``, which is pointed at each version in turn::

    python benchmarks/dem_kernel_ab.py --against HEAD~1 --state /tmp/settled_r2.data
    python benchmarks/dem_kernel_ab.py --against HEAD~1 --state STATE --threads 1 --blocks 16

STATE: a LAMMPS data file of a settled flowing state (``dem_throughput.py --save-state``).
The engine code around the kernels (``dem/engine.py``) is the working tree's for both, so the
two versions must share the kernels' calling convention. Prints each version's median time
per step, the median block ratio, and whether the two ended with the same bytes.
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


def kernels_at(rev, where):
    """``dem/_kernels.py`` at git revision ``rev`` as the module ``kernels_ab_<sha>._kernels``."""
    sha = subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout.strip()
    src = subprocess.run(["git", "show", f"{sha}:dem/_kernels.py"], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout
    pkg = pathlib.Path(where) / f"kernels_ab_{sha}"
    pkg.mkdir(parents=True, exist_ok=True)
    (pkg / "__init__.py").write_text("")
    target = pkg / "_kernels.py"
    if not target.exists() or target.read_text() != src:   # unchanged: Numba's cache stays valid
        target.write_text(src)
    if str(where) not in sys.path:
        sys.path.insert(0, str(where))
    return sha, importlib.import_module(f"kernels_ab_{sha}._kernels")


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
    import dem.engine as engine_module
    import dem_throughput as tp

    sha, other = kernels_at(a.against, a.modules)
    versions = {"working tree": engine_module.K, sha: other}
    scene = dem.Scene.paper(2.0, contact={"model": a.model})
    ids, types, diam, x, v, w, box = tp.read_lammps_data(a.state)
    mine = engine_module.K
    engines = {}
    try:
        for name, module in versions.items():
            engine_module.K = module
            engines[name] = tp.engine_from_state(types, diam, x, v, w, box, a.threads, scene)
            engines[name].step(10)   # compiles (or loads) this version's kernels
        times = {name: [] for name in versions}
        for b in range(a.blocks):
            names = list(versions) if b % 2 == 0 else list(versions)[::-1]
            for name in names:
                engine_module.K = versions[name]
                t0 = time.perf_counter()
                engines[name].step(a.steps)
                times[name].append((time.perf_counter() - t0) / a.steps * 1e6)
    finally:
        engine_module.K = mine
    base = np.array(times["working tree"])
    n_flow = engines["working tree"].n_flow
    print(f"{a.blocks} blocks of {a.steps} steps each, {a.threads} thread(s), {n_flow} flowing particles, "
          f"model {a.model}")
    for name in versions:
        t = np.array(times[name])
        print(f"  {name:>12}: median {np.median(t):7.1f} us/step ({n_flow / np.median(t) * 1e6:.3g} particle-steps/s; "
              f"blocks {t.min():.0f}-{t.max():.0f}); median block ratio to the working tree {np.median(t / base):.3f}")
    first, second = engines.values()
    same = all(np.array_equal(getattr(first, k), getattr(second, k)) for k in ("pos", "vel", "omega"))
    print(f"  same bytes at the end: {same}")


if __name__ == "__main__":
    main()
