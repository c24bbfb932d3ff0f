"""Fig. 6: the segregation Peclet number P_s against the size ratio 1/sigma = d_l / d_s.

Crosses: P_s from fits of eq. (7) over the full flow depth (zhat_f); diamonds: over the dense
layer only (zhat_d, eq. 12); error bars are 95% confidence intervals. The solid line is the
saturation law (eq. 13), P_s = P_max (1 - exp(-k (1/sigma - 1))), fitted to the crosses; the
dashed grey line is the paper's own curve, P_max = 7.35, k = 5.21, for reference.
"""

from __future__ import annotations

import numpy as np

from compare.figures._common import COLORS, array, check_same_length, field, new_figure, save

NAME = "fig6_peclet"
#: The paper's fit of eq. (13): (P_max, k).
PAPER_FIT = (7.35, 5.21)


def saturation(size_ratio, p_max, k):
    """Eq. (13): P_s = P_max (1 - exp(-k (1/sigma - 1))), with 1/sigma = d_l / d_s."""
    return p_max * -np.expm1(-k * (np.asarray(size_ratio, dtype=float) - 1.0))


def _errors(results, prefix, peclet, label):
    low = array(results, f"{prefix}_ci_low", default=None)
    high = array(results, f"{prefix}_ci_high", default=None)
    if low is None or high is None:
        return None
    check_same_length(label, peclet, low, high)
    if np.any(low > peclet + 1e-12) or np.any(high < peclet - 1e-12):
        raise ValueError(f"{label}: {prefix}_ci_low <= {prefix} <= {prefix}_ci_high must hold "
                         f"for every ratio")
    return np.vstack([peclet - low, high - peclet])


def plot(results, *, fit=None, paper=PAPER_FIT, out_dir=None):
    """Draw P_s against d_l / d_s for both scalings, the eq. (13) fit and the paper's curve.

    Parameters
    ----------
    results : Mapping of columns, xarray.Dataset or pandas.DataFrame
        The ``results.csv`` columns: ``size_ratio`` (d_l / d_s >= 1), ``peclet`` (full depth)
        and, optional, ``peclet_ci_low``, ``peclet_ci_high`` (its 95% CI), ``peclet_dense``
        (dense layer) with ``peclet_dense_ci_low``, ``peclet_dense_ci_high``. 1D, one length.
    fit : (float, float) or Mapping, optional
        (P_max, k) of eq. (13) fitted to these data (a mapping with keys ``P_max`` and ``k``
        works too, and ``k_identified = False`` labels k as not identified); drawn as a solid
        line.
    paper : (float, float) or None, optional
        Reference curve (P_max, k); the paper's (7.35, 5.21) by default; None leaves it out.
    out_dir : str or path, optional
        Write ``fig6_peclet.png`` and ``.pdf`` there.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: x from 1 to just past the largest ratio; error-bar containers for the full
        depth (label ``"full depth"``) and dense layer (``"dense layer"``), lines for the fit
        (``"eq. (13) fit"``) and the paper's curve (``"paper"``).
    """
    ratio = array(results, "size_ratio")
    peclet = array(results, "peclet")
    check_same_length("results size_ratio, peclet", ratio, peclet)
    if np.any(ratio < 1.0):
        raise ValueError(f"size_ratio must be >= 1 (d_l / d_s), got min {ratio.min():g}")
    x_max = max(2.0, float(ratio.max())) + 0.05
    x = np.linspace(1.0, x_max, 200)

    fig, (ax,) = new_figure(1, panel_size=(4.6, 3.6))
    ax.errorbar(ratio, peclet, yerr=_errors(results, "peclet", peclet, "results"), fmt="x",
                color="black", ms=7, capsize=3, label=r"full depth, $\hat z_f$")
    dense = array(results, "peclet_dense", default=None)
    if dense is not None:
        check_same_length("results size_ratio, peclet_dense", ratio, dense)
        ax.errorbar(ratio, dense, yerr=_errors(results, "peclet_dense", dense, "results"), fmt="D",
                    mfc="none", color="tab:red", ms=6, capsize=3, label=r"dense layer, $\hat z_d$")
    if fit is not None:
        p_max, k = _pair(fit, "fit")
        k_text = f"= {k:.2f}"
        if isinstance(fit, dict) and fit.get("k_identified") is False:  # k unbounded on one side
            k_text = "not identified"
        ax.plot(x, saturation(x, p_max, k), color=COLORS["fit"],
                label=rf"eq. (13): $P_{{max}}$ = {p_max:.2f}, $k$ {k_text}")
    if paper is not None:
        p_max, k = _pair(paper, "paper")
        ax.plot(x, saturation(x, p_max, k), color=COLORS["paper"], ls="--",
                label=rf"paper: $P_{{max}}$ = {p_max:g}, $k$ = {k:g}")
    ax.set_xlim(1.0, x_max)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel(r"$\sigma^{-1} = d_l / d_s$")
    ax.set_ylabel(r"$P_s$")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    save(fig, out_dir, NAME)
    return fig


def _pair(value, name):
    if isinstance(value, dict) or hasattr(value, "P_max"):
        value = (field(value, "P_max"), field(value, "k"))
    p_max, k = (float(v) for v in value)
    if not (np.isfinite(p_max) and np.isfinite(k)):
        raise ValueError(f"{name} must be finite (P_max, k), got ({p_max}, {k})")
    return p_max, k
