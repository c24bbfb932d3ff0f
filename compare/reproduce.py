"""``segcal reproduce``: the paper's Figures 2-6 and its P_s table from one command.

For each size ratio of a preset (:mod:`compare.presets`; the paper's 1.1 ... 2.0) the DEM
scene is run through :func:`compare.sweep.run_sweep` (Dask; finished runs reused by scene
hash, unfinished ones resumed from their checkpoints), coarse-grained into (t, z) profiles
(eqs. 3-5, on the workers), tested for steady state from the centres of mass (Fig. 3),
averaged over the steady window, scaled (eqs. 9-12) and fitted with eq. (7) for both
scalings zhat_f and zhat_d; eq. (13) is fitted to the steady P_s. A run that never got
steady keeps its row, flagged ``steady = False`` with the reason, and is *not* fitted (unless
``fit_unsteady``); it is left out of eq. (13).

Written into ``out``:

- ``fig2_snapshots`` ... ``fig6_peclet`` (``.png`` and ``.pdf``, :mod:`compare.figures`);
- ``results.csv``: one row per ratio, columns :data:`RESULT_COLUMNS` then :data:`EXTRA_COLUMNS`;
- ``results.json``: the preset, eq. (13)'s P_max and k with 95% intervals (both scalings),
  every row, and every run's scene, directory, status and timings;
- ``runs/NAME-KEY/``: the run directories (docs/dem.md), ``profiles.nc`` in each.

:func:`sweep` does the same for any list or grid of scenes (:mod:`compare.sweep_spec`).
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from compare.fit import HALVES_Z_NOTE, MIN_INTERVAL_BLOCKS

__all__ = ["reproduce", "sweep", "run_task", "analyse_profiles", "analyse_run", "run_end", "needs_longer",
           "run_dirs", "time_reached", "scaled_lengths", "saturation_by", "write_figures", "write_table",
           "Reproduction", "RunAnalysis", "RESULT_COLUMNS", "EXTRA_COLUMNS", "HALVES_Z_NOTE", "MIN_INTERVAL_BLOCKS"]

#: The columns of results.csv the issue fixes, in order.
RESULT_COLUMNS = ("size_ratio", "peclet", "peclet_ci_low", "peclet_ci_high", "peclet_dense",
                  "phi0", "base", "surface", "dense_surface", "steady_time")
#: Further columns, after those: the dense-layer interval and phi0, the flags, the run's facts.
EXTRA_COLUMNS = ("peclet_dense_ci_low", "peclet_dense_ci_high", "phi0_dense", "peclet_stderr",
                 "peclet_dense_stderr", "window_start", "window_end", "t_end", "velocity", "steady",
                 "fitted", "status", "note", "run", "peclet_halves_z", "peclet_blocks")
#: Below this mean down-slope speed over the window [sqrt(g d_s)] a run counts as arrested:
#: a pile at rest has still centres of mass, which is not the steady flow eq. (7) describes.
ARRESTED_SPEED = 0.05

RUNS_DIR = "runs"


# ----------------------------------------------------------------------------- the worker task
#: The most snapshot memory a worker keeps to coarse-grain without reading them back [bytes].
KEEP_SNAPSHOT_BYTES = 1.5e9


class _Kept:
    """``dem.simulate``'s ``on_snapshot``: keeps the snapshots it is given, up to ``limit`` bytes
    (then none: the files are read back instead)."""

    def __init__(self, limit=KEEP_SNAPSHOT_BYTES):
        self.snapshots, self.limit, self.bytes = [], limit, 0

    def __call__(self, snap):
        if self.snapshots is None:
            return
        self.bytes += sum(v.nbytes for v in vars(snap).values() if isinstance(v, np.ndarray))
        if self.bytes > self.limit:
            self.snapshots = None
        else:
            self.snapshots.append(snap)

    def whole(self, run_dir):
        """The kept snapshots if they are all of the run's (a fresh run), else None."""
        import dem

        if self.snapshots is None or len(self.snapshots) != len(dem.open_run(run_dir)):
            return None
        return self.snapshots


def run_task(scene, run_dir, threads, *, width=0.5, dz=0.1):
    """Sweep task: ``dem.simulate`` the scene, then coarse-grain it (``profiles.nc``).

    Coarse-graining on the worker spreads its cost over the cluster; the main process then
    reads the saved profiles. The snapshots the run writes are kept in memory (up to
    :data:`KEEP_SNAPSHOT_BYTES`) and coarse-grained from there: reading them back was ~80% of
    the cost on an idle machine (1.5-2x faster so with another run beside it). A resumed run
    reads its files. Returns :func:`compare.sweep.simulate_task`'s dict.
    """
    import dem
    from compare.sweep import simulate_task

    kept = _Kept()
    value = simulate_task(scene, run_dir, threads, on_snapshot=kept)
    dem.profiles(run_dir, width=width, dz=dz, snapshots=kept.whole(run_dir))
    return value


# ----------------------------------------------------------------------------- analysis
@dataclass
class RunAnalysis:
    """What one run gives: its results row and the data its figures need.

    Attributes
    ----------
    row : dict
        The results.csv row (:data:`RESULT_COLUMNS` and :data:`EXTRA_COLUMNS`).
    profiles : xarray.Dataset or None
        The (t, z) profiles.
    steady : compare.steady.SteadyState or None
    fit : dict or None
        :func:`compare.fit_profiles`'s result (``f``, ``d``, ``average``, ``bounds``, ...).
    average : xarray.Dataset or None
        The profiles averaged over the window (over z).
    bounds : xarray.Dataset or None
        b, s_f, s_d of that average.
    """

    row: dict
    profiles: object = None
    steady: object = None
    fit: dict | None = None
    average: object = None
    bounds: object = None
    run: dict = field(default_factory=dict)


def _empty_row(size_ratio, name=""):
    row = {c: math.nan for c in RESULT_COLUMNS + EXTRA_COLUMNS}
    row.update(size_ratio=float(size_ratio), steady=False, fitted=False, status="", note="", run=name)
    return row


