"""The presets of ``segcal reproduce``: which scenes are run and how they are analysed.

A :class:`Preset` fixes, for the ten size ratios d_l / d_s = 1.1 ... 2.0 of the paper, the
DEM scene (box, particle count, contact stiffness, start, run length, output cadence) and the
analysis (coarse-graining width, steady-state test, averaging window, interval blocks, which
ratios each figure shows).

- ``quick`` (the default, the README's main job): a small, short, softer version of the
  paper's chute (its caption's contact law at t_c 0.02, dt = t_c/10, a 10 x 5 d_s box 14 d_s
  deep: 400 small particles, the paper ~22 d_s), with run lengths (``QUICK_T_END``: t = 1000 at
  ratios 1.7-2.0 to 6000 at 1.1) at which every ratio reaches its steady state, and a run whose
  P_s still creeps through its window carried once 1.5x further (``extend = 1``): the whole
  figure set in ~12 minutes on 2 cores, every P_s within 0.92-1.08 of the caption's contact law
  (the stand-in for ``paper``: docs/trade.md, "The caption's law carried once more"; timings in
  docs/reproduce.md). Measured as ``depth14`` before it became ``quick`` on 2026-12-24.
- ``depth10``: ``quick`` until 2026-12-24 (every measurement in the docs named quick and dated
  before then is of it): quick's box 10 d_s deep (270 small particles), 4000 at ratio 1.1;
  6-10 min on 2 cores, P_s 1.02-1.32 of the caption's law (a half-depth flow segregates more).
- ``paper-depth``: depth10's chute at the paper's depth (600 small particles, ~22 d_s) with the
  run lengths that depth needs (t = 3000 at ratio 2 to 8000 at 1.1): P_s within a few per
  cent of the paper's at 1.5 and 2.0 (docs/trade.md; its 10 d_s box reads 7-9% above the
  paper's 83.3 d_s box there, 8-16% at 1.1), 34 minutes end to end on 2 cores
  (measured; two complete realisations in docs/reproduce.md: P_max within 2%, k within 7% of the paper's).
- ``paper-depth-box20``: ``paper-depth`` in a 20 x 5 d_s box (1200 small particles): 67
  minutes end to end on 2 cores, all ten ratios steady, P_s within 3-7% of the paper's 83.3 d_s
  box at 1.1, 1.5 and 2.0 (where that box was run) and ~6% below ``paper-depth``'s
  (docs/reproduce.md).
- ``depth14-box20``, ``depth18-box20``: depth10's chute 14 and ~17.5 d_s deep in a 20 x 5 d_s
  box with depth10's run lengths: 15.5 min on 2 cores and P_s 0.99-1.15 of ``paper-depth-box20``
  (three seeds' means), and 1.3-1.7x that time with 0.92-1.07 (three seeds; docs/trade.md).
- ``depth18-box20-tc01``: ``depth18-box20`` at t_c 0.01, the caption's contact law stiff
  enough (0.005 reads the same at ratio 1.5), with longer runs (``TC01_T_END``): about an hour
  on 2 cores, P_max 7.84 and 8.06 (two seeds), the t_c 0.02 presets 0.81-1.34 of it ratio by
  ratio (docs/trade.md, "The caption's law at every ratio").
- ``paper``: the paper's chute with the contact law of its Table 1 caption (r_c 0.6,
  t_c 0.005, mu 0.5), see DESIGN.md.
- ``paper-as-run``: the paper's chute with the contact law its authors' driver ran
  (k_n = 29 N/m, gamma = 1.17e-3 kg/s, mu 0.8), see DESIGN.md.

``depth10``'s values come from issue 7's trade study (docs/trade.md), whose reference is a
reduced chute (this scene at dt = t_c/50, four realisations), not the literal ``paper``
preset. Measured since: at the paper's depth and run long enough (t = 2500), the same chute
gives P_s 27% lower at ratio 2 (7.07 against 9.70) and 11% lower at 1.5, close to the
paper's own values, so depth10's P_s are those of a half-depth flow: with its measured run
lengths 9-56% above ``paper-depth-box20``'s (docs/reproduce.md); hence ``quick`` at 14 d_s.
Every preset but ``paper``, ``paper-as-run`` and ``depth18-box20-tc01`` runs the caption's
law at t_c 0.02, not its 0.005: measured since in ``depth18-box20``'s chute (two seeds a
point), t_c 0.005 and 0.01 give P_s ~20% higher at ratio 1.5 (+6% and -3% at 2.0) and softer
contacts 8-31% lower, so these presets read ~17% below the caption's law at 1.5
(docs/trade.md, "Contact stiffness at ~17.5 d_s"); their values are kept at 0.02, where their
P_s and run lengths were measured.
The run lengths (``PAPER_DEPTH_T_END``) are measured at every ratio in ``paper-depth``'s chute
(two complete sets and single long runs); ``paper`` and ``paper-as-run`` use them in the
paper's own box and contact laws, where they are not measured (PROVISIONAL: their
``Preset.provisional`` says so, and ``segcal reproduce`` prints it and writes it into
results.json).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

__all__ = ["Preset", "PRESETS", "RATIOS", "get_preset", "preset_names"]

#: The paper's size ratios d_l / d_s.
RATIOS = (1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0)


@dataclass(frozen=True)
class Preset:
    """One way of running and analysing the ten size ratios.

    Attributes
    ----------
    name : str
        ``quick``, ``paper``, ``paper-as-run`` (or any name for a custom preset).
    base : dem.Scene
        The scene of every run but for ``particles.size_ratio`` (see :meth:`scene`).
    ratios : tuple of float
        The size ratios d_l / d_s run (each its own scene).
    summary : str
        One line for reports.
    provisional : bool
        True while the values are placeholders awaiting issue 7's trade study.
    width, dz : float
        Coarse-graining: Gaussian standard deviation and grid spacing [d_s] (eq. 5).
    kappa : float
        Cut-off of eqs. (11)-(12).
    n_blocks : int
        Time blocks of the averaging window for the P_s interval (:func:`compare.fit_profiles`).
    steady : dict
        Keywords of :func:`compare.steady_state` (``n_blocks``, ``min_tail``, ...).
    window : (float, float) or None
        Fixed averaging window [sqrt(d_s/g)]; None: from the steady time to the end of the run.
    snapshot_ratios, snapshot_times : tuple of float
        Fig. 2: rows (ratios) and columns (times, the nearest stored snapshot is drawn).
    com_ratios : tuple of float
        Fig. 3: the ratios whose centres of mass are drawn (the paper: 1.1, 1.3, 2.0).
    profile_ratios : tuple of float or None
        Fig. 4: the ratios whose profiles are drawn (None: all).
    fractions_ratio : float
        Fig. 5: the ratio whose volume fractions are drawn (the paper: 1.6).
    render_size : (int, int)
        Fig. 2: pixel size of one panel.
    t_end_by_ratio : dict
        ``{size_ratio: t_end}``: run lengths [sqrt(d_s/g)] that differ from ``base``'s
        ``time.t_end`` (the small ratios segregate slowly and need longer runs).
    extend : int
        ``segcal reproduce --extend``'s default: how many times a run that is not steady, whose
        window's halves differ, or whose interval rests on too few independent blocks, is
        carried 1.5x further (``compare.reproduce.needs_longer``).
    """

    name: str
    base: object
    ratios: tuple = RATIOS
    summary: str = ""
    provisional: bool = True
    width: float = 0.5
    dz: float = 0.1
    kappa: float = 0.01
    n_blocks: int = 5
    steady: dict = field(default_factory=lambda: {"n_blocks": 8, "min_tail": 0.25})
    window: tuple | None = None
    snapshot_ratios: tuple = (1.1, 1.5, 2.0)
    snapshot_times: tuple = (1.0, 5.0, 60.0)
    com_ratios: tuple = (1.1, 1.3, 2.0)
    profile_ratios: tuple | None = None
    fractions_ratio: float = 1.6
    render_size: tuple = (900, 540)
    t_end_by_ratio: dict = field(default_factory=dict)
    extend: int = 0

    def __post_init__(self):
        import dem

        if not isinstance(self.base, dem.Scene):
            raise ValueError(f"preset.base: must be a dem.Scene, got {type(self.base).__name__}")
        ratios = tuple(float(r) for r in self.ratios)
        if not ratios:
            raise ValueError("preset.ratios: must hold at least one size ratio")
        if len(set(round(r, 9) for r in ratios)) != len(ratios):
            raise ValueError(f"preset.ratios = {ratios}: must be distinct")
        for r in ratios:
            self.base.replace(particles={"size_ratio": r})  # validates (ValueError names the key)
        object.__setattr__(self, "ratios", ratios)
        lengths = {}
        for r, t_end in dict(self.t_end_by_ratio).items():
            r = float(r)
            if not any(abs(r - q) < 1e-9 for q in ratios):
                raise ValueError(f"preset.t_end_by_ratio: size ratio {r:g} is not one of preset.ratios {ratios}")
            try:
                self.base.replace(particles={"size_ratio": r}, time={"t_end": t_end})
            except ValueError as err:
                raise ValueError(f"preset.t_end_by_ratio[{r:g}]: {err}") from None
            lengths[round(r, 9)] = float(t_end)
        object.__setattr__(self, "t_end_by_ratio", lengths)
        if isinstance(self.extend, bool) or not isinstance(self.extend, int) or self.extend < 0:
            raise ValueError(f"preset.extend = {self.extend!r}: must be an integer >= 0")
        if isinstance(self.n_blocks, bool) or not isinstance(self.n_blocks, int) or self.n_blocks < 1:
            raise ValueError(f"preset.n_blocks = {self.n_blocks!r}: must be an integer >= 1")
        if not (0 < self.width and 0 < self.dz):
            raise ValueError(f"preset.width, preset.dz = {self.width!r}, {self.dz!r}: must be > 0")
        if self.window is not None:
            lo, hi = (float(v) for v in self.window)
            if not lo < hi:
                raise ValueError(f"preset.window = {self.window!r}: must be (t_start, t_end), t_start < t_end")

    def scene(self, size_ratio: float):
        """The scene of one run: ``base`` with ``particles.size_ratio = size_ratio`` (and its
        ``t_end_by_ratio`` run length, if any)."""
        r = float(size_ratio)
        t_end = self.t_end_by_ratio.get(round(r, 9))
        scene = self.base.replace(particles={"size_ratio": r})
        return scene if t_end is None else scene.replace(time={"t_end": t_end})

    def scenes(self, realisations: int = 1) -> dict:
        """``{"ratio1.1": scene, ...}``: the runs of this preset, named for :func:`run_sweep`.

        ``realisations`` > 1: that many runs per ratio, seeds ``base.seed``, ``base.seed + 1``,
        ... (``{"ratio1.1-seed0": ..., "ratio1.1-seed1": ...}``; see compare.realisations).
        """
        from compare.realisations import realisation_scenes

        return realisation_scenes({run_name(r): self.scene(r) for r in self.ratios}, realisations)

    def replace(self, **changes) -> "Preset":
        """A copy with some attributes changed (``base`` may be a dict of Scene parts)."""
        if isinstance(changes.get("base"), dict):
            changes["base"] = self.base.replace(**changes["base"])
        if "ratios" in changes and "t_end_by_ratio" not in changes:   # keep the lengths of the ratios kept
            kept = [round(float(r), 9) for r in changes["ratios"]]
            changes["t_end_by_ratio"] = {r: t for r, t in self.t_end_by_ratio.items() if r in kept}
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON-ready description (the base scene as a dict)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["base"] = self.base.to_dict()
        out["t_end_by_ratio"] = {f"{r:g}": t for r, t in self.t_end_by_ratio.items()}
        return out


def run_name(size_ratio: float) -> str:
    """The run's name in the sweep: ``ratio1.1`` ... ``ratio2.0`` (more digits when needed)."""
    r = float(size_ratio)
    return f"ratio{r:.1f}" if abs(r - round(r, 1)) < 1e-9 else f"ratio{r:g}"


