"""The DEM's speed-accuracy trade (issue 7): P_s, steady time and cost against each knob.

For size ratios 1.1, 1.5 and 2.0 every knob is turned one at a time away from a base, each
setting is run through ``segcal sweep`` (:func:`compare.reproduce.sweep`; one SWEEP.toml per
knob setting, written by this script into ``OUT/tomls/``), and the P_s of eq. (7) (zhat_f),
its 95% interval, the steady time and the cost (wall and CPU seconds, particle-steps) are
tabulated against the base's P_s at the same ratio.

Two bases, the same code:

- ``--base paper``: the literal ``paper`` preset (Table 1 caption: r_c 0.6, t_c 0.005,
  mu 0.5, dt = t_c/50, 83.3 x 5 d_s, 5000 small, random start), run to t = 2000 with
  outputs every 10. About 1.1e11 flowing particle-steps per run at ratio 2 (2e7 steps of
  5625 particles): ~12 h of one core per run, ~10 days of one core for the whole study
  (``plan`` prints the estimate). Not runnable on the 2-core development machine.
- ``--base reduced``: what was run (docs/trade.md). The paper preset with exactly these
  changes: box 10 x 5 d_s instead of 83.3 x 5 and 270 small particles instead of 5000
  (27 per unit length instead of 60: about 10 d_s deep instead of 22); t_c = 0.02 instead
  of 0.005 (so 4x fewer steps; t_c = 0.005 is itself one of the knob's settings, run at
  ratio 2); the overlap-free ``mixed`` start (solid fraction 0.2) instead of ``random``;
  t = 500 with outputs every 2.5. Kept: r_c 0.6, mu 0.5, k_t = 2/7 k_n, gamma_t = gamma_n,
  dt = t_c/50, 25 degrees, the random rough base, phi0 0.5, width d_s/2, the steady test
  and the fits. The knobs' settings are scaled to it (box 20 / 10 / 5 d_s at that depth for
  the paper's 83.3 / 40 / 20; windows 50 / 100 / 200 for the paper's 250 / 500 / 1000).

Knobs (``KNOBS``): ``dt`` (dt/t_c 1/25, 1/10; base 1/50), ``tc`` (t_c; the two of
0.005, 0.02, 0.05 that are not the base's), ``box`` (length at the same depth),
``start`` (segregated; the paper base also mixed), ``model`` (normal,
tangential-dissipation; base friction), ``seed`` (the base again from another random
packing and base: the run-to-run spread that the block intervals do not see), ``depth`` (the
reduced base only: the paper's depth, 600 small in its 10 x 5 box, three seeds, t = 1000;
the ``depth-22-long*`` and ``candidate-depth22-*`` settings run that depth to t = 2500-8000,
and ``benchmarks/depth_lengths.py`` reads P_s against run length from them),
and two analysis-only knobs re-analysed from the
base runs without new DEM: ``width`` (coarse-graining 0.25, 1.0; base 0.5) and ``window``
(averaging over [t_s, t_s + L] from the base run's steady time t_s instead of [t_s, t_end]).
Extra rows: ``quick`` (the ``quick`` preset as it was before this study, the three ratios) and candidate
``quick`` settings (``CANDIDATES``).

Usage::

    python benchmarks/dem_trade.py plan   --base reduced [--rate 2.75e6]   # runs, particle-steps, minutes
    python benchmarks/dem_trade.py write  --base reduced --out runs/trade  # the SWEEP.toml files only
    python benchmarks/dem_trade.py run    --base reduced --out runs/trade [--only base dt ...]
    python benchmarks/dem_trade.py report --base reduced --out runs/trade [--doc-dir docs]

``run`` uses one LocalCluster worker with one Numba thread (``--workers 1 --threads 1``:
one core), reuses finished runs (scene hash) and resumes unfinished ones; it appends the
wall time, CPU time and the machine's load average during each sweep to ``OUT/ledger.jsonl``.
``report`` writes ``OUT/trade.csv``, ``OUT/trade.md`` (the table) and the plots
(``trade_error_vs_wall.png``, ``trade_model_com.png``) into ``--img-dir``.
"""

from __future__ import annotations

import argparse
import functools
import glob
import json
import math
import os
import re
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))

RATIOS = (1.1, 1.5, 2.0)
#: Flowing particle-steps per second of one core, for the plan's estimates (docs/reproduce.md).
DEFAULT_RATE = 2.75e6


# ----------------------------------------------------------------------------- the plan
@dataclass(frozen=True)
class Setting:
    """One knob setting: a sweep over size ratio with fixed scene changes (or a re-analysis)."""

    knob: str
    label: str                      # the value as shown in the table
    scene: dict = field(default_factory=dict)   # full field name -> value, over the base's
    ratios: tuple = RATIOS
    analysis: dict = field(default_factory=dict)  # analysis-only: width / window_length
    preset: str | None = None       # a different base preset (the ``quick`` row)
    dem: bool = True                # False: re-analysis of the base runs
    extends: str | None = None      # a setting whose finished runs (same scene but t_end) this one continues
    per_ratio: dict = field(default_factory=dict)  # full field name -> one value per ratio (zipped)

    @property
    def name(self) -> str:
        if self.knob == "base":
            return "base"
        return re.sub(r"[^A-Za-z0-9._+-]", "_", f"{self.knob}-{self.label}")


@dataclass(frozen=True)
class Base:
    name: str
    preset: str
    scene: dict
    note: str
    settings: tuple