def analyse_profiles(profiles, preset, *, size_ratio=None, name="", fit_unsteady=False):
    """Steady state, averaging, bounds and the P_s fits of one run's profiles.

    Parameters
    ----------
    profiles : xarray.Dataset
        Dims (t, z) from :func:`dem.profiles` (``com_small``, ``com_large``, volumes,
        ``density``, ``stress_zz``).
    preset : compare.presets.Preset
        Its ``steady``, ``window``, ``n_blocks`` and ``kappa`` are used.
    size_ratio : float, optional
        Default: ``profiles.attrs["size_ratio"]``.
    fit_unsteady : bool
        Fit a run that is not steady over its last quarter (still flagged ``steady = False``).

    Returns
    -------
    RunAnalysis
        ``row["status"]``: ``"ok"``, ``"not steady"`` (not fitted), ``"not steady, fitted"``,
        ``"arrested"`` (the flow stopped: still centres of mass and mean speed <
        :data:`ARRESTED_SPEED`; not fitted; slow but not steady is ``"not steady"``).
        The bounds (b, s_f, s_d) are filled in every case, from the last quarter when not steady.
    """
    from compare.bounds import flow_bounds
    from compare.fit import fit_profiles, halves_z
    from compare.steady import steady_keywords, steady_state
    from dem.profiles import time_average

    ratio = float(size_ratio if size_ratio is not None else profiles.attrs.get("size_ratio", math.nan))
    row = _empty_row(ratio, name)
    t = profiles.t.values
    try:
        st = steady_state(t, profiles, **steady_keywords(profiles, preset.steady, kappa=preset.kappa))
        reason = st.reason
    except ValueError as err:  # too short a series to judge
        st, reason = None, f"not steady: cannot judge steady state ({err})"
    steady = st is not None and st.steady
    if preset.window is not None:
        window = tuple(float(v) for v in preset.window)
        if steady and st.t_steady > window[0]:
            steady = False
            reason = f"not steady at the preset's window start t = {window[0]:g}: {st.reason}"
    elif steady:
        window = tuple(float(v) for v in st.window)
    else:
        window = (float(t[0] + 0.75 * (t[-1] - t[0])), float(t[-1]))
    speed = _mean_speed(profiles, window)
    slow = bool(speed < ARRESTED_SPEED)
    # Still centres of mass and no motion: a pile at rest. Slow but not steady is a flow still
    # starting (or stopping): "not steady", which a longer run may settle.
    arrested = steady and slow
    if arrested:
        steady = False
        reason = (f"arrested: the mean down-slope velocity over t = {window[0]:g} .. {window[1]:g} "
                  f"is {speed:.3g} sqrt(g d_s) (< {ARRESTED_SPEED:g}): the flow stopped, its centres of "
                  "mass are still because nothing moves")
    elif slow:
        reason += (f"; the mean down-slope velocity over t = {window[0]:g} .. {window[1]:g} is only "
                   f"{speed:.3g} sqrt(g d_s): the flow is still starting or stopping")
    row.update(steady=bool(steady), steady_time=float(st.t_steady) if steady else math.nan, velocity=speed,
               window_start=window[0], window_end=window[1], t_end=float(t[-1]), note=reason)
    out = RunAnalysis(row=row, profiles=profiles, steady=st)
    if steady or fit_unsteady:
        res = fit_profiles(profiles, window=window, n_blocks=preset.n_blocks, kappa=preset.kappa)
        out.fit, out.average, out.bounds = res, res["average"], res["bounds"]
        for key, cols in (("f", ("peclet", "peclet_ci_low", "peclet_ci_high", "phi0", "peclet_stderr")),
                          ("d", ("peclet_dense", "peclet_dense_ci_low", "peclet_dense_ci_high", "phi0_dense",
                                 "peclet_dense_stderr"))):
            fit = res[key]
            if fit is not None:
                row.update(zip(cols, (fit.peclet, fit.ci95[0], fit.ci95[1], fit.phi0, fit.stderr)))
        row["fitted"] = res["f"] is not None
        if res["n_blocks_used"] is not None:
            row["peclet_blocks"] = res["n_blocks_used"]
        row["status"] = "ok" if steady else ("arrested, fitted" if arrested else "not steady, fitted")
        z = row["peclet_halves_z"] = halves_z(profiles, window, n_blocks=preset.n_blocks, kappa=preset.kappa,
                                              bounds=res["bounds"])
        if abs(z) > HALVES_Z_NOTE:
            row["note"] += (f"; P_s of the window's two halves differ by z = {z:.2g} (first - second): "
                            "the profile may still be creeping")
        if _few_blocks(row):
            row["note"] += (f"; its interval rests on {row['peclet_blocks']} blocks of two correlation times "
                            "(the window is short for the flow's memory)")
    else:
        out.average = time_average(profiles, *window)
        out.bounds = flow_bounds(out.average, kappa=preset.kappa)
        row["status"] = "arrested" if arrested else "not steady"
    b = out.bounds
    row.update(base=float(b.b), surface=float(b.s_f), dense_surface=float(b.s_d))
    return out


def _mean_speed(profiles, window):
    """Volume-weighted mean down-slope velocity over the window [sqrt(g d_s)] (NaN without it)."""
    if "velocity_x" not in profiles or "volume" not in profiles:
        return math.nan
    sel = profiles.sel(t=slice(*window))
    if sel.sizes["t"] == 0:
        return math.nan
    vol = sel["volume"].fillna(0.0)
    total = float(vol.sum())
    return float((sel["velocity_x"].fillna(0.0) * vol).sum()) / total if total > 0 else math.nan


def analyse_run(run_dir, preset, *, size_ratio=None, name="", fit_unsteady=False, until=None):
    """:func:`analyse_profiles` of a run directory (its ``profiles.nc``, made if missing).

    ``until``: analyse the snapshots at times t <= until only (:func:`run_end`: a run reused
    for a scene with a shorter ``t_end`` went further than asked, and its first part is the
    shorter run, byte for byte); default: all of them.
    """
    import dem

    ds = dem.profiles(run_dir, width=preset.width, dz=preset.dz)
    if until is not None:
        ds = ds.isel(t=ds.t.values <= until)
    return analyse_profiles(ds, preset, size_ratio=size_ratio, name=name, fit_unsteady=fit_unsteady)


def run_end(scene) -> float:
    """Half a step past the last step of a run of ``scene`` (``dem.simulate`` stops at step
    round(t_end / dt)): its snapshots are those at t <= this, in a run carried further too."""
    return (round(scene.time.t_end / scene.dt) + 0.5) * scene.dt


def _safe_analyse(result, preset, ratio, fit_unsteady, until=None):
    """Analyse one sweep result; failures and errors become a flagged row, never an exception."""
    if not result.ok:
        row = _empty_row(ratio, result.name)
        row.update(status="run failed", note=result.error or "")
        return RunAnalysis(row=row)
    try:
        return analyse_run(result.run_dir, preset, size_ratio=ratio, name=result.name,
                           fit_unsteady=fit_unsteady, until=until)
    except Exception as err:  # noqa: BLE001 - reported in the table, the others go on
        row = _empty_row(ratio, result.name)
        row.update(status="analysis failed", note=f"{type(err).__name__}: {err}")
        return RunAnalysis(row=row)