# ----------------------------------------------------------------------------- the presets
#: depth10's run lengths by size ratio (t_end; time.t_end = 1000 at the other ratios), measured
#: (as quick's, when depth10 was quick) on two realisations of its chute carried to
#: t = 1500-5000 (docs/trade.md, "quick's run lengths"): at each ratio both runs are steady by
#: these lengths and their P_s within 8% of the longest cut's. The earlier 500 (1000 at 1.1,
#: 1.2) left 1.1-1.3 and sometimes 1.4, 1.5 not steady, and read 6% low on average (up to 15%)
#: at 1.7-2.0, where the steady test passed at 500 on what looks like a creep.
DEPTH10_T_END = {1.1: 4000.0, 1.2: 2500.0, 1.3: 2000.0, 1.4: 2000.0, 1.5: 1500.0, 1.6: 1500.0}


def _depth10():
    import dem

    # Chosen from issue 7's trade study (docs/trade.md): the study's reduced base -- the
    # caption's contact law (r_c 0.6, mu 0.5) with t_c = 0.02 instead of 0.005, a 10 x 5 d_s
    # box (the paper: 83.3 x 5) holding about half the paper's depth (270 small particles:
    # ~10 d_s instead of ~22 d_s), the overlap-free mixed start -- with dt = t_c / 10
    # (the paper: t_c / 50): the cheapest setting measured whose P_s (four realisations) is
    # within 10% of the reference (four realisations of the base) at ratios 1.1, 1.5, 2.0
    # (-5%, +4%, -4%; -6%, +5%, -5% over the seven runs made since), compared at equal run
    # lengths. Single realisations of the base differ by 8-32% (sd), so 10% is at the level of
    # the run-to-run spread. Run lengths: DEPTH10_T_END.
    base = dem.Scene.paper(
        2.0,
        particles={"n_small": 270, "phi0": 0.5},
        box={"length": 10.0, "width": 5.0, "inclination": 25.0},
        contact={"t_c": 0.02},
        time={"dt_over_tc": 0.1, "t_end": 1000.0, "output_interval": 2.5, "checkpoint_interval": 50.0},
        # skin 0.3 d_s instead of 0.1: at dt = t_c/10 the list was rebuilt every 12 steps; with
        # 0.3 every 35, and a step costs 20-30% less (measured at ratios 1.1 and 2.0, idle
        # machine). Only the list changes, not the contacts or the physics.
        numerics={"skin": 0.3},
        start={"kind": "mixed", "solid_fraction": 0.2},
    )
    return Preset("depth10", base, provisional=False, summary=(
        "depth10 (quick until 2026-12-24; issue 7's trade study, docs/trade.md): the paper's caption "
        "contact law (r_c 0.6, mu 0.5) at t_c 0.02 with dt = t_c/10, 10 x 5 d_s box, 270 small particles (about half "
        "the paper's depth), mixed start, t = 1000 (ratios 1.7-2.0) to 4000 (1.1); its reference is "
        "this reduced chute at dt = t_c/50, not the literal paper preset. Its P_s are those of a "
        "half-depth flow: 9-56% above the paper's depth (docs/reproduce.md; --preset paper-depth "
        "or paper-depth-box20 for that, ~34 or ~67 min)"),
        t_end_by_ratio=DEPTH10_T_END,
        snapshot_times=(5.0, 50.0, 500.0),
        # one extension of the runs whose window's halves still differ (or not steady): at
        # these lengths 4 of 30 runs (three seeds) creep, and one extension settles them
        # (docs/reproduce.md, "Realisations"); end to end 7 min 11 s with it (one run extended)
        extend=1)