def _base_paper():
    scene = {"time.t_end": 2000.0, "time.output_interval": 10.0, "time.checkpoint_interval": 50.0}
    s = (
        Setting("base", "paper"),
        Setting("dt", "t_c/25", {"time.dt_over_tc": 0.04}),
        Setting("dt", "t_c/10", {"time.dt_over_tc": 0.1}),
        Setting("tc", "0.02", {"contact.t_c": 0.02}),
        Setting("tc", "0.05", {"contact.t_c": 0.05}),
        Setting("box", "40", {"box.length": 40.0, "particles.n_small": 2400}),
        Setting("box", "20", {"box.length": 20.0, "particles.n_small": 1200}),
        Setting("start", "mixed", {"start.kind": "mixed", "start.solid_fraction": 0.2}),
        Setting("start", "segregated", {"start.kind": "segregated", "start.solid_fraction": 0.2}),
        Setting("model", "normal", {"contact.model": "normal"}),
        Setting("model", "tangential-dissipation", {"contact.model": "tangential-dissipation"}),
        Setting("width", "0.25", analysis={"width": 0.25}, dem=False),
        Setting("width", "1.0", analysis={"width": 1.0}, dem=False),
        Setting("window", "250", analysis={"window_length": 250.0}, dem=False),
        Setting("window", "500", analysis={"window_length": 500.0}, dem=False),
        Setting("window", "1000", analysis={"window_length": 1000.0}, dem=False),
        # the quick preset as it was (depth10 since 2026-12-24; four realisations), against this
        # reference: issue 6's "every P_s within 10% of the paper preset's"; ratio 1.1 to
        # t = 1000 as `segcal reproduce` ran it (Preset.t_end_by_ratio; fixed here explicitly:
        # these settings were written before sweeps applied it)
        *(Setting("quick", f"seed{k}", {"seed": k} if k else {}, ratios=(1.5, 2.0), preset="depth10")
          for k in range(4)),
        *(Setting("quick", f"seed{k}-1.1", {"time.t_end": 1000.0, **({"seed": k} if k else {})}, ratios=(1.1,),
                  preset="depth10") for k in range(4)),
    )
    return Base("paper", "paper", scene, "the literal paper preset (Table 1 caption), t = 2000", s)


#: The reduced base's changes to the paper preset (see the module docstring).
REDUCED_SCENE = {
    "box.length": 10.0, "particles.n_small": 270, "contact.t_c": 0.02,
    "start.kind": "mixed", "start.solid_fraction": 0.2,
    "time.t_end": 500.0, "time.output_interval": 2.5, "time.checkpoint_interval": 50.0,
}

#: The ``quick`` preset as it was before this study (the as-run law, dt = t_c/25, t = 400),
#: over ``paper-as-run``: measured as one more candidate (its run directory is named
#: ``quick-preset``).
OLD_QUICK = {
    "particles.n_small": 270, "particles.phi0": 0.5, "box.length": 10.0, "box.width": 5.0,
    "box.inclination": 25.0, "time.dt_over_tc": 0.04, "time.t_end": 400.0,
    "time.output_interval": 4.0, "time.checkpoint_interval": 50.0, "start.kind": "mixed",
    "start.solid_fraction": 0.2,
}

#: Candidate ``quick`` settings: the reduced base with several cheap knobs turned at once.
CANDIDATES = {
    # dt = t_c/25 from another packing (seed 1): a second realisation of the cheapest knob that
    # the first realisations could not tell from the base (docs/trade.md)
    "dt25-seed1": {"time.dt_over_tc": 0.04, "seed": 1},
    "dt10-seed1": {"time.dt_over_tc": 0.1, "seed": 1},
    "dt10-seed2": {"time.dt_over_tc": 0.1, "seed": 2},
    "dt10-seed3": {"time.dt_over_tc": 0.1, "seed": 3},
}


#: The reduced base at the paper's depth with quick's dt = t_c/10 and skin 0.3: a deep quick.
DEEP_DT10 = {"particles.n_small": 600, "time.dt_over_tc": 0.1, "numerics.skin": 0.3}
#: The same in a 40 d_s box (2400 small: the same depth).
DEEP_BOX40 = {**DEEP_DT10, "particles.n_small": 2400, "box.length": 40.0}
#: In a 20 d_s box (1200 small).
DEEP_BOX20 = {**DEEP_DT10, "particles.n_small": 1200, "box.length": 20.0}
#: And in the paper's own 83.3 d_s box (5000 small, as the paper).
DEEP_BOX83 = {**DEEP_DT10, "particles.n_small": 5000, "box.length": 83.3}
#: The 10 d_s box at the paper's depth with dt = t_c/5: half the steps of DEEP_DT10 (the caption
#: law holds to dt/t_c ~0.42 in a chute, docs/extremes.md; its P_s cost is the question).
DEEP_DT5 = {**DEEP_DT10, "time.dt_over_tc": 0.2}


def _paper_eq13(ratio):
    """The paper's P_s(size ratio), eq. (13) with its P_max 7.35 and k 5.21: the guesses of the
    ``profile`` starts (not a reference: the runs test whether their P_s forgets the guess)."""
    from compare.fit import saturation_curve

    return float(saturation_curve(ratio, 7.35, 5.21))