# ----------------------------------------------------------------------------- eq. (13)
def fit_saturation_rows(rows, column="peclet"):
    """Eq. (13) through the steady, fitted rows: a JSON-ready dict, or one saying why not."""
    from compare.fit import fit_saturation

    use = [r for r in rows if r["steady"] and np.isfinite(r[column]) and r["size_ratio"] > 1]
    out = {"column": column, "n_ratios": len(use), "ratios": [r["size_ratio"] for r in use]}
    if len({round(r["size_ratio"], 9) for r in use}) < 3:
        out["note"] = f"not fitted: {len(use)} steady ratio(s) with a finite {column}, need 3"
        return out
    x = np.array([r["size_ratio"] for r in use])
    y = np.array([r[column] for r in use])
    # weights from each P_s's standard error, not from its interval: the interval uses a
    # Student t of few blocks (wider than 2 x 1.96 se) and is clipped at 0
    se = np.array([r.get(f"{column}_stderr", math.nan) for r in use], dtype=float)
    lo = np.array([r[f"{column}_ci_low"] for r in use])
    hi = np.array([r[f"{column}_ci_high"] for r in use])
    weights = {}
    if np.all(np.isfinite(se) & (se > 0)):
        weights = {"stderr": se}
    elif np.all(np.isfinite(lo) & np.isfinite(hi) & (hi > lo)):
        weights = {"ci95": np.column_stack([lo, hi])}
    try:
        sat = fit_saturation(x, y, **weights)
    except (ValueError, RuntimeError) as err:
        out["note"] = f"not fitted: {type(err).__name__}: {err}"
        return out
    out.update(P_max=sat.p_max, P_max_ci95=list(sat.ci95_p_max), k=sat.k, k_ci95=list(sat.ci95_k),
               reduced_chi2=sat.reduced_chi2, weighted=bool(weights),
               weights_from=next(iter(weights), None), k_identified=sat.k_identified)
    if not sat.k_identified:
        out["note"] = (f"k not identified: the data bound k only to [{sat.ci95_k[0]:.3g}, "
                       f"{sat.ci95_k[1]:.3g}] (the plateau or the initial slope alone was sampled)")
    return out


def saturation_by(rows, fields, column="peclet"):
    """Eq. (13) (:func:`fit_saturation_rows`) for each combination of ``fields``' values among
    ``rows`` (a sweep over the size ratio and other fields): a list of dicts, each with
    ``series`` (``{field: value}``), in order of first appearance."""
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[f] for f in fields), []).append(r)
    return [{"series": dict(zip(fields, key)), **fit_saturation_rows(group, column)}
            for key, group in groups.items()]


def _saturation_text(sat):
    """``P_max = .. [lo, hi], k = .. [lo, hi]`` of a :func:`fit_saturation_rows` result that has them."""
    return (f"P_max = {sat['P_max']:.3g} [{sat['P_max_ci95'][0]:.3g}, {sat['P_max_ci95'][1]:.3g}], "
            f"k = {sat['k']:.3g} [{sat['k_ci95'][0]:.3g}, {sat['k_ci95'][1]:.3g}]")


def _describe_saturation(sat):
    where = ", ".join(f"{k.split('.')[-1]} = {v}" for k, v in sat["series"].items())
    head = f"eq. (13){' for ' + where if where else ''}"
    if "P_max" not in sat:
        return f"{head}: {sat.get('note', 'not fitted')}"
    return (f"{head}: {_saturation_text(sat)} ({sat['n_ratios']} ratios)"
            + ("" if sat.get("k_identified", True) else "; k not identified"))


# ----------------------------------------------------------------------------- figures
def _pick(requested, available):
    """For each requested ratio the nearest available one (deduplicated, in order)."""
    if not available:
        return []
    avail = sorted(available)
    out = []
    for r in requested if requested is not None else avail:
        best = min(avail, key=lambda a: abs(a - r))
        if best not in out:
            out.append(best)
    return out