#: Run lengths [sqrt(d_s/g)] at the paper's depth (~22 d_s), from the trade study's long runs
#: (docs/trade.md, "Run length at the paper's depth": the 10 x 5 d_s chute at that depth,
#: whose centres of mass follow the paper preset's own runs in time): P_s levels off by
#: t ~ 1500-2000 at ratios 1.6-2.0 and ~2500 at 1.4 and 1.5, leaving a window of 1000 or
#: more; it is still rising at 3000 at 1.2 and 1.3 and at 4000 at 1.1. Checked since by two
#: complete ``paper-depth`` sets (docs/reproduce.md): steady from t = 5235 and 5695 (1.1),
#: 3370 and 2965 (1.2), 4270 and 2080 (1.3), 1040-2310 at 1.4-2.0, except one ratio-1.7 run
#: that drifted again over its last 750 (flagged, exit status 3); a third run at 1.1 was
#: steady from 5232.
PAPER_DEPTH_T_END = {1.1: 8000.0, 1.2: 7000.0, 1.3: 6000.0, 1.4: 4000.0, 1.5: 4000.0, 1.6: 3500.0,
                     1.7: 3000.0, 1.8: 3000.0, 1.9: 3000.0, 2.0: 3000.0}


def _paper_depth():
    # depth10's chute at the paper's depth (600 small in 10 x 5 d_s, ~22 d_s deep) with the run
    # lengths the long runs measured (PAPER_DEPTH_T_END; docs/trade.md): at 1.5 and 2.0 its
    # P_s (dt = t_c/10, skin 0.3, three seeds: 6.63, 7.20) are within 1-2% of the chute at t_c/50
    # and 1-3% of the paper's eq. (13); 34 min end to end on 2 cores (1.9e10 particle-steps at
    # 4.5-6e6/s a run two at a time, engine 2026.12.12-4; about 50 min with the engine before).
    # Skin 0.5 d_s instead of depth10's 0.3 (the widest the 5 d_s box allows at ratio 2): chosen
    # when the list was rebuilt every 9-20 steps (0.5 was 2-21% faster); with the shear-frame
    # rebuild test of engine 2026.12.12-4 the skin matters little (0.2-0.5 within the noise,
    # docs/dem.md). Kept so the preset's scenes, and their run keys, stay the same. Only the
    # list changes.
    q = _depth10()
    base = q.base.replace(particles={"n_small": 600}, numerics={"skin": 0.5},
                          time={"t_end": 3000.0, "output_interval": 5.0, "checkpoint_interval": 250.0})
    return Preset("paper-depth", base, summary=(
        "paper-depth (docs/trade.md): depth10's chute (caption law at t_c 0.02, dt = t_c/10, 10 x 5 "
        "d_s, mixed start; list skin 0.5) at the paper's depth, 600 small particles (~22 d_s), run lengths "
        "t = 3000 (ratio 2) to 8000 (1.1)"),
        t_end_by_ratio=PAPER_DEPTH_T_END, snapshot_times=(5.0, 50.0, 1000.0), provisional=False)


