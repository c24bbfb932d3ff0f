"""Fig. 4: steady phi(zhat_f) from the DEM, the fit of eq. (7) and its 95% band.

Black: the coarse-grained, time-averaged small-particle concentration against the height
scaled by the full flow depth, zhat_f = (z - b) / (s_f - b) (eq. 9). Blue: eq. (7) at the
fitted P_s and phi0; dotted: eq. (7) at the ends of the 95% confidence interval of P_s.
The model curve is ``continuum.steady_profile``.
"""

from __future__ import annotations

import numpy as np

from compare.figures._common import COLORS, array, check_ratio, check_same_length, field, \
    new_figure, ratio_label, save
from continuum import steady_profile

NAME = "fig4_profiles"
_Z_MODEL = np.linspace(0.0, 1.0, 201)


def confidence_interval(record, label="profile"):
    """(low, high) of P_s from a record: ``ci95`` as (low, high) or a half-width, or
    ``peclet_ci_low`` and ``peclet_ci_high``; None if it has none. low is clipped at 0."""
    peclet = float(field(record, "peclet"))
    ci = field(record, "ci95", None)
    if ci is None:
        low, high = field(record, "peclet_ci_low", None), field(record, "peclet_ci_high", None)
        if low is None or high is None:
            return None
        ci = (low, high)
    ci = np.asarray(ci, dtype=float).ravel()
    if ci.size == 1:
        low, high = peclet - abs(ci[0]), peclet + abs(ci[0])
    elif ci.size == 2:
        low, high = float(ci[0]), float(ci[1])
    else:
        raise ValueError(f"{label} ci95 must be a half-width or (low, high), got {ci.tolist()}")
    if not (np.isfinite(low) and np.isfinite(high) and low <= peclet <= high):
        raise ValueError(f"{label} ci95 must bracket peclet = {peclet:g}, got ({low:g}, {high:g})")
    return max(low, 0.0), high


def model_band(phi0, low, high, z=_Z_MODEL, n=9):
    """Pointwise envelope (min, max) of eq. (7) over P_s in [low, high]."""
    family = np.array([steady_profile(z, phi0, p) for p in np.linspace(low, high, n)])
    return family.min(axis=0), family.max(axis=0)


def plot(profiles, *, out_dir=None, ncols=5):
    """Draw phi(zhat_f) with the eq. (7) fit and its 95% band, one panel per size ratio.

    Parameters
    ----------
    profiles : Mapping[float, Mapping or object]
        Size ratio d_l / d_s (>= 1) -> a record with ``"zhat"`` (1D, scaled height) and
        ``"phi"`` (same length, in [0, 1]) from the DEM, and the fit: ``"peclet"`` (P_s >= 0),
        ``"phi0"`` (in (0, 1)) and optionally ``"ci95"`` ((low, high) or a half-width; or
        ``"peclet_ci_low"`` and ``"peclet_ci_high"``). The fit may instead sit under
        ``"fit"`` as any object with those fields or attributes, e.g. the result of
        ``compare.fit.fit_peclet``: ``{"zhat": zhat, "phi": phi, "fit": result}``.
    out_dir : str or path, optional
        Write ``fig4_profiles.png`` and ``.pdf`` there.
    ncols : int, optional
        Panels per row (default 5).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per ratio (sorted), phi on x in [0, 1] and zhat on y in [0, 1]; lines in the
        order: data, fit, then the two band edges (when a CI is given).
    """
    if not profiles:
        raise ValueError("profiles must hold at least one size ratio, got none")
    if int(ncols) < 1:
        raise ValueError(f"ncols must be >= 1, got {ncols}")
    ratios = sorted(profiles, key=float)
    fig, axes = new_figure(len(ratios), panel_size=(2.6, 3.0), ncols=int(ncols))
    for ax, ratio in zip(axes, ratios):
        r = check_ratio(ratio)
        record = profiles[ratio]
        label = f"profiles[{r:g}]"
        zhat = array(record, "zhat", label=f"{label}['zhat']")
        phi = array(record, "phi", label=f"{label}['phi']")
        check_same_length(label, zhat, phi)
        fit = field(record, "fit", None)
        fit = record if fit is None else fit
        peclet = float(field(fit, "peclet"))
        phi0 = float(field(fit, "phi0"))
        if not (np.isfinite(peclet) and peclet >= 0):
            raise ValueError(f"{label} peclet must be >= 0, got {peclet}")
        if not 0.0 < phi0 < 1.0:
            raise ValueError(f"{label} phi0 must be in (0, 1), got {phi0}")
        ax.plot(phi, zhat, color=COLORS["data"], lw=1.5, label="DEM")
        ax.plot(steady_profile(_Z_MODEL, phi0, peclet), _Z_MODEL, color=COLORS["fit"], lw=1.3,
                label="eq. (7) fit")
        ci = confidence_interval(fit, label)
        if ci is not None:
            lo, hi = model_band(phi0, *ci)
            ax.plot(lo, _Z_MODEL, color=COLORS["fit"], ls=":", lw=1, label="95% CI")
            ax.plot(hi, _Z_MODEL, color=COLORS["fit"], ls=":", lw=1)
            ax.fill_betweenx(_Z_MODEL, lo, hi, color=COLORS["fit"], alpha=0.12, lw=0)
            text = rf"$P_s$ = {peclet:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]"
        else:
            text = rf"$P_s$ = {peclet:.2f}"
        ax.text(0.97, 0.97, text, transform=ax.transAxes, ha="right", va="top", fontsize=7)
        ax.set_xlim(0.0, 1.0)
        ax.set_ylim(0.0, 1.0)
        ax.set_title(ratio_label(r), fontsize=10)
        ax.set_xlabel(r"$\phi$")
    for ax in axes[:: int(ncols)]:
        ax.set_ylabel(r"$\hat z_f$")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    save(fig, out_dir, NAME)
    return fig
