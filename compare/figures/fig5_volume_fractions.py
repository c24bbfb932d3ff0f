"""Fig. 5: volume fractions of the small, large and all particles against height, s_d marked.

Phi^s and Phi^l are the local solid volume fractions of each species (eqs. 3-4 divided by
the averaging volume), Phi = Phi^s + Phi^l the bulk one; the dense-layer surface s_d
(eq. 12) is the dotted line. The paper shows sigma^-1 = 1.6.
"""

from __future__ import annotations

import numpy as np

from compare.figures._common import COLORS, check_ratio, check_same_length, new_figure, \
    ratio_label, save

NAME = "fig5_volume_fractions"


def plot(z, small, large, total, s_d, *, base=None, surface=None, ratio=1.6, out_dir=None):
    """Draw Phi^s, Phi^l and Phi against z, with s_d (and b, s_f if given) marked.

    Parameters
    ----------
    z : array_like, shape (nz,)
        Height above the flat wall, d_s.
    small, large, total : array_like, shape (nz,)
        Volume fractions Phi^s, Phi^l and Phi, each in [0, 1] (time-averaged profiles).
    s_d : float
        Dense-layer surface, eq. (12), d_s; drawn as a dotted horizontal line.
    base, surface : float, optional
        Base b and free surface s_f (eq. 11c), dash-dotted lines.
    ratio : float, optional
        Size ratio d_l / d_s for the title (default 1.6, as in the paper).
    out_dir : str or path, optional
        Write ``fig5_volume_fractions.png`` and ``.pdf`` there.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: three curves (small, large, all; volume fraction on x, z on y) then the
        marker lines.
    """
    ratio = check_ratio(ratio, "ratio")
    z = np.asarray(z, dtype=float)
    curves = {}
    for name, values in (("small", small), ("large", large), ("total", total)):
        v = np.asarray(values, dtype=float)
        if v.ndim != 1 or not np.all(np.isfinite(v)) or v.min() < -1e-9 or v.max() > 1 + 1e-9:
            raise ValueError(f"{name} must be a finite 1D volume fraction in [0, 1], got shape "
                             f"{v.shape}, range [{np.nanmin(v):.3g}, {np.nanmax(v):.3g}]")
        curves[name] = v
    if z.ndim != 1 or z.size < 2:
        raise ValueError(f"z must be 1D with at least 2 points, got shape {z.shape}")
    check_same_length("z, small, large, total", z, *curves.values())
    s_d = float(s_d)
    if not z.min() <= s_d <= z.max():
        raise ValueError(f"s_d must lie within z, [{z.min():g}, {z.max():g}], got {s_d}")

    fig, (ax,) = new_figure(1, panel_size=(5.6, 4.0))
    ax.plot(curves["small"], z, color=COLORS["small"], label=r"$\Phi^s$ (small)")
    ax.plot(curves["large"], z, color=COLORS["large"], label=r"$\Phi^l$ (large)")
    ax.plot(curves["total"], z, color="black", label=r"$\Phi$ (all)")
    ax.axhline(s_d, color="black", ls=":", lw=1.2, label=r"$s_d$, eq. (12)")
    for value, label in ((base, "$b$"), (surface, "$s_f$")):
        if value is not None:
            ax.axhline(float(value), color="0.5", ls="-.", lw=1, label=label)
    ax.set_xlim(0.0, max(0.7, float(curves["total"].max()) * 1.1))
    ax.set_ylim(float(z.min()), float(z.max()))
    ax.set_xlabel("volume fraction")
    ax.set_ylabel(r"$z$ / $d_s$")
    ax.set_title(ratio_label(ratio))
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    fig.tight_layout()
    save(fig, out_dir, NAME)
    return fig