def _resized(preset, name, *, n_small, length, summary):
    """``preset`` with another number of small particles and box length, renamed."""
    base = preset.base.replace(particles={"n_small": n_small}, box={"length": length})
    return preset.replace(name=name, base=base, summary=summary)


def _paper_depth_box20():
    # paper-depth in a 20 x 5 d_s box (1200 small particles, the same depth): the box of the
    # trade study's runs that read within 1.5% (ratios 1.5, 2.0, two realisations each) and
    # +5% (1.1, one) of the paper's 83.3 x 5 box at that depth, where the 10 d_s box reads
    # +8-9% and +8-16% (docs/trade.md, "Not done"). Twice paper-depth's particles, the same
    # run lengths: all ten steady by them in the one complete set (docs/reproduce.md).
    return _resized(_paper_depth(), "paper-depth-box20", n_small=1200, length=20.0, summary=(
        "paper-depth-box20 (measured in docs/reproduce.md, chosen in docs/trade.md): paper-depth's "
        "chute (caption law at t_c 0.02, dt = t_c/10, mixed start, list skin 0.5) in a 20 x 5 d_s box, "
        "1200 small particles (~22 d_s deep), run lengths t = 3000 (ratio 2) to 8000 (1.1); ~67 min "
        "on 2 cores"))