def _base_reduced():
    s = (
        Setting("base", "reduced"),
        Setting("dt", "t_c/25", {"time.dt_over_tc": 0.04}),
        Setting("dt", "t_c/10", {"time.dt_over_tc": 0.1}),
        Setting("tc", "0.05", {"contact.t_c": 0.05}),
        Setting("quick", "preset", OLD_QUICK, preset="paper-as-run"),
        Setting("seed", "1", {"seed": 1}),
        Setting("seed", "2", {"seed": 2}),
        Setting("seed", "3", {"seed": 3}),
        Setting("start", "segregated", {"start.kind": "segregated"}),
        Setting("model", "normal", {"contact.model": "normal"}),
        Setting("model", "tangential-dissipation", {"contact.model": "tangential-dissipation"}),
        Setting("box", "5", {"box.length": 5.0, "particles.n_small": 135}),
        Setting("length", "1000", {"time.t_end": 1000.0}, ratios=(1.1,), extends="base"),
        Setting("tc", "0.005", {"contact.t_c": 0.005}, ratios=(2.0, 1.5, 1.1)),
        Setting("box", "20", {"box.length": 20.0, "particles.n_small": 540}, ratios=(2.0, 1.5, 1.1)),
        *(Setting("candidate", k, v) for k, v in CANDIDATES.items()),
        # the paper's depth (5000 small in 83.3 x 5 d_s: 600 in 10 x 5, ~22 d_s deep instead of
        # ~10), three realisations, run longer (deeper flows take longer to segregate); not a
        # cost knob but the question whether quick's half depth changes P_s (issue 6)
        *(Setting("depth", lab, {"particles.n_small": 600, "time.t_end": 1000.0, **extra}, ratios=(2.0, 1.5))
          for lab, extra in (("22", {}), ("22-seed1", {"seed": 1}), ("22-seed2", {"seed": 2}))),
        # and at quick's dt = t_c/10 (skin 0.3 as quick): a quick at the paper's depth, if needed
        *(Setting("candidate", f"depth22-dt10-seed{k}", {**DEEP_DT10, "time.t_end": 1000.0,
                  **({"seed": k} if k else {})}, ratios=(2.0, 1.5)) for k in range(3)),
        # long runs at the paper's depth: by t = 1000 the gap between the centres of mass was
        # still growing (the steady test passed at 2.0 on a slow creep), so the same runs go on
        # to t = 2500 (dt = t_c/50) and 3000 (dt = t_c/10), and ratio 1.1 runs to 4000
        *(Setting("depth", f"22-long{sfx}", {"particles.n_small": 600, "time.t_end": 2500.0, **extra},
                  ratios=(2.0, 1.5), extends=f"depth-22{sfx}")
          for sfx, extra in (("", {}), ("-seed1", {"seed": 1}), ("-seed2", {"seed": 2}))),
        *(Setting("candidate", f"depth22-dt10-long-seed{k}", {**DEEP_DT10, "time.t_end": 3000.0,
                  **({"seed": k} if k else {})}, ratios=(2.0, 1.5), extends=f"candidate-depth22-dt10-seed{k}")
          for k in range(3)),
        *(Setting("candidate", f"depth22-dt10-1.1-seed{k}", {**DEEP_DT10, "time.t_end": 4000.0,
                  **({"seed": k} if k else {})}, ratios=(1.1,)) for k in range(3)),
        Setting("candidate", "depth22-dt10-1.1-long-seed0", {**DEEP_DT10, "time.t_end": 8000.0},
                ratios=(1.1,), extends="candidate-depth22-dt10-1.1-seed0"),
        # the same at half the box length (5 x 5 d_s, 300 small): the one knob left that could
        # bring a deep quick inside 15 minutes
        *(Setting("candidate", f"depth22-dt10-box5-seed{k}", {**DEEP_DT10, "particles.n_small": 300,
                  "box.length": 5.0, "time.t_end": 3000.0, **({"seed": k} if k else {})}, ratios=(2.0, 1.5))
          for k in range(3)),
        # the other seven ratios at the paper's depth, one realisation each: how long each takes
        # to get steady (the run lengths of a deep quick and of the paper preset)
        Setting("candidate", "depth22-dt10-other-ratios", {**DEEP_DT10, "time.t_end": 3000.0},
                ratios=(1.2, 1.3, 1.4, 1.6, 1.7, 1.8, 1.9)),
        # the box length at the paper's depth, run until steady: 40 d_s (2400 small) against
        # the 10 d_s of the runs above (the paper's is 83.3)
        Setting("candidate", "depth22-dt10-box40", {**DEEP_BOX40, "time.t_end": 2500.0}, ratios=(2.0, 1.5)),
        Setting("candidate", "depth22-dt10-box40-long", {**DEEP_BOX40, "time.t_end": 3500.0}, ratios=(2.0, 1.5),
                extends="candidate-depth22-dt10-box40"),
        Setting("candidate", "depth22-dt10-box40-seed1", {**DEEP_BOX40, "time.t_end": 3500.0, "seed": 1},
                ratios=(2.0, 1.5)),
        # and in the paper's 83.3 d_s box: the reference box itself, at quick's contact law and dt
        Setting("candidate", "depth22-dt10-box83", {**DEEP_BOX83, "time.t_end": 3500.0}, ratios=(2.0, 1.5)),
        # the box-length series at the paper's depth filled in (5, 10, 40, 83.3 measured before):
        # 20 d_s, two seeds; and a second realisation of the paper's box
        *(Setting("candidate", f"depth22-dt10-box20-seed{k}", {**DEEP_BOX20, "time.t_end": 3000.0,
                  **({"seed": k} if k else {})}, ratios=(2.0, 1.5)) for k in range(2)),
        Setting("candidate", "depth22-dt10-box83-seed1", {**DEEP_BOX83, "time.t_end": 3000.0, "seed": 1},
                ratios=(2.0, 1.5)),
        # three quarters of the paper's depth (450 small, ~16 d_s): between quick's half depth
        # (+13-32%) and the paper's, for a cheaper preset at depth
        *(Setting("candidate", f"depth16-dt10-seed{k}", {**DEEP_DT10, "particles.n_small": 450,
                  "time.t_end": 2500.0, **({"seed": k} if k else {})}, ratios=(2.0, 1.5)) for k in range(3)),
        # a start near the steady state: eq. (7) at a guessed P_s (start.kind = "profile"), the
        # guess the paper's eq. (13) curve times 0.6 (from below) or 1.4 (from above): does the
        # deep chute get steady sooner, and does its P_s forget the guess?
        *(Setting("candidate", f"depth22-dt10-profile-{side}", {**DEEP_DT10, "time.t_end": 2000.0,
                  "start.kind": "profile"}, ratios=(2.0, 1.5),
                  per_ratio={"start.peclet": tuple(round(f * _paper_eq13(r), 2) for r in (2.0, 1.5))})
          for side, f in (("low", 0.6), ("high", 1.4))),
        *(Setting("candidate", f"depth22-dt10-profile-{side}-seed1", {**DEEP_DT10, "time.t_end": 2000.0,
                  "start.kind": "profile", "seed": 1}, ratios=(2.0, 1.5),
                  per_ratio={"start.peclet": tuple(round(f * _paper_eq13(r), 2) for r in (2.0, 1.5))})
          for side, f in (("low", 0.6), ("high", 1.4))),
        *(Setting("candidate", f"depth22-dt10-profile-1.1{sfx}", {**DEEP_DT10, "time.t_end": t_end,
                  "start.kind": "profile"}, ratios=(1.1, 1.1), extends=ext,
                  per_ratio={"start.peclet": tuple(round(f * _paper_eq13(1.1), 2) for f in (0.6, 1.4))})
          for sfx, t_end, ext in (("", 3000.0, None), ("-long", 6000.0, "candidate-depth22-dt10-profile-1.1"),
                                  ("-vlong", 12000.0, "candidate-depth22-dt10-profile-1.1-long"))),
        # dt = t_c/5 at the paper's depth: the runs as the dt = t_c/10 ones above (three seeds at
        # 2.0 and 1.5 to 3000, ratio 1.1 to 8000), for a paper-depth preset at half the steps
        *(Setting("candidate", f"depth22-dt5-seed{k}", {**DEEP_DT5, "time.t_end": 3000.0,
                  **({"seed": k} if k else {})}, ratios=(2.0, 1.5)) for k in range(3)),
        Setting("candidate", "depth22-dt5-1.1-seed0", {**DEEP_DT5, "time.t_end": 8000.0}, ratios=(1.1,)),
        # is ratio 1.1 steady at 8000? The profile starts (to 6000) read 3.1-3.5, above the mixed
        # start's 2.76-2.90: they continued to 12000 (above), the mixed start at dt = t_c/5 to
        # 16000 and afresh at t_c/10 (seed 0) to 12000. All end at 2.73-2.93 (docs/trade.md)
        Setting("candidate", "depth22-dt5-1.1-long-seed0", {**DEEP_DT5, "time.t_end": 16000.0}, ratios=(1.1,),
                extends="candidate-depth22-dt5-1.1-seed0"),
        Setting("candidate", "depth22-dt10-1.1-vlong-seed0", {**DEEP_DT10, "time.t_end": 12000.0}, ratios=(1.1,)),
        # ratio 1.1 in the paper's own box at its depth (8757 flowing; run with --threads 2):
        # the reference the small ratios lack
        Setting("candidate", "depth22-dt10-box83-1.1", {**DEEP_BOX83, "time.t_end": 8000.0}, ratios=(1.1,)),
        # 2.40 at 8000, still rising 3% from 6000 (the 10 d_s box: 2.73-2.93): carried on
        Setting("candidate", "depth22-dt10-box83-1.1-long", {**DEEP_BOX83, "time.t_end": 12000.0}, ratios=(1.1,),
                extends="candidate-depth22-dt10-box83-1.1"),
        # 2.52 at 12000 (the 10 d_s box +8-16%): is the 20 d_s box (within 1.5% of the paper's at
        # 1.5 and 2.0) within 10% at 1.1 too? 2102 flowing, run with --threads 2
        Setting("candidate", "depth22-dt10-box20-1.1", {**DEEP_BOX20, "time.t_end": 12000.0}, ratios=(1.1,)),
        Setting("width", "0.25", analysis={"width": 0.25}, dem=False),
        Setting("width", "1.0", analysis={"width": 1.0}, dem=False),
        Setting("window", "50", analysis={"window_length": 50.0}, dem=False),
        Setting("window", "100", analysis={"window_length": 100.0}, dem=False),
        Setting("window", "200", analysis={"window_length": 200.0}, dem=False),
    )
    return Base("reduced", "paper", REDUCED_SCENE,
                "the paper preset in a 10 x 5 d_s box, 270 small (~10 d_s deep), t_c 0.02, mixed start, t = 500", s)