def write_figures(analyses, preset, out_dir, *, run_dirs=None, saturation=None, render=True,
                  echo=print, rows=None):
    """Figs. 2-6 into ``out_dir`` from the analyses of the runs; returns ``{name: status}``.

    Parameters
    ----------
    analyses : Mapping[float, RunAnalysis]
        Size ratio -> its analysis.
    preset : compare.presets.Preset
        Which ratios and times each figure shows.
    run_dirs : Mapping[float, str], optional
        Size ratio -> run directory (Fig. 2 renders snapshots from them).
    saturation : dict, optional
        :func:`fit_saturation_rows` of the full-depth P_s (Fig. 6's solid line).
    render : bool
        Draw Fig. 2 (pyvista, off screen).
    rows : list of dict, optional
        Fig. 6's P_s (results.csv rows; default: the analyses' rows), e.g. the realisations
        combined.

    A figure that cannot be drawn (no steady run, rendering unavailable) is reported in the
    returned status and skipped; the others are still drawn.
    """
    import matplotlib.pyplot as plt

    from compare.figures import fig2_snapshots, fig3_com, fig4_profiles, fig5_volume_fractions, fig6_peclet

    out_dir = Path(out_dir)
    status = {}

    def attempt(name, make):
        try:
            fig = make()
        except Exception as err:  # noqa: BLE001 - one figure's trouble does not stop the others
            status[name] = f"failed: {type(err).__name__}: {err}"
            echo(f"reproduce: {name} not drawn: {type(err).__name__}: {err}")
            return
        if fig is None:
            status.setdefault(name, "skipped")
            return
        plt.close(fig)
        status[name] = "ok"

    # Fig. 2: snapshots of three ratios at three times
    def fig2():
        if not render:
            status["fig2_snapshots"] = "skipped: rendering off"
            return None
        dirs = run_dirs or {}
        ratios = _pick(preset.snapshot_ratios, [r for r in dirs if dirs[r] is not None])
        if not ratios:
            status["fig2_snapshots"] = "skipped: no run directory"
            return None
        from dem.render import render_run

        w, h = preset.render_size
        images = {}
        for r in ratios:
            for t in preset.snapshot_times:
                image, drawn = render_run(dirs[r], t, window_size=(w, h), title=None)   # no in-panel time:
                images[(r, float(f"{drawn:.4g}"))] = image  # the column titles say the time drawn
        return fig2_snapshots.plot(images, out_dir=out_dir)

    with_bounds = {r: a for r, a in analyses.items() if a.bounds is not None and a.profiles is not None
                   and float(a.bounds.s_f) > float(a.bounds.b)}

    def fig3():
        ratios = _pick(preset.com_ratios, list(with_bounds))
        if not ratios:
            status["fig3_com"] = "skipped: no run with profiles"
            return None
        com, steady_time = {}, {}
        for r in ratios:
            a = with_bounds[r]
            b, s = float(a.bounds.b), float(a.bounds.s_f)
            com[r] = {"t": a.profiles.t.values,
                      **{k: (a.profiles[f"com_{k}"].values - b) / (s - b) for k in ("small", "large", "all")}}
            if a.row["steady"]:
                steady_time[r] = a.row["steady_time"]
        return fig3_com.plot(com, steady_time=steady_time, out_dir=out_dir)

    fitted = {r: a for r, a in analyses.items() if a.fit is not None and a.fit.get("f") is not None}

    def fig4():
        ratios = _pick(preset.profile_ratios, list(fitted))
        if not ratios:
            status["fig4_profiles"] = "skipped: no fitted run"
            return None
        recs = {r: {"zhat": fitted[r].fit["f"].zhat, "phi": np.clip(fitted[r].fit["f"].phi, 0, 1),
                    "fit": fitted[r].fit["f"]} for r in ratios}
        return fig4_profiles.plot(recs, out_dir=out_dir, ncols=min(5, len(recs)))

    def fig5():
        ratios = _pick([preset.fractions_ratio], list(with_bounds))
        if not ratios:
            status["fig5_volume_fractions"] = "skipped: no run with profiles"
            return None
        a = with_bounds[ratios[0]]
        b, s_f, s_d = float(a.bounds.b), float(a.bounds.s_f), float(a.bounds.s_d)
        show = a.average.sel(z=slice(b - 3.0, s_f + 4.0))
        return fig5_volume_fractions.plot(show.z.values, show.volume_small.values, show.volume_large.values,
                                          show.volume.values, s_d if np.isfinite(s_d) else s_f,
                                          base=b, surface=s_f, ratio=ratios[0], out_dir=out_dir)

    def fig6():
        shown = [a.row for a in analyses.values()] if rows is None else rows
        shown = [r for r in shown if np.isfinite(r["peclet"])]
        if not shown:
            status["fig6_peclet"] = "skipped: no fitted run"
            return None
        cols = {}
        for c in ("size_ratio", "peclet", "peclet_ci_low", "peclet_ci_high"):
            cols[c] = np.array([r[c] for r in shown], dtype=float)
        dense = np.array([r["peclet_dense"] for r in shown], dtype=float)
        if np.all(np.isfinite(dense)):
            for c in ("peclet_dense", "peclet_dense_ci_low", "peclet_dense_ci_high"):
                cols[c] = np.array([r[c] for r in shown], dtype=float)
        fit = None
        if saturation and "P_max" in saturation:
            fit = (saturation["P_max"], saturation["k"])
            if saturation.get("k_identified") is False:  # labelled as such in Fig. 6
                fit = {"P_max": fit[0], "k": fit[1], "k_identified": False}
        return fig6_peclet.plot(cols, fit=fit, out_dir=out_dir)

    for name, make in (("fig2_snapshots", fig2), ("fig3_com", fig3), ("fig4_profiles", fig4),
                       ("fig5_volume_fractions", fig5), ("fig6_peclet", fig6)):
        attempt(name, make)
    return status


# ----------------------------------------------------------------------------- tables
def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    return v


def write_table(rows, path, *, leading=()):
    """Write rows as CSV: ``leading`` columns (e.g. swept fields) first, then the result columns,
    then any further keys of the first row (e.g. ``n_realisations``)."""
    import pandas as pd

    cols = list(leading) + [c for c in RESULT_COLUMNS + EXTRA_COLUMNS if c not in leading]
    cols += [c for c in (rows[0] if rows else {}) if c not in cols]
    frame = pd.DataFrame([{c: r.get(c, math.nan) for c in cols} for r in rows], columns=cols)
    tmp = f"{path}.tmp"
    frame.to_csv(tmp, index=False, float_format="%.6g")
    os.replace(tmp, path)
    return frame


def _write_json(obj, path):
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(_jsonable(obj), f, indent=1)
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- progress
def time_reached(run_dir, scene):
    """(how far the run of ``scene`` in ``run_dir`` has gone, whether it is finished): the end
    its marker records when it went at least to ``scene``'s ``t_end``, else the time of its
    last snapshot (0 for no directory). Read from the directory as it is, also while the run
    goes on."""
    from compare.sweep import _finished_record

    record = _finished_record(run_dir, scene)   # (a marker of a shorter run does not count)
    if record is not None:
        return max(scene.time.t_end, float(record["t_end"])), True
    try:
        n = len([p for p in os.listdir(os.path.join(run_dir, "snapshots")) if p.endswith(".h5")])
    except OSError:
        n = 0
    return max(0, n - 1) * scene.time.output_interval, False


def run_dirs(scenes, out_dir):
    """``{name: run directory}`` that :func:`reproduce` and :func:`sweep` run ``scenes`` in
    under ``out_dir`` (``out_dir/runs/NAME-KEY``)."""
    from compare.sweep import _named

    return {name: str(Path(out_dir) / RUNS_DIR / dirname) for name, dirname, _ in _named(scenes)}


class _Progress:
    """A bar over simulated time of all runs, from their run directories (polled). A run that
    its task carries past its t_end (:func:`_extending_task`) adds what it runs beyond to the
    total as well as to the count, so the bar goes on growing with it."""

    def __init__(self, runs, enabled=True, interval=2.0):
        self.runs = runs  # [(run_dir, scene)]
        self.enabled = enabled and bool(runs)
        self.interval = interval
        self._stop = threading.Event()
        self._thread = None
        self.bar = None

    def _state(self):
        """(simulated time done, its total so far, runs done)."""
        t_done, total, n_done = 0.0, 0.0, 0
        for run_dir, scene in self.runs:
            reached, finished = time_reached(run_dir, scene)
            t_done += reached
            total += max(scene.time.t_end, reached)
            n_done += finished
        return t_done, total, n_done

    def _loop(self):
        while not self._stop.wait(self.interval):
            self._update()

    def _update(self):
        t, total, n = self._state()
        self.bar.total = max(self.bar.total, round(total, 3))
        self.bar.n = round(t, 3)
        self.bar.set_postfix_str(f"{n}/{len(self.runs)} runs done", refresh=False)
        self.bar.refresh()

    def __enter__(self):
        if self.enabled:
            from tqdm.auto import tqdm

            # what earlier calls ran is the bar's start, not progress made now: the rate, and the
            # time left, count from there (a resumed set had shown 1 min left for 30); the total
            # counts runs an earlier call carried past their t_end (tqdm fails on n > total)
            done, total, _ = self._state()
            self.bar = tqdm(total=round(total, 3), initial=round(done, 3), unit="t", desc="simulate",
                            file=sys.stderr,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| t = {n:.4g}/{total:.4g} "
                                       "[{elapsed}<{remaining}{postfix}]")
            self._update()
            self._thread = threading.Thread(target=self._loop, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc):
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._update()
            self.bar.close()
        return False