#: quick's run lengths: depth10's, with 6000 at ratio 1.1 (at 14 d_s depth10's 4000 left 1.1 not
#: steady in the sixth session's seed 0; 6000 with the extension to 9000: steady).
QUICK_T_END = {**DEPTH10_T_END, 1.1: 6000.0}


def _quick():
    # depth10's chute (10 x 5 d_s box, caption law at t_c 0.02, dt = t_c/10) 14 d_s deep: 400
    # small particles instead of 270 (measured as the preset ``depth14`` until 2026-12-24).
    # Against the caption's contact law (depth18-box20-tc01's runs carried 1.5x further, two
    # seeds within 2.1% at nine ratios; docs/trade.md, "The caption's law carried once more"):
    # three seeds' means 0.96-1.03 at every ratio (mean 1.00), the nearest of any t_c 0.02
    # setting measured, because its three offsets nearly cancel (the 10 d_s box reads high,
    # +8-16% at 1.1, 8-9% at 1.5 and 2.0; 14 d_s reads high against the deep chute, ~6%; the soft
    # t_c 0.02 reads ~10% low). Single seeds: seed 0 (this preset's) 0.92-1.08 at every ratio,
    # seed 2 too (0.91-1.07), seed 1 0.85 at 1.3; the three combined at these lengths 0.98-1.03
    # (seed 2's 1.1 run not steady by 9000). Seed 0 end to end: 11 min 26 s on a 5.7e6 host
    # (13 min 29 s from an empty Numba cache), all ten steady (1.1 and 1.5 extended).
    q = _depth10()
    return q.replace(name="quick", base={"particles": {"n_small": 400}}, t_end_by_ratio=QUICK_T_END, summary=(
        "quick (docs/trade.md, 'The caption's law carried once more'): the paper's caption contact law "
        "(r_c 0.6, mu 0.5) at t_c 0.02 with dt = t_c/10, a 10 x 5 d_s box 14 d_s deep (400 small "
        "particles; the paper: 83.3 x 5, ~22 d_s), mixed start, t = 1000 (ratios 1.7-2.0) to 6000 (1.1) "
        "and one extension of a creeping run; ~12 min on 2 cores; P_s within 0.92-1.08 of the "
        "caption's contact law at t_c 0.01 (depth18-box20-tc01 carried on) at every ratio, three "
        "seeds' means 0.96-1.03"))