def _base_smoke():
    """A seconds-long check of the machinery (not a measurement)."""
    scene = {"box.length": 6.0, "particles.n_small": 60, "contact.t_c": 0.05, "start.kind": "mixed",
             "start.solid_fraction": 0.2, "time.t_end": 4.0, "time.output_interval": 0.25,
             "time.checkpoint_interval": 2.0}
    s = (Setting("base", "smoke", ratios=(1.5, 2.0)),
         Setting("dt", "t_c/25", {"time.dt_over_tc": 0.04}, ratios=(2.0,)),
         Setting("model", "normal", {"contact.model": "normal"}, ratios=(1.5, 2.0)),
         Setting("length", "6", {"time.t_end": 6.0}, ratios=(2.0,), extends="base"),
         Setting("width", "1.0", analysis={"width": 1.0}, dem=False),
         Setting("window", "2", analysis={"window_length": 2.0}, dem=False))
    return Base("smoke", "paper", scene, "machinery check only", s)


#: Settings whose realisations are pooled in the report: label -> {(knob, setting), ...}.
POOLS = {
    "base (all seeds)": {("base", "reduced"), ("seed", "1"), ("seed", "2"), ("seed", "3")},
    "dt t_c/25 (seeds 0, 1)": {("dt", "t_c/25"), ("candidate", "dt25-seed1")},
    "dt t_c/10 (all seeds)": {("dt", "t_c/10"), ("candidate", "dt10-seed1"), ("candidate", "dt10-seed2"),
                              ("candidate", "dt10-seed3")},
    "depth 22 d_s (seeds 0-2)": {("depth", "22"), ("depth", "22-seed1"), ("depth", "22-seed2")},
    "depth 22 d_s at dt t_c/10 (seeds 0-2)": {("candidate", f"depth22-dt10-seed{k}") for k in range(3)},
    "quick preset (seeds 0-3)": {("quick", f"seed{k}{r}") for k in range(4) for r in ("", "-1.1")},
}

BASES = {"paper": _base_paper, "reduced": _base_reduced, "smoke": _base_smoke}


def get_base(name) -> Base:
    if name not in BASES:
        raise SystemExit(f"--base {name!r}: must be one of {', '.join(BASES)}")
    return BASES[name]()


