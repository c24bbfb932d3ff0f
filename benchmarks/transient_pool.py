"""Issue 5 item 5, pooled over runs: the transient fits' P_s (A: whole run, B: before the steady
time) over the same run's steady P_s, per size ratio: mean of the log ratio over the runs of
`benchmarks/transient_runs.py analyse`, t interval with runs - 1 dof (docs/transient.md).

    python benchmarks/transient_pool.py [RUNS_DIR]      (default runs/transient)
"""
import json, os, sys

import numpy as np
from scipy import stats

R = sys.argv[1] if len(sys.argv) > 1 else "runs/transient"
groups = {"1.25 all": ["r1.25", "r1.25_s1", "r1.25x", "r1.25x_s1", "r1.25x_s2"],
          "1.25 exclude_base": ["r1.25x", "r1.25x_s1", "r1.25x_s2"],
          "1.5 all": ["r1.5", "r1.5_s1", "r1.5x_s1"], "2.0 all (B refused)": ["r2.0", "r2.0_s1"]}
for name, runs in groups.items():
    for key in ("transient", "transient_before_steady"):
        d = []
        for r in runs:
            f = f"{R}/{r}/result.json"
            if not os.path.exists(f):
                continue
            res = json.load(open(f))
            d.append(np.log(res[key]["peclet"]) - np.log(res["steady_P_s"]["P_s"]))
        d = np.array(d)
        if d.size < 2:
            continue
        se = d.std(ddof=1) / np.sqrt(d.size)
        q = stats.t.ppf(0.975, d.size - 1)
        print(f"{name:22s} {'A' if key == 'transient' else 'B'}: n {d.size}, P_s / steady P_s = {np.exp(d.mean()):.2f} "
              f"[{np.exp(d.mean() - q * se):.2f}, {np.exp(d.mean() + q * se):.2f}] (per run {np.round(np.exp(d), 2).tolist()})")
