"""Fig. 3: centres of mass of the small, large and all particles against time.

The paper plots, for sigma^-1 = 1.1, 1.3 and 2, the height of each centre of mass scaled by
the flow height (small red, large blue, bulk green) and reads steady state off where they
stop moving.
"""

from __future__ import annotations

import numpy as np

from compare.figures._common import COLORS, array, check_ratio, check_same_length, new_figure, \
    ratio_label, save

NAME = "fig3_com"
SPECIES = ("small", "large", "all")


def plot(com, *, steady_time=None, average=None, out_dir=None, scaled=True):
    """Draw the centres of mass against time, one panel per size ratio.

    Parameters
    ----------
    com : Mapping[float, Mapping or xarray.Dataset]
        Size ratio d_l / d_s (>= 1) -> a record with 1D arrays of one length: ``"t"`` (time,
        sqrt(d_s/g)) and ``"small"``, ``"large"``, ``"all"`` (the centres of mass in z; scaled
        by the flow height when ``scaled``). An ``xarray.Dataset`` with dim ``t`` and those
        three variables works as is.
    steady_time : float or Mapping[float, float], optional
        Time at which each run is judged steady; drawn as a dotted vertical line.
    average : (float, float), optional
        Averaging window (t_start, t_end), shaded in every panel.
    out_dir : str or path, optional
        Write ``fig3_com.png`` and ``fig3_com.pdf`` there.
    scaled : bool, optional
        Label the y axis as scaled by the flow height (default True), else in d_s.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per ratio (sorted), each with three lines in the order small, large, all.
    """
    if not com:
        raise ValueError("com must hold at least one size ratio, got none")
    ratios = sorted(com, key=float)
    fig, axes = new_figure(len(ratios), panel_size=(3.3, 2.9))
    for ax, ratio in zip(axes, ratios):
        r = check_ratio(ratio)
        record = com[ratio]
        t = array(record, "t", label=f"com[{r:g}]['t']")
        curves = [array(record, s, label=f"com[{r:g}][{s!r}]") for s in SPECIES]
        check_same_length(f"com[{r:g}]", t, *curves)
        for species, values in zip(SPECIES, curves):
            ax.plot(t, values, color=COLORS[species], label=species)
        ts = steady_time.get(ratio) if isinstance(steady_time, dict) else steady_time
        if ts is not None:
            ax.axvline(float(ts), color="k", ls=":", lw=1)
        if average is not None:
            lo, hi = (float(v) for v in average)
            if not lo < hi:
                raise ValueError(f"average must be (t_start, t_end) with t_start < t_end, got {average}")
            ax.axvspan(lo, hi, color="0.85", zorder=0)
        ax.set_xlim(float(np.min(t)), float(np.max(t)))
        ax.set_title(ratio_label(r))
        ax.set_xlabel(r"$t$ / $\sqrt{d_s/g}$")
    axes[0].set_ylabel("centre of mass / flow height" if scaled else r"centre of mass / $d_s$")
    axes[0].legend(fontsize=8, loc="best")
    fig.tight_layout()
    save(fig, out_dir, NAME)
    return fig