def sweep_table(base: Base, setting: Setting) -> dict:
    """The SWEEP.toml table of one DEM setting (size ratio swept, the rest fixed)."""
    if setting.preset is not None:
        scene = dict(setting.scene)
        preset = setting.preset
    else:
        scene = {**base.scene, **setting.scene}
        preset = base.preset
    nested = {}
    for k, v in scene.items():
        if "." not in k:  # seed
            nested[k] = v
            continue
        sec, key = k.split(".", 1)
        nested.setdefault(sec, {})[key] = v
    swept = {"size_ratio": [float(r) for r in setting.ratios]}
    for k, values in setting.per_ratio.items():
        if len(values) != len(setting.ratios):
            raise ValueError(f"setting {setting.name}: per_ratio[{k!r}] needs one value per ratio")
        swept[k] = list(values)
    out = {"preset": preset, "mode": "zip" if setting.per_ratio else "grid", "out": setting.name,
           "sweep": swept}
    if nested:
        out["scene"] = nested
    return out


def _toml(table: dict) -> str:
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else repr(v)

    lines = [f"{k} = {val(v)}" for k, v in table.items() if not isinstance(v, dict)]
    for sec in ("sweep", "scene", "analysis"):
        if sec not in table:
            continue
        lines += ["", f"[{sec}]"]
        for k, v in table[sec].items():
            if isinstance(v, dict):
                lines += [f"{k}.{kk} = {val(vv)}" for kk, vv in v.items()]
            else:
                lines.append(f"{k} = {val(v)}")
    return "\n".join(lines) + "\n"


def write_tomls(base: Base, out: Path) -> dict:
    """Write OUT/tomls/NAME.toml for every DEM setting; returns {name: path}."""
    from compare.sweep_spec import load_spec

    d = out / "tomls"
    d.mkdir(parents=True, exist_ok=True)
    paths = {}
    for s in base.settings:
        if not s.dem:
            continue
        p = d / f"{s.name}.toml"
        p.write_text(f"# dem_trade.py --base {base.name}: knob {s.knob} = {s.label}\n" + _toml(sweep_table(base, s)))
        load_spec(str(p))  # validated at once
        paths[s.name] = p
    return paths


def plan(base: Base, rate: float):
    from compare.sweep_spec import load_spec

    import tempfile

    rows, total = [], 0.0
    with tempfile.TemporaryDirectory() as tmp:
        paths = write_tomls(base, Path(tmp))
        for s in base.settings:
            if not s.dem:
                continue
            spec = load_spec(str(paths[s.name]))
            for name, sc in spec.scenes().items():
                steps = round(sc.time.t_end / sc.dt)
                ps = steps * sc.n_flowing
                total += ps
                rows.append((s.name, sc.particles.size_ratio, sc.n_flowing, steps, ps, ps / rate / 60))
    print(f"base {base.name}: {base.note}")
    print(f"{'setting':34s} ratio  flowing      steps  particle-steps  min(1 core @ {rate:.3g}/s)")
    for r in rows:
        print(f"{r[0]:34s} {r[1]:5.2f} {r[2]:8d} {r[3]:10d} {r[4]:15.3g} {r[5]:10.1f}")
    print(f"total: {len(rows)} runs, {total:.3g} particle-steps, {total / rate / 60:.0f} min "
          f"({total / rate / 3600:.1f} h) of one core at {rate:.3g} particle-steps/s")


# ----------------------------------------------------------------------------- running
def _timed_task(scene, run_dir, threads, *, width=0.5, dz=0.1):
    """compare.reproduce.run_task, plus the worker's CPU seconds."""
    from compare.reproduce import run_task

    c0 = time.process_time()
    value = run_task(scene, run_dir, threads, width=width, dz=dz)
    value = dict(value)
    value["cpu_s"] = time.process_time() - c0
    return value


class _LoadSampler:
    """Mean 1-minute load average of the machine while a sweep runs (every 15 s)."""

    def __init__(self, every=15.0):
        self.every, self.samples = every, []
        self._stop = threading.Event()

    def _read(self):
        try:
            with open("/proc/loadavg") as f:
                self.samples.append(float(f.read().split()[0]))
        except OSError:
            pass

    def _loop(self):
        while not self._stop.wait(self.every):
            self._read()

    def __enter__(self):
        self._read()
        self._t = threading.Thread(target=self._loop, daemon=True)
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._read()
        return False


def run(base: Base, out: Path, only=None, workers=1, threads=1):
    from compare.reproduce import sweep
    from compare.sweep_spec import load_spec

    paths = write_tomls(base, out)
    for s in base.settings:
        if not s.dem or (only and s.name not in only and s.knob not in only):
            continue
        spec = load_spec(str(paths[s.name]))
        task = functools.partial(_timed_task, width=spec.preset.width, dz=spec.preset.dz)
        if s.extends:
            _seed_resume(out, s, spec)
        t0 = time.time()
        print(f"dem_trade: {s.name} ({len(spec.points)} runs) from {time.strftime('%H:%M:%S')}", flush=True)
        with _LoadSampler() as load:
            rep = sweep(spec, out / s.name, workers=workers, threads_per_run=threads, task=task,
                        progress=False, fit_unsteady=True)
        rec = {"setting": s.name, "start": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t0)),
               "wall_s": time.time() - t0, "load_mean": sum(load.samples) / max(1, len(load.samples)),
               "load_max": max(load.samples, default=math.nan),
               "runs": [{"name": r.name, "ok": r.ok, "reused": r.reused, "elapsed": r.elapsed,
                         "error": r.error} for r in rep.runs]}
        with open(out / "ledger.jsonl", "a") as f:
            f.write(json.dumps(rec) + "\n")


def _seed_resume(out: Path, s: Setting, spec):
    """Copy the finished runs of ``s.extends`` into this setting's run directories, so that
    ``dem.simulate`` resumes them from their checkpoint (the scenes differ only in t_end)."""
    import shutil

    import dem
    from compare.sweep import scene_key

    sources = {}
    for d in glob.glob(str(out / s.extends / "runs" / "*")):
        try:
            sc = dem.Scene.from_toml(os.path.join(d, "scene.toml"))
        except Exception:  # noqa: BLE001
            continue
        sources[sc.replace(time={"t_end": 0.0})] = d
    for name, scene in spec.scenes().items():
        target = out / s.name / "runs" / f"{name}-{scene_key(scene)}"
        src = sources.get(scene.replace(time={"t_end": 0.0}))
        if target.exists() or src is None:
            continue
        shutil.copytree(src, target, ignore=shutil.ignore_patterns("sweep.json", "profiles.nc", "figures"))
        print(f"dem_trade: {target.name} continues {src}", flush=True)