def _depth14_box20():
    # depth10's chute 14 d_s deep (800 small particles) in a 20 x 5 d_s box, depth10's run lengths
    # and extension (docs/trade.md, "P_s against the depth"): P_s stops changing with depth by
    # ~14 d_s (400 and 500 small in the 10 d_s box within 4% of 600 at ratios 1.5 and 2.0),
    # and the 20 d_s box takes away most of the 10 d_s box's offset from the paper's box.
    # Measured with two seeds: all ten steady at these lengths in both, none extended, 17 min
    # 10 s on 2 cores for one set (15 min 33 s end to end since the faster coarse-graining);
    # the means 0.99-1.13 of paper-depth-box20, 0.90-1.05 of the paper's eq. (13); eq. (13)
    # P_max 7.61, k 4.42. Against two seeds of paper-depth-box20: 0.98-1.09 at 1.1-1.9, 1.14 at
    # 2.0 (docs/trade.md: 14 d_s reads ~10% high towards 2.0). Outputs every 5 instead of
    # depth10's 2.5 (as paper-depth): the output interval leaves the trajectory as it is, and
    # the same two seeds' profiles taken every 5
    # give P_s within -1.4% to +0.8% of every 2.5's (rms 0.4%), intervals as wide, at half the
    # snapshots to write and coarse-grain (docs/trade.md, "Output interval on the 14 d_s
    # chute"; seed 0 again end to end: 24 min 24 s on a host 1.54x slower step for step). A
    # third seed (25 min 19 s on that host, 1.9 extended): the three seeds' means 0.99-1.15 of
    # paper-depth-box20, above 1.10 at 1.4, 1.9, 2.0 (docs/trade.md).
    p = _resized(_depth10(), "depth14-box20", n_small=800, length=20.0, summary=(
        "depth14-box20 (docs/trade.md, 'P_s against the depth'): depth10's chute (caption law at t_c "
        "0.02, dt = t_c/10, mixed start) 14 d_s deep in a 20 x 5 d_s box, 800 small particles, depth10's "
        "run lengths t = 1000 (ratios 1.7-2.0) to 4000 (1.1) and its one extension, outputs every 5; "
        "15.5 min on 2 cores (24-25 min on a host 1.5x slower), P_s within 0.99-1.15 of paper-depth-box20 "
        "(three seeds' means)"))
    return p.replace(base={"time": {"output_interval": 5.0}})


