"""A sweep's P_s against its swept field (``segcal sweep``; not a figure of the paper).

x: the first swept field that takes more than one value (numbers on a linear axis, anything
else, e.g. ``contact.model``, as categories); one series per combination of the other swept
fields (a run length zipped with x is not one of them: ``compare.sweep_spec.series_fields``);
y: P_s of eq. (7) over the full depth with its 95% interval. Rows that are not steady but
were fitted (``--fit-unsteady``, or a point some of whose realisations were not steady) are
drawn hollow; a flow that stopped (``status`` "arrested") is a cross on the x axis; other
rows without a P_s are left out (the legend counts them).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from compare.figures._common import new_figure, save
from compare.figures.fig6_peclet import saturation
from compare.sweep_spec import series_fields

NAME = "sweep_peclet"


def _short(field):
    return field.split(".")[-1]


def _is_number(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _fit_of(fits, key):
    """The fit among ``fits`` whose fields match a series key ((field, value), ...), if any."""
    for fit in fits or ():
        if all(fit.get("series", {}).get(f) == v for f, v in key) and all(math.isfinite(float(fit.get(c, math.nan)))
                                                          for c in ("P_max", "k")):
            return fit
    return None


def plot(rows, fields, *, fits=None, out_dir=None, title=None):
    """Draw P_s against the swept field.

    Parameters
    ----------
    rows : sequence of Mapping
        One per sweep point (results.csv rows): the swept fields by full name, ``peclet``,
        optional ``peclet_ci_low``, ``peclet_ci_high``, ``status``.
    fields : sequence of str
        The swept fields (full names), in file order.
    fits : sequence of Mapping, optional
        Eq. (13) fits (:func:`compare.reproduce.saturation_by`), each with ``series``
        (``{field: value}`` of the fields other than ``particles.size_ratio``) and ``P_max``,
        ``k`` (those without are skipped): a dashed curve on their series when x is the size
        ratio.
    out_dir : str or path, optional
        Write ``sweep_peclet.png`` and ``.pdf`` there.

    Returns
    -------
    matplotlib.figure.Figure
        One axes; one error-bar container per series (label: the other fields' values, or
        ``"P_s"`` for one series), in order of first appearance.
    """
    rows = list(rows)
    fields = list(fields)
    if not rows:
        raise ValueError("rows: must not be empty")
    if not fields:
        raise ValueError("fields: must name at least one swept field")
    for f in fields:
        if any(f not in r for r in rows):
            raise ValueError(f"fields: {f!r} is not a column of every row")
    varying = [f for f in fields if len({repr(r[f]) for r in rows}) > 1]
    x_field = varying[0] if varying else fields[0]
    others = series_fields(rows, fields, x_field)
    numeric = all(_is_number(r[x_field]) for r in rows)
    categories = list(dict.fromkeys(repr(r[x_field]) for r in rows))

    def x_of(r):
        return float(r[x_field]) if numeric else float(categories.index(repr(r[x_field])))

    series = {}
    for r in rows:
        key = tuple((f, r[f]) for f in others)
        series.setdefault(key, []).append(r)

    fig, (ax,) = new_figure(1, panel_size=(5.0, 3.6))
    handles = []   # each series, then its fit
    for n, (key, members) in enumerate(series.items()):
        colour = f"C{n % 10}"
        label = ", ".join(f"{_short(f)} = {v}" for f, v in key) or "P_s"
        have = sorted((r for r in members if math.isfinite(float(r.get("peclet", math.nan)))), key=x_of)
        stopped = [r for r in members if r not in have and str(r.get("status", "")).startswith("arrested")]
        if len(have) + len(stopped) < len(members):
            label += f" ({len(members) - len(have) - len(stopped)} without P_s)"
        if stopped:   # a flow that stopped has no P_s: marked on the axis
            ax.plot([x_of(r) for r in stopped], [0.0] * len(stopped), "x", color=colour, ms=8, mew=2,
                    clip_on=False, zorder=4)
        x = np.array([x_of(r) for r in have])
        y = np.array([float(r["peclet"]) for r in have])
        lo = np.array([float(r.get("peclet_ci_low", math.nan)) for r in have])
        hi = np.array([float(r.get("peclet_ci_high", math.nan)) for r in have])
        handles.append(ax.errorbar(x, y, yerr=np.vstack([np.nan_to_num(y - lo), np.nan_to_num(hi - y)]).reshape(2, -1),
                                   fmt="-" if numeric else "none", color=colour, capsize=3, label=label))
        steady = np.array([r.get("status", "ok") == "ok" for r in have], dtype=bool)
        ax.plot(x[steady], y[steady], "o", color=colour, ms=5)
        ax.plot(x[~steady], y[~steady], "o", mfc="white", mec=colour, ms=5)
        fit = _fit_of(fits, key) if x_field == "particles.size_ratio" and numeric else None
        if fit is not None:
            ratio = np.linspace(1.0, max(2.0, max(x_of(r) for r in members)) + 0.05, 200)
            handles += ax.plot(ratio, saturation(ratio, fit["P_max"], fit["k"]), "--", color=colour, lw=1,
                               label=f"eq. (13): P_max {fit['P_max']:.3g}, k {fit['k']:.3g}")
    if not numeric:
        ax.set_xticks(range(len(categories)), [c.strip("'\"") for c in categories])
    ax.set_xlabel(x_field)
    ax.set_ylabel(r"$P_s$ (eq. 7, full depth)")
    ax.set_ylim(bottom=0)
    hollow = any(r.get("status", "ok") != "ok" and math.isfinite(float(r.get("peclet", math.nan))) for r in rows)
    stopped = any(str(r.get("status", "")).startswith("arrested") for r in rows)
    keys = "; ".join(k for k, on in (("hollow: not steady, or not every realisation", hollow),
                                     ("x: flow arrested", stopped)) if on)
    ax.set_title(title or f"P_s against {_short(x_field)}" + (f" ({keys})" if keys else ""), fontsize=9)
    ax.legend(handles=handles, fontsize=7)
    fig.tight_layout()
    save(fig, out_dir, NAME)
    return fig