# ----------------------------------------------------------------------------- report
def _dem_seconds(run_dir):
    """Seconds of DEM stepping from the run's log.txt ('N steps in X s' lines)."""
    total = 0.0
    try:
        for line in open(os.path.join(run_dir, "log.txt")):
            if " steps in " in line and line.rstrip().endswith(" s"):
                total += float(line.rsplit(" steps in ", 1)[1].split()[0])
    except OSError:
        return math.nan
    return total


def _run_facts(run_dir):
    """Wall (task) seconds, CPU seconds, steps, flowing particles of a finished run."""
    import dem

    facts = {"elapsed_s": math.nan, "cpu_s": math.nan, "steps": math.nan, "n_flowing": math.nan,
             "dem_s": _dem_seconds(run_dir)}
    try:
        rec = json.load(open(os.path.join(run_dir, "sweep.json")))
        facts["elapsed_s"] = rec.get("elapsed", math.nan)
        v = rec.get("value") or {}
        facts["cpu_s"] = v.get("cpu_s", math.nan)
        facts["steps"] = v.get("steps", math.nan)
    except (OSError, ValueError):
        pass
    try:
        facts["n_flowing"] = dem.Scene.from_toml(os.path.join(run_dir, "scene.toml")).n_flowing
    except Exception:  # noqa: BLE001
        pass
    return facts


def _rows_of(out: Path, s: Setting):
    import pandas as pd

    csv = out / s.name / "results.csv"
    if not csv.exists():
        return []
    frame = pd.read_csv(csv)
    rows = []
    for rec in frame.to_dict("records"):
        run_dirs = glob.glob(str(out / s.name / "runs" / f"{rec['run']}-*"))
        facts = _run_facts(run_dirs[0]) if run_dirs else {}
        rows.append({"knob": s.knob, "setting": s.label, **rec, **facts,
                     "run_dir": run_dirs[0] if run_dirs else ""})
    return rows


def _reanalyse(base: Base, out: Path, s: Setting, base_rows):
    """An analysis-only setting on the base runs (no new DEM): width or window length."""
    import dem
    from compare.presets import get_preset
    from compare.reproduce import analyse_profiles

    preset = get_preset(base.preset)
    rows = []
    for br in base_rows:
        if not br.get("run_dir"):
            continue
        width = s.analysis.get("width", preset.width)
        ds = dem.profiles(br["run_dir"], width=width, dz=preset.dz, save=False)
        p = preset
        extra = 1.0
        if "window_length" in s.analysis:
            t0 = br["window_start"]
            t1 = min(float(ds.t.values[-1]), t0 + s.analysis["window_length"])
            p = preset.replace(window=(t0, t1))
            extra = t1 / float(ds.t.values[-1])  # a run could stop at t1
        a = analyse_profiles(ds, p, size_ratio=br["size_ratio"], name=br["run"], fit_unsteady=True)
        row = {"knob": s.knob, "setting": s.label, **a.row}
        for k in ("elapsed_s", "cpu_s", "steps", "dem_s", "n_flowing", "run_dir"):
            row[k] = br.get(k)
        if "window_length" in s.analysis:  # the run needed only to reach t1: cost scaled (estimate)
            for k in ("elapsed_s", "cpu_s", "steps", "dem_s"):
                row[k] = row[k] * extra if row[k] is not None else math.nan
            row["note"] = f"window [{p.window[0]:g}, {p.window[1]:g}]; cost scaled to a run ending at {p.window[1]:g}. " + row["note"]
        if "width" in s.analysis:  # the base's steady window, the other width
            pass
        rows.append(row)
    return rows


def settings_name(row):
    return "base" if row["knob"] == "base" else re.sub(r"[^A-Za-z0-9._+-]", "_", f"{row['knob']}-{row['setting']}")


def _ledger_load(out: Path) -> dict:
    """Setting -> mean load average during its last sweep that ran something (ledger.jsonl)."""
    load = {}
    try:
        for line in open(out / "ledger.jsonl"):
            rec = json.loads(line)
            if any(not r["reused"] for r in rec["runs"]):
                load[rec["setting"]] = rec["load_mean"]
    except OSError:
        pass
    return load


def _compaction(run_dir, t_min=100.0):
    """(max - min) / median of the centre of mass of all flowing particles after t_min."""
    import dem
    import numpy as np

    try:
        ds = dem.profiles(run_dir)
    except Exception:  # noqa: BLE001
        return math.nan, None
    c = ds["com_all"].sel(t=slice(t_min, None)).values
    if c.size < 2:
        return math.nan, ds
    return float((np.nanmax(c) - np.nanmin(c)) / np.nanmedian(c)), ds