def _depth18_box20():
    # depth14-box20's chute ~17.5 d_s deep (1000 small particles): 14 d_s reads 8-14% above
    # paper-depth-box20 towards ratio 2.0 (a bias of the depth: every 14 d_s run at 2.0 lies
    # above every 22 d_s run). Measured with three seeds (docs/trade.md, "P_s against the
    # depth"): the means 0.92-1.07 of paper-depth-box20's two seeds at every ratio, eq. (13)
    # P_max 6.89, 6.82, 7.08 against its 6.99; one set scatters ~5% about that (seed 0
    # 0.91-1.08, seed 1 0.88-1.11, seed 2 0.90-1.04). The deeper flow segregates more slowly:
    # at depth10's run lengths 4, 6 and 0 of the ten runs were carried once 1.5x further, up to
    # 1.7x depth14-box20's particle-steps: 32 min 40 s end to end on a host where
    # depth14-box20 took 24 min 24 s. Lengths left at depth10's so the extension decides.
    return _resized(_depth14_box20(), "depth18-box20", n_small=1000, length=20.0, summary=(
        "depth18-box20 (docs/trade.md, 'P_s against the depth'): depth14-box20's chute (caption law "
        "at t_c 0.02, dt = t_c/10, mixed start, 20 x 5 d_s box) ~17.5 d_s deep, 1000 small particles, "
        "depth10's run lengths t = 1000 (ratios 1.7-2.0) to 4000 (1.1) and its one extension, outputs "
        "every 5; three seeds' mean within 0.92-1.07 of paper-depth-box20 at every ratio, ~1.3-1.7x "
        "depth14-box20's time"))


#: depth18-box20-tc01's run lengths: depth10's (``DEPTH10_T_END``) with the extensions its first two
#: seeds took, then carried 1.5x further (docs/trade.md, "The caption's law at every ratio"): at
#: depth10's lengths all twenty runs at t_c 0.01 still had their window's second half above the
#: first (halves z mean -1.6), and 1.5x further P_s rose 5.6% on average (seed 0).
TC01_T_END = {1.1: 9000.0, 1.2: 3750.0, 1.3: 3000.0, 1.4: 3000.0, 1.5: 3375.0, 1.6: 3375.0,
              1.7: 2250.0, 1.8: 1500.0, 1.9: 1500.0, 2.0: 1500.0}


