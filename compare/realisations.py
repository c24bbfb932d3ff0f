"""Several realisations of each size ratio combined into one row, with an honest interval.

One run's P_s interval (:func:`compare.fit_profiles`: time blocks of its steady window) says
how well that run's time average is known. It does not say how far another realisation of the
same scene (another seed: another random base and start) would land: on depth10's chute
(quick's until 2026-12-24) three seeds at each of the ten ratios scatter 2.3 times more than
their intervals allow (reduced chi^2 5.1 over 21 degrees of freedom; the two halves of one
run's window agree as the intervals say: docs/reproduce.md, "Realisations").
:func:`combine_realisations` therefore

- averages the steady, fitted realisations of each ratio (unweighted: the scatter between
  realisations is common to them, not proportional to their own errors);
- measures the scatter of the whole set against the single-run standard errors, pooled over
  the ratios, as one factor (the Birge ratio R = sqrt(chi^2 / dof), chi^2 of each realisation
  about its ratio's weighted mean): a set of runs with a few realisations per ratio cannot
  estimate a between-realisation variance ratio by ratio, but all ratios together can;
- gives each ratio's mean the standard error sqrt(sum se_i^2) / m times max(1, R), and a 95%
  interval with the Student t of the pooled degrees of freedom.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["check_realisations", "combine_realisations", "describe_scatter", "realisation_scenes", "scatter_factor"]

#: The P_s columns combined: (value, its standard error, the interval's ends).
_SCALINGS = {"peclet": ("peclet", "peclet_stderr", "peclet_ci_low", "peclet_ci_high"),
             "peclet_dense": ("peclet_dense", "peclet_dense_stderr", "peclet_dense_ci_low",
                              "peclet_dense_ci_high")}
#: Columns averaged over the realisations used.
_MEANS = ("phi0", "phi0_dense", "base", "surface", "dense_surface", "velocity", "window_start", "window_end",
          "t_end", "peclet_halves_z")


def check_realisations(realisations):
    """``realisations`` if it is an integer >= 1, else ValueError naming it."""
    if isinstance(realisations, bool) or not isinstance(realisations, int) or realisations < 1:
        raise ValueError(f"realisations = {realisations!r}: must be an integer >= 1")
    return realisations


def realisation_scenes(scenes, realisations):
    """``{name: scene}`` -> each scene ``realisations`` times, seeds ``scene.seed`` ..
    ``scene.seed + realisations - 1``, named ``NAME-seedK`` (the scenes as they are for 1)."""
    if check_realisations(realisations) == 1:
        return dict(scenes)
    return {f"{name}-seed{s}": scene.replace(seed=s) for name, scene in scenes.items()
            for s in range(scene.seed, scene.seed + realisations)}


def describe_scatter(scatter, column="peclet"):
    """One line on how much the realisations scatter against their own intervals."""
    sc = scatter[column]
    return (f"their P_s scatter {sc['birge_ratio']:.3g}x their single-run intervals (chi^2 {sc['chi2']:.3g} "
            f"on {sc['dof']} dof): the combined intervals are widened by {sc['factor']:.3g}")


def _usable(row, column):
    se = row.get(_SCALINGS[column][1], math.nan)
    return np.isfinite(row.get(column, math.nan)) and np.isfinite(se) and se > 0


def scatter_factor(groups, column="peclet"):
    """The Birge ratio of realisations about their group means, pooled over the groups.

    Parameters
    ----------
    groups : iterable of list of dict
        The per-run rows of each size ratio (results.csv rows).
    column : ``"peclet"`` or ``"peclet_dense"``

    Returns
    -------
    dict
        ``birge_ratio`` (sqrt(chi^2 / dof); NaN when no group has two usable realisations),
        ``chi2``, ``dof``, ``factor`` (max(1, birge_ratio), 1 when NaN).
    """
    value, se_col = _SCALINGS[column][:2]
    chi2, dof = 0.0, 0
    for rows in groups:
        use = [r for r in rows if r.get("status") == "ok" and _usable(r, column)]
        if len(use) < 2:
            continue
        p = np.array([r[value] for r in use], dtype=float)
        w = 1.0 / np.array([r[se_col] for r in use], dtype=float) ** 2
        mean = float(np.sum(w * p) / np.sum(w))
        chi2 += float(np.sum(w * (p - mean) ** 2))
        dof += len(use) - 1
    birge = math.sqrt(chi2 / dof) if dof else math.nan
    return {"birge_ratio": birge, "chi2": chi2, "dof": dof,
            "factor": max(1.0, birge) if np.isfinite(birge) else 1.0}


def combine_realisations(rows, *, columns=("peclet", "peclet_dense"), by="size_ratio"):
    """One row per size ratio (or group) from the rows of its realisations (see the module's docstring).

    Parameters
    ----------
    rows : list of dict
        Per-run rows (``compare.reproduce`` results.csv rows), several per ``size_ratio``.
    columns : sequence of str
        The P_s scalings to combine.
    by : str
        The column whose value names a group of realisations: ``"size_ratio"`` (groups in
        order of ratio), or another (e.g. a sweep's point name; groups in order of first row).

    Returns
    -------
    (list of dict, dict)
        The combined rows, one per group (the columns of the per-run rows, plus
        ``n_realisations`` (used), ``n_runs`` and ``<column>_spread``, the standard deviation
        between the realisations used; the other numbers are their means, ``peclet_halves_z``
        too; ``peclet_blocks`` the fewest independent blocks any of them rests on), and
        ``{column: scatter_factor(...)}``. A ratio is
        ``status = "ok"`` when every realisation is, steady when at least one is (then its
        mean enters eq. 13); ``steady_time`` is the latest of its realisations'.
    """
    from scipy import stats

    groups = {}
    for r in rows:
        groups.setdefault(round(float(r[by]), 9) if by == "size_ratio" else r[by], []).append(r)
    scatter = {c: scatter_factor(groups.values(), c) for c in columns}
    out = []
    for key in (sorted(groups) if by == "size_ratio" else groups):
        runs = groups[key]
        ok = [r for r in runs if r.get("status") == "ok"]
        # none steady: the fitted ones (fit_unsteady), still flagged not steady
        pool = ok or [r for r in runs if r.get("fitted")]
        row = {k: (math.nan if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
               for k, v in runs[0].items() if k != "seed"}
        row.update({by: runs[0][by]})
        row.update(size_ratio=float(runs[0]["size_ratio"]), n_runs=len(runs), n_realisations=len(pool),
                   steady=bool(ok), fitted=bool(pool), run=", ".join(str(r.get("run", "")) for r in runs))
        for c in _MEANS:
            vals = [r[c] for r in pool if np.isfinite(r.get(c, math.nan))]
            row[c] = float(np.mean(vals)) if vals else math.nan
        row["steady_time"] = max((r["steady_time"] for r in ok), default=math.nan)
        # the weakest realisation's count: the row warns of a short window if any run's does
        blocks = [r["peclet_blocks"] for r in pool if np.isfinite(r.get("peclet_blocks", math.nan))]
        row["peclet_blocks"] = min(blocks) if blocks else math.nan
        for c in columns:
            value, se_col, lo_col, hi_col = _SCALINGS[c]
            use = [r for r in pool if _usable(r, c)]
            p = np.array([r[value] for r in use], dtype=float)
            se = np.array([r[se_col] for r in use], dtype=float)
            row[f"{c}_spread"] = float(np.std(p, ddof=1)) if len(p) >= 2 else math.nan
            if not len(p):
                row.update({value: math.nan, se_col: math.nan, lo_col: math.nan, hi_col: math.nan})
                continue
            sc = scatter[c]
            mean = float(np.mean(p))
            err = sc["factor"] * math.sqrt(float(np.sum(se ** 2))) / len(p)
            q = float(stats.t.ppf(0.975, sc["dof"])) if sc["factor"] > 1.0 else float(stats.norm.ppf(0.975))
            row.update({value: mean, se_col: err, lo_col: max(0.0, mean - q * err), hi_col: mean + q * err})
        flagged = [r for r in runs if r.get("status") != "ok"]
        bad = len(flagged)
        # which realisation said what: the row's own names are all of its runs
        named = len(runs) > 1 and all(r.get("run") for r in flagged)
        if not bad:
            row["status"] = "ok"
        elif ok:
            row["status"] = f"{bad} of {len(runs)} realisations not steady or failed"
            if named:
                row["status"] += f" ({', '.join(str(r['run']) for r in flagged)})"
        else:
            row["status"] = "not steady, fitted" if pool else runs[0].get("status", "not steady")
        row["note"] = "; ".join((f"{r['run']}: " if named else "") + r.get("note", "") for r in flagged)
        out.append(row)
    return out, scatter
