"""Shared helpers of the figure modules: Agg backend, saving PNG + PDF, reading inputs.

Inputs may be plain mappings of arrays (``dict``), ``xarray.Dataset`` objects, pandas
frames or objects with attributes (e.g. a fit result): ``field`` reads ``obj[name]`` and
falls back to ``getattr(obj, name)``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: PNG resolution in dots per inch.
DPI = 150

#: The paper's colours: Fig. 3 (small red, large blue, bulk green), Fig. 4 (data black, fit blue).
COLORS = {"small": "tab:red", "large": "tab:blue", "all": "tab:green", "data": "black",
          "fit": "tab:blue", "paper": "0.45"}

_MISSING = object()


def new_figure(n_panels=1, *, panel_size=(3.2, 3.0), ncols=None, sharey=True):
    """A figure with ``n_panels`` axes in a row (or ``ncols`` columns); returns (fig, axes list)."""
    ncols = n_panels if ncols is None else min(ncols, n_panels)
    nrows = int(np.ceil(n_panels / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel_size[0] * ncols, panel_size[1] * nrows),
                             sharey=sharey, squeeze=False)
    axes = list(axes.ravel())
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes[:n_panels]


def save(fig, out_dir, name):
    """Write ``out_dir/name.png`` and ``out_dir/name.pdf``; nothing if ``out_dir`` is None.

    Returns the list of paths written.
    """
    if out_dir is None:
        return []
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=DPI)
    fig.savefig(paths[1])
    return paths


def field(obj, name, default=_MISSING):
    """``obj[name]`` or ``obj.name``; ``default`` if neither exists (ValueError without one)."""
    try:
        return obj[name]
    except (KeyError, TypeError, IndexError):
        pass
    if hasattr(obj, name):
        return getattr(obj, name)
    if default is not _MISSING:
        return default
    raise ValueError(f"input {type(obj).__name__} has no field {name!r}")


def array(obj, name, *, ndim=1, label=None, default=_MISSING):
    """``field(obj, name)`` as a finite float array of ``ndim`` dimensions."""
    value = field(obj, name, default)
    if value is None:
        return None
    value = np.asarray(getattr(value, "values", value), dtype=float)
    label = label or name
    if value.ndim != ndim:
        raise ValueError(f"{label} must be {ndim}-dimensional, got shape {value.shape}")
    if value.size == 0:
        raise ValueError(f"{label} must not be empty")
    return value


def check_same_length(label, *arrays):
    """ValueError unless the arrays share one length."""
    lengths = [len(a) for a in arrays]
    if len(set(lengths)) != 1:
        raise ValueError(f"{label}: arrays must have the same length, got lengths {lengths}")


def check_ratio(ratio, label="size ratio"):
    """A size ratio d_l / d_s as float, >= 1."""
    ratio = float(ratio)
    if not np.isfinite(ratio) or ratio < 1.0:
        raise ValueError(f"{label} must be >= 1 (d_l / d_s), got {ratio}")
    return ratio


def ratio_label(ratio):
    return rf"$\sigma^{{-1}}$ = {ratio:g}"