# ----------------------------------------------------------------------------- orchestration
@dataclass
class Reproduction:
    """What :func:`reproduce` (or :func:`sweep`) did.

    Attributes
    ----------
    out_dir : str
    rows : list of dict
        The results.csv rows, in run order.
    analyses : dict
        Run name -> :class:`RunAnalysis`.
    runs : list of compare.sweep.RunResult
    saturation : dict
        Eq. (13) for ``"full"`` (zhat_f) and ``"dense"`` (zhat_d) P_s.
    figures : dict
        Figure name -> ``"ok"`` or why not.
    wall_time : float
        Seconds, the whole call; ``timings`` per stage.
    """

    out_dir: str
    rows: list
    analyses: dict
    runs: list
    saturation: dict = field(default_factory=dict)
    figures: dict = field(default_factory=dict)
    wall_time: float = 0.0
    timings: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Every run finished and every row is steady and fitted."""
        return all(r["status"] == "ok" for r in self.rows)


def _run_and_analyse(scenes, preset, out_dir, *, task, scheduler, workers, threads_per_run,
                     progress, fit_unsteady, echo, ratio_of, carried=None):
    """Run ``scenes`` (:func:`compare.sweep.run_sweep`) and analyse each run up to the end of
    its scene, or of ``carried(name, result)``'s (a run its task carried further), as soon as
    it ends, while the workers go on with the others (the runs of a set end one by one, the
    last alone on its worker, with a core to spare)."""
    from compare.sweep import dem_rate, run_sweep

    runs_dir = Path(out_dir) / RUNS_DIR
    todo = [(run_dir, scenes[name]) for name, run_dir in run_dirs(scenes, out_dir).items()]
    analyses, spent = {}, [0.0]

    def analyse(r):
        t = time.perf_counter()
        scene = scenes[r.name] if carried is None else carried(r.name, r)
        a = _safe_analyse(r, preset, ratio_of(scene), fit_unsteady, until=run_end(scene))
        a.run = {"name": r.name, "run_dir": r.run_dir, "ok": r.ok, "reused": r.reused,
                 "error": r.error, "elapsed": r.elapsed, "value": r.value,
                 "scene": scene.to_dict(), "steady_reason": a.row["note"]}
        analyses[r.name] = a
        spent[0] += time.perf_counter() - t

    t0 = time.perf_counter()
    with _Progress(todo, enabled=progress):
        results = run_sweep(scenes, runs_dir, task=task, scheduler=scheduler, workers=workers,
                            threads_per_run=threads_per_run, progress=False, on_result=analyse)
    t_sim = time.perf_counter() - t0
    reused = sum(r.reused for r in results)
    echo(f"reproduce: {len(results)} runs ({reused} reused, {sum(not r.ok for r in results)} failed) "
         f"in {t_sim:.0f} s")
    timings = {"simulate": t_sim}
    rate = dem_rate(results)
    if rate is not None:
        echo(f"reproduce: DEM {rate[0]:.3g} flowing particle-steps/s a run (median; {rate[1]:.3g} "
             f"particle-steps in {rate[2]:.0f} s of the workers' time): compare minutes on hosts of like rate")
        timings.update(dem_particle_steps=rate[1], dem_seconds=rate[2])   # results.json: the host's speed
    for r in results:
        if not r.ok:
            echo(f"reproduce: run {r.name} FAILED: {r.error}")
    for r in results:   # the lines in the scenes' order, whatever order the runs ended in
        echo("reproduce: " + _row_text(analyses[r.name].row))
    # "analyse": the analyses' own time, most of it while later runs were still on the workers
    timings["analyse"] = spent[0]
    return results, {r.name: analyses[r.name] for r in results}, timings


def _row_text(row):
    head = f"{row['run']} (d_l/d_s = {row['size_ratio']:g}): "
    if row["status"] in ("run failed", "analysis failed"):
        return head + f"{row['status'].upper()}: {row['note']}"
    if not row["fitted"]:
        return head + f"NOT STEADY, not fitted: {row['note']}"
    txt = (f"P_s = {row['peclet']:.3g} [{row['peclet_ci_low']:.3g}, {row['peclet_ci_high']:.3g}], "
           f"dense layer {row['peclet_dense']:.3g}, phi0 = {row['phi0']:.3f}")
    z = row.get("peclet_halves_z", math.nan)
    if abs(z) > HALVES_Z_NOTE:
        txt += f" (its window's halves differ by z = {z:.2g}: P_s may still be creeping)"
    if _few_blocks(row):
        txt += f" (its interval rests on {row['peclet_blocks']} independent blocks: a short window)"
    if row["steady"]:
        return head + txt + f"; steady from t = {row['steady_time']:.4g}"
    return head + txt + f"; NOT STEADY (fitted anyway over the last quarter): {row['note']}"


#: How much further each extension carries a run (``reproduce(extend=...)``).
EXTEND_FACTOR = 1.5


def _few_blocks(row) -> bool:
    blocks = row.get("peclet_blocks", math.nan)
    return math.isfinite(float(blocks)) and blocks < MIN_INTERVAL_BLOCKS


def needs_longer(row) -> bool:
    """Whether a run's row asks for a longer run: not steady; or steady but the P_s of its
    window's two halves differ by more than :data:`HALVES_Z_NOTE` standard errors (a creep
    the centre-of-mass test did not see), or its interval rests on fewer than
    :data:`MIN_INTERVAL_BLOCKS` independent blocks (a window short against the correlation
    time). Failed and arrested runs do not: more time would not help them."""
    if row["status"] in ("not steady", "not steady, fitted"):
        return True
    return row["status"] == "ok" and (abs(row.get("peclet_halves_z", math.nan)) > HALVES_Z_NOTE or _few_blocks(row))


def _longer(scene, factor=EXTEND_FACTOR):
    """The scene carried ``factor`` times as far, rounded up to its output interval."""
    every = scene.time.output_interval
    return scene.replace(time={"t_end": math.ceil(scene.time.t_end * factor / every - 1e-9) * every})


def scaled_lengths(scenes, t_end_factor):
    """``{name: scene}`` with every run ``t_end_factor`` times as long (rounded up to its
    output interval; the names, hence the run directories, unchanged); 1: as they are.

    How a finished set whose runs still creep is carried further (``--t-end-factor``): run
    keys leave ``t_end`` out, so each run continues from its checkpoint in its directory and
    ends as a run made to the new length at once. A factor below 1 analyses the runs' first
    part only (:func:`run_end`), at no cost."""
    f = t_end_factor
    if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or f <= 0:
        raise ValueError(f"t_end_factor = {f!r}: must be a number > 0 (1: the run lengths as given)")
    if f == 1:
        return dict(scenes)
    return {name: _longer(scene, f) for name, scene in scenes.items()}


def _extending_task(scene, run_dir, threads, *, task, preset, extend, fit_unsteady):
    """Sweep task: ``task``, then, up to ``extend`` times while :func:`needs_longer` says so of
    the run's analysis (as :func:`_safe_analyse` makes it), the same run carried
    :data:`EXTEND_FACTOR` times further in its directory (resumed from its checkpoint).

    On the worker, so that a run's extension follows its first part at once, while the other
    workers go on; extended in a round after every run had ended, one or two runs left the
    other cores idle (2 min 12 s of a 16 min 46 s set, docs/reproduce.md). Returns the task's
    value (a dict; anything else under ``value``) with ``t_ends``: the lengths run, the last
    how far the run went (:func:`compare.sweep.run_sweep` records it in the run's marker).
    """
    from compare.sweep import RunResult

    t_ends = [scene.time.t_end]
    value = task(scene, run_dir, threads)
    costs = [value]
    for _ in range(extend):
        result = RunResult(os.path.basename(run_dir), run_dir, True)
        row = _safe_analyse(result, preset, scene.particles.size_ratio, fit_unsteady, until=run_end(scene)).row
        if not needs_longer(row):
            break
        scene = _longer(scene)
        value = task(scene, run_dir, threads)
        costs.append(value)
        t_ends.append(scene.time.t_end)
    value = dict(value) if isinstance(value, dict) else {"value": value}
    value["t_ends"] = t_ends
    for key in ("particle_steps", "dem_seconds"):   # the run's whole cost, its extensions too
        if all(isinstance(c, dict) and key in c for c in costs):
            value[key] = sum(c[key] for c in costs)
    return value


def _recorded_lengths(result, scene, extend):
    """The lengths a run was carried to by :func:`_extending_task` (from its value, also when
    reused), at most ``extend`` extensions of them; ``[scene's t_end]`` when none recorded."""
    t_ends = (result.value or {}).get("t_ends") if isinstance(result.value, dict) else None
    if not t_ends or abs(t_ends[0] - scene.time.t_end) > 0.5 * scene.dt:
        return [scene.time.t_end]
    return [float(t) for t in t_ends[: extend + 1]]


def _run_extending(scenes, preset, out_dir, *, extend, echo, task=None, **kw):
    """:func:`_run_and_analyse` with each run extended on its worker by :func:`_extending_task`
    up to ``extend`` times; then, for runs reused from an earlier call with fewer extensions
    recorded than ``extend`` allows, rounds that carry those that :func:`needs_longer`
    :data:`EXTEND_FACTOR` times further (resumed) and analyse them again.

    Returns (scenes as last run, results, analyses (both in the order of ``scenes``), timings
    summed over the rounds, and ``{name: [t_end, ...]}`` of the extended runs, None when
    ``extend`` is 0)."""
    if isinstance(extend, bool) or not isinstance(extend, int) or extend < 0:
        raise ValueError(f"extend = {extend!r}: must be an integer >= 0")
    if task is None:
        task = functools.partial(run_task, width=preset.width, dz=preset.dz)
    lengths = {name: [s.time.t_end] for name, s in scenes.items()}
    results, analyses, timings = {}, {}, {}
    todo = dict(scenes)
    submitted = task
    if extend:
        from compare.sweep import default_threads

        submitted = functools.partial(_extending_task, task=task, preset=preset, extend=extend,
                                      fit_unsteady=kw.get("fit_unsteady", False))
        if kw.get("threads_per_run") is None:
            # later rounds carry on with the first round's threads (a round of one run would get
            # every core, and other bytes than a run made that long at once)
            kw["threads_per_run"] = default_threads(len(scenes), kw.get("workers"))
    def carried(name, result):   # how far the worker carried a run (or an earlier call did)
        lengths[name] = _recorded_lengths(result, scenes[name], extend)
        scenes[name] = scenes[name].replace(time={"t_end": lengths[name][-1]})
        return scenes[name]

    while todo:
        first = len(results) == 0
        done, analysed, spent = _run_and_analyse(todo, preset, out_dir, echo=echo, task=submitted if first else task,
                                                 ratio_of=lambda s: s.particles.size_ratio,
                                                 carried=carried if first else None, **kw)
        results.update((r.name, r) for r in done)
        analyses.update(analysed)
        for k, v in spent.items():
            timings[k] = timings.get(k, 0.0) + v
        if first:
            ran_on = [n for n in analysed if len(lengths[n]) > 1]
            if ran_on:
                echo(f"reproduce: carried {', '.join(f'{n} to t = {lengths[n][-1]:g}' for n in ran_on)} "
                     f"(not steady, the window's halves differed, or too few independent blocks)")
        more = [n for n, a in analysed.items() if needs_longer(a.row) and len(lengths[n]) - 1 < extend]
        todo = {n: _longer(scenes[n]) for n in more}
        scenes.update(todo)
        for n in more:
            lengths[n].append(scenes[n].time.t_end)
        if more:
            echo(f"reproduce: extension {len(lengths[more[0]]) - 1} of {extend}: carrying {', '.join(more)} "
                 f"{EXTEND_FACTOR:g}x further (reused runs not steady, their window's halves differing, or "
                 "too few independent blocks)")
    extended = {n: t for n, t in lengths.items() if len(t) > 1} if extend else None
    return (scenes, [results[n] for n in scenes], {n: analyses[n] for n in scenes}, timings, extended)


def reproduce(preset="quick", out="reproduce", *, scheduler=None, workers=None, threads_per_run=None,
              task=None, progress=True, render=True, fit_unsteady=False, realisations=1, extend=None,
              t_end_factor=1.0, echo=print):
    """Run the preset's size ratios, fit P_s and eq. (13), write Figs. 2-6 and the tables.

    Parameters
    ----------
    preset : str or compare.presets.Preset
        ``"quick"`` (default), ``"paper"``, ``"paper-as-run"``, or a :class:`Preset`.
    out : str or path
        Output directory (created): figures, results.csv, results.json, ``runs/``.
    scheduler : str, optional
        Address of an existing Dask scheduler; default a LocalCluster on this machine.
    workers, threads_per_run : int, optional
        LocalCluster workers and Numba threads per run (:func:`compare.sweep.run_sweep`).
    task : callable, optional
        The sweep task ``task(scene, run_dir, threads)`` (default :func:`run_task`).
    progress : bool
        Show a bar over simulated time, and one line per run.
    render : bool
        Draw Fig. 2 (pyvista off screen).
    fit_unsteady : bool
        Fit runs that are not steady over their last quarter (flagged; never in eq. 13).
    realisations : int
        Runs per ratio (seeds ``base.seed`` + 0, 1, ...). Above 1, results.csv holds one row
        per ratio combined by :func:`compare.realisations.combine_realisations` (the mean, and
        an interval widened by the scatter between realisations), ``runs.csv`` the row of each
        run, and Figs. 3-5 show the first seed's run.
    extend : int, optional
        Up to this many times, carry the runs that :func:`needs_longer` (not steady, or
        their window's halves still differ) :data:`EXTEND_FACTOR` times further, continued
        from their checkpoints, and analyse again (default: the preset's ``extend``: 1 for
        quick, depth10 and the depth*-box20 presets, 0 for the others; 0: the preset's
        lengths only). results.json records each extended run's lengths under ``extended``.
    t_end_factor : float
        Every run this many times as long as the preset says (:func:`scaled_lengths`): a
        finished set in ``out`` is continued from its checkpoints (results.json
        ``t_end_factor``).
    echo : callable
        Where the report lines go (default ``print``).

    Returns
    -------
    Reproduction
    """
    from compare.presets import get_preset
    from compare.realisations import combine_realisations, describe_scatter

    t_start = time.perf_counter()
    preset = get_preset(preset)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    echo(f"reproduce: preset {preset.name!r}: {preset.summary or ''}")
    if preset.provisional:
        echo("reproduce: NOTE the preset's values are provisional (issue 7's trade study sets them)")
    scenes = scaled_lengths(preset.scenes(realisations), t_end_factor)
    if t_end_factor != 1:
        echo(f"reproduce: run lengths {t_end_factor:g}x the preset's (t_end_factor)")
    scenes, results, analyses, timings, extended = _run_extending(
        scenes, preset, out_dir, extend=preset.extend if extend is None else extend, task=task,
        scheduler=scheduler, workers=workers, threads_per_run=threads_per_run, progress=progress,
        fit_unsteady=fit_unsteady, echo=echo)
    extra = {"extended": extended} if extended is not None else {}
    if t_end_factor != 1:
        extra["t_end_factor"] = t_end_factor
    if realisations > 1:
        run_rows = [{**a.row, "seed": scenes[name].seed} for name, a in analyses.items()]
        write_table(run_rows, out_dir / "runs.csv", leading=("seed",))
        rows, scatter = combine_realisations(run_rows)
        extra.update(realisations=realisations, realisation_scatter=scatter, run_rows=run_rows)
        echo(f"reproduce: {realisations} realisations a ratio; {describe_scatter(scatter)}")
    else:
        rows = [a.row for a in analyses.values()]
    saturation = {"full": fit_saturation_rows(rows, "peclet"), "dense": fit_saturation_rows(rows, "peclet_dense")}
    t2 = time.perf_counter()
    by_ratio = {}
    for a in analyses.values():   # the first realisation of each ratio (scenes are in seed order)
        by_ratio.setdefault(a.row["size_ratio"], a)
    run_dirs = {r: a.run["run_dir"] for r, a in by_ratio.items() if a.run.get("ok")}
    figures = write_figures(by_ratio, preset, out_dir, run_dirs=run_dirs, saturation=saturation["full"],
                            render=render, echo=echo, rows=rows)
    timings["figures"] = time.perf_counter() - t2
    write_table(rows, out_dir / "results.csv")
    rep = Reproduction(str(out_dir), rows, analyses, results, saturation, figures,
                       time.perf_counter() - t_start, timings)
    _write_json(_record(rep, preset, **extra), out_dir / "results.json")
    _report(rep, echo)
    return rep


def _record(rep, preset, **extra):
    from compare.figures.fig6_peclet import PAPER_FIT

    return {"preset": preset.name, "provisional": preset.provisional, "summary": preset.summary,
            "analysis": {k: v for k, v in preset.to_dict().items() if k != "base"},
            "P_max": rep.saturation.get("full", {}).get("P_max"),
            "P_max_ci95": rep.saturation.get("full", {}).get("P_max_ci95"),
            "k": rep.saturation.get("full", {}).get("k"),
            "k_ci95": rep.saturation.get("full", {}).get("k_ci95"),
            "saturation": rep.saturation, "paper": {"P_max": PAPER_FIT[0], "k": PAPER_FIT[1]},
            "rows": rep.rows, "runs": [a.run for a in rep.analyses.values()],
            "figures": rep.figures, "wall_time": rep.wall_time, "timings": rep.timings, **extra}


def _report(rep, echo):
    sat = rep.saturation.get("full", {})
    if "P_max" in sat:
        echo(f"reproduce: eq. (13), full depth: {_saturation_text(sat)} (paper: 7.35, 5.21)")
        if not sat.get("k_identified", True):
            echo(f"reproduce: eq. (13): {sat['note']}")
    elif sat:
        echo(f"reproduce: eq. (13) {sat.get('note', 'not fitted')}")
    if rep.rows and not any("n_runs" in r for r in rep.rows):   # not combined over seeds
        echo("reproduce: one realisation a ratio: each P_s interval is that of the run's time average; "
             "another seed can land further off (~2-2.4x on quick's and depth10's chutes at their lengths: "
             "docs/reproduce.md, \"Realisations\"; docs/trade.md; --realisations N measures it)")
    bad = [r for r in rep.rows if r["status"] != "ok"]
    if bad and "n_runs" in bad[0]:   # combined over seeds: a row is a ratio, its status names the runs
        echo(f"reproduce: {len(bad)} ratio(s) flagged in results.csv: "
             + "; ".join(f"ratio {r['size_ratio']:g}: {r['status']}" for r in bad))
    elif bad:
        echo(f"reproduce: {len(bad)} run(s) not steady or failed (flagged in results.csv): "
             f"{', '.join(r['run'] for r in bad)}")
    for name, st in rep.figures.items():
        if st != "ok":
            echo(f"reproduce: {name}: {st}")
    echo(f"reproduce: wrote {rep.out_dir}/results.csv, results.json and the figures "
         f"in {rep.wall_time:.0f} s")


def sweep(spec, out=None, *, preset=None, scheduler=None, workers=None, threads_per_run=None,
          task=None, progress=True, fit_unsteady=False, extend=None, realisations=1, t_end_factor=1.0,
          echo=print):
    """``segcal sweep SWEEP.toml``: run a list or grid of scenes and tabulate P_s for each.

    Parameters
    ----------
    spec : str, path, dict or compare.sweep_spec.SweepSpec
        The sweep (see :mod:`compare.sweep_spec` and docs/reproduce.md).
    out : str or path, optional
        Output directory (default: the spec's ``out``, else ``sweep-<file stem>``).
    preset : str, optional
        Override the spec's base preset.
    extend : int, optional
        As :func:`reproduce`'s (default: the base preset's ``extend``).
    realisations : int
        Runs per point, seeds ``scene.seed``, ``scene.seed + 1``, ... (runs ``NAME-seedK``),
        combined into the point's row as :func:`reproduce` combines a ratio's
        (:func:`compare.realisations.combine_realisations`, the scatter factor pooled over the
        points); ``runs.csv`` holds each run's row. A sweep over ``seed`` itself is refused.
    t_end_factor : float
        Every run this many times as long as the file says (:func:`scaled_lengths`; a swept
        ``time.t_end`` is tabulated as run): a finished sweep in ``out`` is continued from
        its checkpoints.

    Writes ``out/results.csv`` (the swept fields first, then the columns of reproduce's
    table), ``out/results.json`` (the spec, every row and run with its scene),
    ``out/sweep_peclet.{png,pdf}`` (P_s against the swept field:
    :mod:`compare.figures.sweep_peclet`) and the run directories under ``out/runs/``. A sweep
    over the size ratio also fits eq. (13) for each combination of the other fields
    (:func:`saturation_by`; results.json ``saturation_by``; dashed curves in the plot when the
    size ratio is its x).
    Returns a :class:`Reproduction` (its ``figures``: that plot's status).
    """
    from compare.realisations import check_realisations, combine_realisations, describe_scatter, realisation_scenes
    from compare.sweep_spec import SweepSpec, load_spec, series_fields

    t_start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec, preset=preset)
    elif preset is not None:
        spec = spec.with_preset(preset)
    if check_realisations(realisations) > 1 and "seed" in spec.fields:
        raise ValueError("realisations: the sweep already sweeps seed; give one or the other")
    out_dir = Path(out if out is not None else spec.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    point_scenes = scaled_lengths(spec.scenes(), t_end_factor)
    points = dict(zip(point_scenes, spec.points))
    if "time.t_end" in spec.fields:   # the table says how long the runs went
        points = {name: {**p, "time.t_end": point_scenes[name].time.t_end} for name, p in points.items()}
    scenes = realisation_scenes(point_scenes, realisations)
    point_of = {run: name for name, scene in point_scenes.items()
                for run in realisation_scenes({name: scene}, realisations)}
    echo(f"sweep: {len(scenes)} runs ({spec.mode} over {', '.join(spec.fields)}"
         f"{f', {realisations} realisations a point' if realisations > 1 else ''}), base preset "
         f"{spec.preset.name!r}" + (f", run lengths {t_end_factor:g}x the file's" if t_end_factor != 1 else ""))
    scenes, results, analyses, timings, extended = _run_extending(
        scenes, spec.preset, out_dir, extend=spec.preset.extend if extend is None else extend, task=task,
        scheduler=scheduler, workers=workers, threads_per_run=threads_per_run, progress=progress,
        fit_unsteady=fit_unsteady, echo=echo)
    extra = {"extended": extended} if extended is not None else {}
    if t_end_factor != 1:
        extra["t_end_factor"] = t_end_factor
    if realisations == 1:
        rows = [{**points[name], **a.row} for name, a in analyses.items()]
    else:
        run_rows = [{**points[point_of[name]], "seed": scenes[name].seed, "point": point_of[name], **a.row}
                    for name, a in analyses.items()]
        write_table(run_rows, out_dir / "runs.csv", leading=(*spec.fields, "seed"))
        combined, scatter = combine_realisations(
            [{k: v for k, v in r.items() if k not in points[r["point"]]} for r in run_rows], by="point")
        rows = [{**points[r["point"]], **r} for r in combined]
        extra.update(realisations=realisations, realisation_scatter=scatter, run_rows=run_rows)
        echo(f"sweep: {realisations} realisations a point; {describe_scatter(scatter)}")
    write_table(rows, out_dir / "results.csv", leading=spec.fields)
    by_ratio = None
    if "particles.size_ratio" in spec.fields:
        by_ratio = saturation_by(rows, series_fields(rows, spec.fields, "particles.size_ratio"))
        extra["saturation_by"] = by_ratio
        for sat in by_ratio:
            echo(f"sweep: {_describe_saturation(sat)}")
    figures = {}
    try:
        import matplotlib.pyplot as plt

        from compare.figures import sweep_peclet

        plt.close(sweep_peclet.plot(rows, spec.fields, fits=by_ratio, out_dir=out_dir))
        figures[sweep_peclet.NAME] = "ok"
    except Exception as err:  # noqa: BLE001 - the table stands without its plot
        figures["sweep_peclet"] = f"failed: {type(err).__name__}: {err}"
        echo(f"sweep: sweep_peclet not drawn: {type(err).__name__}: {err}")
    rep = Reproduction(str(out_dir), rows, analyses, results, {}, figures, time.perf_counter() - t_start, timings)
    _write_json(_record(rep, spec.preset, sweep=spec.to_dict(), **extra), out_dir / "results.json")
    echo(f"sweep: wrote {out_dir}/results.csv and results.json in {rep.wall_time:.0f} s")
    return rep
