"""Fig. 2: snapshots of the chute, rows by size ratio, columns by time.

Large particles orange, small blue, the inclined periodic box outlined: the images come from
``dem.render_snapshot`` (off screen, pyvista). The paper shows sigma^-1 = 1.1, 1.5, 2.0 at
t = 1, 5 and 60. ``plot`` lays out images already rendered; ``render_images`` renders them
from particle data first.
"""

from __future__ import annotations

import numpy as np

from compare.figures._common import check_ratio, new_figure, save

NAME = "fig2_snapshots"


def render_images(snapshots, **render_kw):
    """Render each snapshot with ``dem.render_snapshot``.

    Parameters
    ----------
    snapshots : Mapping[(float, float), Mapping or dem.Snapshot]
        (size ratio, time) -> keyword arguments of ``dem.render_snapshot`` (``positions``,
        ``diameters``, ``small``, ``box`` and optionally ``inclination``, ``fixed``), or a
        ``dem.Snapshot`` as read from a run directory (``dem.open_run(run_dir).at(t)``).
    **render_kw
        Passed to every call (e.g. ``window_size``, ``style``).

    Returns
    -------
    dict[(float, float), numpy.ndarray]
        The images, (height, width, 3) uint8, keyed as the input.
    """
    from dem.render import render_snapshot

    return {key: render_snapshot(**{**_snapshot_kwargs(snap), **render_kw})
            for key, snap in snapshots.items()}


def _snapshot_kwargs(snap):
    if hasattr(snap, "positions") and hasattr(snap, "species"):  # a dem.Snapshot
        return dict(positions=snap.positions, diameters=snap.diameters, small=snap.small,
                    box=(snap.box_length, snap.box_width), inclination=snap.inclination,
                    fixed=snap.fixed)
    return dict(snap)


def _check_image(key, image):
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or min(image.shape[:2]) < 1:
        raise ValueError(f"images[{key}] must be an RGB(A) image (H, W, 3 or 4), got shape {image.shape}")
    return image


def plot(images, *, out_dir=None, panel_width=3.6):
    """Lay out snapshots in a grid: one row per size ratio, one column per time.

    Parameters
    ----------
    images : Mapping[(float, float), array_like]
        (size ratio d_l / d_s >= 1, time in sqrt(d_s/g)) -> image (H, W, 3 or 4), uint8 or
        floats in [0, 1], e.g. from ``dem.render_snapshot`` or ``render_images``. A missing
        (ratio, time) pair leaves its panel empty.
    out_dir : str or path, optional
        Write ``fig2_snapshots.png`` and ``.pdf`` there.
    panel_width : float, optional
        Width of one panel in inches (default 3.6).

    Returns
    -------
    matplotlib.figure.Figure
        Axes in row-major order (ratios ascending, times ascending); each panel that has an
        image holds one ``AxesImage`` with its data.
    """
    if not images:
        raise ValueError("images must hold at least one (size ratio, time) snapshot, got none")
    if not panel_width > 0:
        raise ValueError(f"panel_width must be > 0 inches, got {panel_width}")
    checked = {}
    for key, image in images.items():
        try:
            ratio, time = key
        except (TypeError, ValueError):
            raise ValueError(f"images keys must be (size ratio, time) pairs, got {key!r}") from None
        checked[(check_ratio(ratio), float(time))] = _check_image(key, image)
    ratios = sorted({r for r, _ in checked})
    times = sorted({t for _, t in checked})
    aspect = max(im.shape[0] / im.shape[1] for im in checked.values())
    fig, axes = new_figure(len(ratios) * len(times), ncols=len(times), sharey=False,
                           panel_size=(panel_width, panel_width * aspect + 0.15))
    for i, ratio in enumerate(ratios):
        for j, time in enumerate(times):
            ax = axes[i * len(times) + j]
            ax.set_xticks([])
            ax.set_yticks([])
            for spine in ax.spines.values():
                spine.set_visible(False)
            if (ratio, time) in checked:
                ax.imshow(checked[(ratio, time)], interpolation="antialiased")
            if i == 0:
                ax.set_title(f"t = {time:g}", fontsize=11)
            if j == 0:
                ax.set_ylabel(rf"$\sigma^{{-1}}$ = {ratio:g}", fontsize=11)
    fig.tight_layout(pad=0.3, h_pad=0.2, w_pad=0.2)
    save(fig, out_dir, NAME)
    return fig
