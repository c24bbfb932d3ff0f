"""The paper's Figures 2-6, one module each, from plain data (arrays, mappings, xarray).

Each module has a ``plot(...)`` that draws the figure, writes ``NAME.png`` and ``NAME.pdf``
into ``out_dir`` (when given) and returns the matplotlib Figure, so tests and notebooks can
check what was drawn. See ``docs/figures.md`` for the inputs each one expects.

========================  ===========================================================
``fig2_snapshots``        pyvista snapshots: rows size ratio, columns time
``fig3_com``              centres of mass of small, large and all against time
``fig4_profiles``         phi(zhat_f), the eq. (7) fit and its 95% band, several ratios
``fig5_volume_fractions`` volume fractions of small, large and all, s_d marked
``fig6_peclet``           P_s against 1/sigma, both scalings, eq. (13) fit, the paper's
``sweep_peclet``          a sweep's P_s against its swept field (segcal sweep)
========================  ===========================================================
"""

from compare.figures import (  # noqa: F401
    fig2_snapshots,
    fig3_com,
    fig4_profiles,
    fig5_volume_fractions,
    fig6_peclet,
    sweep_peclet,
)

__all__ = ["fig2_snapshots", "fig3_com", "fig4_profiles", "fig5_volume_fractions", "fig6_peclet", "sweep_peclet"]