def report(base: Base, out: Path, img_dir: Path):
    import numpy as np
    import pandas as pd

    settings = {s.name: s for s in base.settings}
    rows = []
    base_rows = _rows_of(out, settings["base"])
    rows += base_rows
    for s in base.settings:
        if s.knob == "base":
            continue
        got = _rows_of(out, s) if s.dem else (_reanalyse(base, out, s, base_rows) if base_rows else [])
        if s.extends:  # its cost includes the run it continued
            src = {round(r["size_ratio"], 6): r for r in rows if settings_name(r) == s.extends}
            for r in got:
                b = src.get(round(r["size_ratio"], 6))
                for k in ("elapsed_s", "cpu_s"):
                    r[k] = (r.get(k) or math.nan) + (b.get(k) if b else math.nan)
                r["note"] = f"continues the {s.extends} run from its end; cost of both. " + str(r.get("note", ""))
        rows += got
    if not rows:
        raise SystemExit(f"report: no results under {out}")
    # the reference: the mean P_s of the base's realisations (the base and the `seed` settings)
    ref = {}
    for r in rows:
        if r["knob"] in ("base", "seed") and np.isfinite(r["peclet"]):
            ref.setdefault(round(r["size_ratio"], 6), []).append(r["peclet"])
    ref = {k: float(np.mean(v)) for k, v in ref.items()}
    for r in rows:
        pref = ref.get(round(r["size_ratio"], 6), math.nan)
        r["ref_peclet"] = pref
        r["error"] = (r["peclet"] - pref) / pref if pref and np.isfinite(pref) else math.nan
        r["particle_steps"] = (r.get("steps") or math.nan) * (r.get("n_flowing") or math.nan)
        r["minutes"] = (r.get("elapsed_s") or math.nan) / 60.0
        r["cpu_min"] = (r.get("cpu_s") or math.nan) / 60.0
        ts, te = r.get("steady_time", math.nan), r.get("t_end", math.nan)
        r["minutes_to_steady"] = r["minutes"] * ts / te if np.isfinite(ts) and te else math.nan
    load = _ledger_load(out)
    for r in rows:
        src = "base" if r["knob"] in ("width", "window") else settings_name(r)
        r["load_mean"] = load.get(src, math.nan)
    frame = pd.DataFrame(rows)
    cols = ["knob", "setting", "size_ratio", "peclet", "peclet_ci_low", "peclet_ci_high", "ref_peclet",
            "error", "steady", "steady_time", "t_end", "velocity", "status", "particle_steps", "steps",
            "n_flowing", "elapsed_s", "dem_s", "cpu_s", "minutes", "minutes_to_steady", "peclet_dense",
            "phi0", "surface", "load_mean", "note", "run_dir"]
    frame = frame[[c for c in cols if c in frame.columns]]
    frame.to_csv(out / "trade.csv", index=False, float_format="%.6g")

    # compaction of each contact model (the paper: 'normal' shows occasional 15 % compactions)
    comp = {}
    for r in rows:
        if r["knob"] in ("base", "model") and r.get("run_dir"):
            comp[(r["knob"] if r["knob"] == "model" else "base", r["setting"], r["size_ratio"])] = _compaction(r["run_dir"])

    md = ["| knob | setting | d_l/d_s | P_s [95%] | error vs reference | steady from | status | particle-steps | wall min (CPU min) | load |",
          "|---|---|---|---|---|---|---|---|---|---|"]

    def fmt(x, f="{:.3g}"):
        return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f.format(x)

    for r in rows:
        ps = f"{fmt(r['peclet'])} [{fmt(r['peclet_ci_low'])}, {fmt(r['peclet_ci_high'])}]"
        err = fmt(100 * r["error"], "{:+.0f} %")
        st = fmt(r.get("steady_time"), "{:.0f}") if r.get("steady") else "not by " + fmt(r.get("t_end"), "{:.0f}")
        cpu = r.get("cpu_s")
        mins = f"{fmt(r['minutes'], '{:.1f}')} ({fmt((cpu or math.nan) / 60, '{:.1f}')})"
        md.append(f"| {r['knob']} | {r['setting']} | {r['size_ratio']:g} | {ps} | {err} | {st} | {r['status']} | "
                  f"{fmt(r['particle_steps'], '{:.2g}')} | {mins} | {fmt(r['load_mean'], '{:.1f}')} |")
    md += ["", "Pooled realisations (mean P_s of the settings named; error against the reference, "
           "the mean of the base's realisations):", "",
           "| pool | d_l/d_s | P_s of each | mean | error |", "|---|---|---|---|---|"]
    for label, members in POOLS.items():
        for ratio in sorted(ref):
            vals = [r["peclet"] for r in rows if (r["knob"], r["setting"]) in members
                    and round(r["size_ratio"], 6) == ratio and np.isfinite(r["peclet"])]
            if len(vals) < 2:
                continue
            m = float(np.mean(vals))
            md.append(f"| {label} | {ratio:g} | {', '.join(fmt(v) for v in vals)} | {fmt(m)} | "
                      f"{fmt(100 * (m / ref[ratio] - 1), '{:+.0f} %')} |")
    md += ["", "Compaction, (max - min) / median of the centre of mass of all flowing particles after t = 100:", ""]
    md += [f"- {k[1]} at {k[2]:g}: {fmt(v[0] * 100, '{:.1f}')} %" for k, v in comp.items()]
    (out / "trade.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))

    _plots(rows, comp, img_dir, base)


def _plots(rows, comp, img_dir: Path, base: Base):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401
    import numpy as np

    img_dir.mkdir(parents=True, exist_ok=True)
    colors = {1.1: "tab:blue", 1.5: "tab:orange", 2.0: "tab:green"}
    markers = {"base": "*", "seed": "*", "dt": "o", "tc": "s", "box": "D", "start": "^", "model": "v",
               "width": "x", "window": "+", "quick": "P", "candidate": "X", "length": "h"}
    ratios = sorted({round(r["size_ratio"], 6) for r in rows})
    fig, axes = plt.subplots(2, len(ratios), figsize=(3.6 * len(ratios), 6.4), dpi=90, squeeze=False,
                             sharey=True)
    for col, ratio in enumerate(ratios):
        for row_i, (xkey, xlab) in enumerate((("minutes", "wall"), ("cpu_min", "CPU"))):
            ax = axes[row_i][col]
            ref = next((r for r in rows if r["knob"] == "base" and round(r["size_ratio"], 6) == ratio), None)
            if ref is not None and np.isfinite(ref["peclet"]) and ref["peclet"] > 0:
                lo = 100 * (ref["peclet_ci_low"] / ref["ref_peclet"] - 1)
                hi = 100 * (ref["peclet_ci_high"] / ref["ref_peclet"] - 1)
                ax.axhspan(lo, hi, color="0.9", zorder=0, label="base 95%")
            ax.axhspan(-10, 10, fill=False, ls="--", ec="0.5", lw=0.8, zorder=0)
            for r in rows:
                if round(r["size_ratio"], 6) != ratio:
                    continue
                x = r.get(xkey, math.nan)
                y = 100 * r["error"]
                if not (np.isfinite(x) and np.isfinite(y)):
                    continue
                lo, hi = (100 * (r[k] / r["ref_peclet"] - 1) for k in ("peclet_ci_low", "peclet_ci_high"))
                m = markers.get(r["knob"], "o")
                c = "k" if r["knob"] in ("base", "seed") else ("tab:red" if r["knob"] in ("quick", "candidate") else "tab:blue")
                face = "none" if not r.get("steady") else c
                ax.errorbar([x], [y], yerr=[[max(0, y - lo)], [max(0, hi - y)]], fmt="none", ecolor=c,
                            elinewidth=0.6, alpha=0.6)
                if m in ("x", "+"):
                    ax.scatter([x], [y], marker=m, s=40, color=c)
                else:
                    ax.scatter([x], [y], marker=m, s=40, facecolors=face, edgecolors=c)
                if r["knob"] not in ("width", "window"):
                    ax.annotate(f"{r['knob']} {r['setting']}", (x, y), fontsize=5.5, xytext=(3, 2),
                                textcoords="offset points")
            ax.set_xscale("log")
            ax.set_ylim(-50, 50)
            ax.xaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            ax.set_xlabel(f"{xlab} time of the run [min, one core]", fontsize=8)
            if col == 0:
                ax.set_ylabel("P_s / P_s(base) - 1 [%]", fontsize=8)
            ax.set_title(f"d_l/d_s = {ratio:g}", fontsize=8)
            ax.tick_params(labelsize=7)
    for k, m in markers.items():
        axes[0][-1].scatter([], [], marker=m, color="k", label=k)
    axes[0][-1].legend(fontsize=5.5, ncol=2, loc="best")
    fig.suptitle(f"DEM speed-accuracy trade, base '{base.name}': P_s against cost. 0 = the mean of the base's "
                 "realisations (black stars); bars: each setting's 95% interval;\ngrey: the seed-0 base run's interval; "
                 "dashed: +-10%; hollow: not steady (fitted over the last quarter); axis clipped at +-50%",
                 fontsize=7.5)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(img_dir / "trade_error_vs_wall.png")
    plt.close(fig)

    if comp:
        ratios = sorted({k[2] for k in comp})
        fig, axes = plt.subplots(2, len(ratios), figsize=(3.2 * len(ratios), 5.4), dpi=100, squeeze=False)
        for col, ratio in enumerate(ratios):
            ax, ax2 = axes[0][col], axes[1][col]
            for (kind, setting, rr), (c, ds) in comp.items():
                if rr != ratio or ds is None:
                    continue
                lab = "friction (base)" if kind == "base" else setting
                sel = ds.sel(t=slice(10, None))
                ax.plot(sel.t.values, sel["com_all"].values, lw=0.8, label=f"{lab}: {100 * c:.0f} %")
                vol = sel["volume"].fillna(0.0)
                speed = (sel["velocity_x"].fillna(0.0) * vol).sum("z") / vol.sum("z")
                ax2.plot(sel.t.values, speed.values, lw=0.8, label=lab)
            ax.set_title(f"d_l/d_s = {ratio:g}", fontsize=8)
            ax.set_ylabel("centre of mass, all [d_s]", fontsize=8)
            ax.legend(fontsize=6)
            ax2.set_yscale("log")
            ax2.set_xlabel("t [sqrt(d_s/g)]", fontsize=8)
            ax2.set_ylabel("mean down-slope speed [sqrt(g d_s)]", fontsize=8)
            for a in (ax, ax2):
                a.tick_params(labelsize=7)
        fig.tight_layout()
        fig.savefig(img_dir / "trade_model_com.png")
        plt.close(fig)

    # the two starts: gap between the large and small centres of mass against time
    import dem

    show = [r for r in rows if r["knob"] in ("base", "seed", "start") and r.get("run_dir")]
    if any(r["knob"] == "start" for r in show):
        ratios = sorted({round(r["size_ratio"], 6) for r in show})
        fig, axes = plt.subplots(1, len(ratios), figsize=(3.2 * len(ratios), 3.0), dpi=100, squeeze=False)
        for ax, ratio in zip(axes[0], ratios):
            top = 0.0
            for r in show:
                if round(r["size_ratio"], 6) != ratio:
                    continue
                ds = dem.profiles(r["run_dir"])
                gap = (ds["com_large"] - ds["com_small"]).sel(t=slice(20, None))
                top = max(top, float(gap.max()))
                lab = {"base": "mixed (base)", "seed": "mixed, seed 1"}.get(r["knob"], r["setting"])
                st = f", steady from {r['steady_time']:.0f}" if r.get("steady") else ", not steady"
                ax.plot(ds.t.values, ds["com_large"].values - ds["com_small"].values, lw=0.8,
                        label=f"{lab}: P_s {r['peclet']:.3g}{st}")
            ax.set_xlim(left=0)
            ax.set_title(f"d_l/d_s = {ratio:g}", fontsize=8)
            ax.set_xlabel("t [sqrt(d_s/g)]", fontsize=8)
            ax.set_ylabel("COM large - COM small [d_s]", fontsize=8)
            ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]), top=top + 0.5)
            ax.legend(fontsize=5.5)
            ax.tick_params(labelsize=7)
        fig.tight_layout()
        fig.savefig(img_dir / "trade_start_com.png")
        plt.close(fig)


# ----------------------------------------------------------------------------- command line
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("plan", "write", "run", "report"))
    ap.add_argument("--base", default="reduced", help="paper | reduced (default reduced)")
    ap.add_argument("--out", default=os.path.join(ROOT, "runs", "trade"))
    ap.add_argument("--only", nargs="*", help="knobs (dt, tc, ...) or setting names (dt-t_c_25, ...) to run; default all")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rate", type=float, default=DEFAULT_RATE, help="particle-steps/s for plan")
    ap.add_argument("--img-dir", default=os.path.join(ROOT, "docs", "img"))
    args = ap.parse_args(argv)
    base = get_base(args.base)
    out = Path(args.out) / args.base
    if args.action == "plan":
        plan(base, args.rate)
    elif args.action == "write":
        for name, p in write_tomls(base, out).items():
            print(p)
    elif args.action == "run":
        run(base, out, only=set(args.only or ()), workers=args.workers, threads=args.threads)
    else:
        report(base, out, Path(args.img_dir))


if __name__ == "__main__":
    main()