def _depth18_box20_tc01():
    # depth18-box20 with the caption's contact law at t_c 0.01 instead of 0.02 (twice the
    # steps a time unit): the stand-in for the caption's law that a 2-core machine runs in
    # about an hour. In this chute t_c 0.005 and 0.01 agree at ratio 1.5 (7.34, 7.45) and both
    # read ~20% above 0.02 (docs/trade.md, "Contact stiffness at ~17.5 d_s"); measured at all
    # ten ratios with two seeds (docs/trade.md, "The caption's law at every ratio"), at depth10's
    # lengths and then at these (TC01_T_END), where the stiffer, slower flow is nearer its
    # steady state.
    p = _depth18_box20()
    return p.replace(name="depth18-box20-tc01", base=p.base.replace(contact={"t_c": 0.01}),
                     t_end_by_ratio=TC01_T_END, summary=(
        "depth18-box20-tc01 (docs/trade.md, 'The caption's law at every ratio'): depth18-box20 "
        "(~17.5 d_s deep, 20 x 5 d_s box, dt = t_c/10, one extension) with the caption's law at "
        "t_c 0.01, stiff enough that 0.005 reads the same at ratio 1.5, run lengths t = 1500 "
        "(ratios 1.8-2.0) to 9000 (1.1): the caption's law in about an hour on 2 cores"),
        provisional=False)


def _paper():
    import dem

    # The caption's contact law (Scene.paper), run lengths PAPER_DEPTH_T_END: ~3e7-8e7 steps
    # of 5600-9500 flowing particles per run at the caption's dt.
    base = dem.Scene.paper(2.0, time={"t_end": 3000.0, "output_interval": 10.0, "checkpoint_interval": 50.0})
    return Preset("paper", base, summary=(
        "paper (Table 1 caption): 83.3 x 5 d_s, 5000 small, r_c 0.6, t_c 0.005, mu 0.5, random "
        "start; run lengths t = 3000 (ratio 2) to 8000 (1.1) as paper-depth, PROVISIONAL in this box"),
        snapshot_times=(1.0, 5.0, 60.0), t_end_by_ratio=PAPER_DEPTH_T_END)


def _paper_as_run():
    import dem

    base = dem.Scene.paper_as_run(2.0, time={"t_end": 3000.0})  # outputs every 10
    return Preset("paper-as-run", base, summary=(
        "paper as run by its authors: 83.3 x 5 d_s, 5000 small, k_n 29 N/m, gamma 1.17e-3 kg/s "
        "(t_c 0.0287, r_c 0.38), mu 0.8, random start; run lengths as paper's (measured with the "
        "caption's law), PROVISIONAL"),
        snapshot_times=(1.0, 5.0, 60.0), t_end_by_ratio=PAPER_DEPTH_T_END)


_FACTORIES = {"quick": _quick, "depth10": _depth10, "depth14-box20": _depth14_box20, "depth18-box20": _depth18_box20,
              "depth18-box20-tc01": _depth18_box20_tc01, "paper-depth": _paper_depth,
              "paper-depth-box20": _paper_depth_box20, "paper": _paper, "paper-as-run": _paper_as_run}
PRESETS = tuple(_FACTORIES)
#: Old preset names and the names of the same presets now (a sweep file that names one is told).
RENAMED = {"depth14": "quick"}


def preset_names() -> tuple:
    """The names :func:`get_preset` knows."""
    return PRESETS


def get_preset(name) -> Preset:
    """The preset called ``name`` (``quick``, ``depth10``, ``depth14-box20``, ``depth18-box20``,
    ``depth18-box20-tc01``, ``paper-depth``,
    ``paper-depth-box20``, ``paper``, ``paper-as-run``); a Preset is returned as is."""
    if isinstance(name, Preset):
        return name
    key = str(name).replace("_", "-")
    if key in RENAMED:
        raise ValueError(f"preset = {name!r}: renamed {RENAMED[key]!r} on 2026-12-24 (the same scenes "
                         f"and run keys: its run directories are reused)")
    if key not in _FACTORIES:
        raise ValueError(f"preset = {name!r}: must be one of {', '.join(map(repr, PRESETS))}")
    return _FACTORIES[key]()
