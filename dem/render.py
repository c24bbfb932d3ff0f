"""Off-screen snapshots of the particles in the inclined periodic box (Fig. 2 of the paper).

Renders with pyvista / VTK and no display: EGL through Mesa (llvmpipe on a machine without a
GPU, the GPU where there is one). pyvista is imported only when a snapshot is asked for, so
``import dem`` stays light. The system libraries it needs (``libegl1 libgl1-mesa-dri``) are
installed by ``install.sh``; ``VTK_DEFAULT_OPENGL_WINDOW`` defaults to
``vtkEGLRenderWindow`` (set it before calling to choose OSMesa or X instead).

Colours follow the paper: large particles orange, small ones blue; fixed base particles grey.
Positions are in the box frame (x down-slope, y across, z normal to the base) and are drawn
rotated by the inclination, so the chute slopes down to the right as in the laboratory.

Glyphs: below ``GLYPH_LIMIT`` particles every sphere is a mesh (resolution by count); above
it, ``points_gaussian`` sphere imposters with a per-point radius, about 0.3 s a frame up to
50,000 particles (measured here at 1200 x 720; sphere meshes at resolution 8: 1.0 s for
5,600 particles, 2.6 s for 20,000).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

#: Large particles (the paper's orange), small (blue), fixed base particles (grey), as RGB 0-1.
LARGE_COLOR = (0.96, 0.55, 0.10)
SMALL_COLOR = (0.16, 0.42, 0.85)
FIXED_COLOR = (0.62, 0.62, 0.62)
BOX_COLOR = (0.0, 0.0, 0.0)

#: Above this many particles ``style="auto"`` draws imposters instead of sphere meshes.
GLYPH_LIMIT = 20_000

_STYLES = ("auto", "spheres", "points")


def glyph_resolution(n_particles: int) -> int:
    """Sphere mesh resolution (theta and phi divisions) for ``n_particles`` glyphs.

    Fine spheres for a few particles, coarse ones for many, so a frame stays within about
    a second or two on a 2-core CPU (measured at 1200 x 720, llvmpipe): 16 up to 1,000
    particles (1.1 s), 12 up to 3,000, 8 above (5,600: 1.0-1.3 s; 10,000: 1.7 s;
    20,000: 2.6 s).
    """
    if n_particles <= 1_000:
        return 16
    if n_particles <= 3_000:
        return 12
    return 8


def _check_inputs(positions, diameters, small, box, inclination, fixed):
    positions = np.asarray(positions, dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 3 or positions.shape[0] == 0:
        raise ValueError(f"positions must have shape (N, 3) with N >= 1, got shape {positions.shape}")
    n = positions.shape[0]
    if not np.all(np.isfinite(positions)):
        raise ValueError("positions must be finite, got NaN or inf")
    diameters = np.broadcast_to(np.asarray(diameters, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(diameters)) or np.any(diameters <= 0):
        bad = diameters[~(np.isfinite(diameters) & (diameters > 0))][0]
        raise ValueError(f"diameters must be finite and > 0, got {bad}")
    small = np.asarray(small)
    if small.shape != (n,) or small.dtype != bool:
        raise ValueError(f"small must be a boolean mask of shape ({n},), got {small.dtype} {small.shape}")
    if fixed is None:
        fixed = np.zeros(n, dtype=bool)
    fixed = np.asarray(fixed)
    if fixed.shape != (n,) or fixed.dtype != bool:
        raise ValueError(f"fixed must be a boolean mask of shape ({n},), got {fixed.dtype} {fixed.shape}")
    box = np.asarray(box, dtype=float).ravel()
    if box.size not in (2, 3) or not np.all(np.isfinite(box)) or np.any(box <= 0):
        raise ValueError(f"box must be (L_x, L_y) or (L_x, L_y, L_z), all > 0, got {box.tolist()}")
    if not 0.0 <= float(inclination) < 90.0:
        raise ValueError(f"inclination must be in [0, 90) degrees, got {inclination}")
    return positions, diameters, small, box, float(inclination), fixed


def _import_pyvista():
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista

    pyvista.OFF_SCREEN = True
    return pyvista


def _add_species(plotter, pv, points, diameters, color, style, resolution):
    cloud = pv.PolyData(points)
    cloud["diameter"] = diameters
    if style == "points":
        actor = plotter.add_mesh(cloud, style="points_gaussian", render_points_as_spheres=True,
                                 emissive=False, color=color, smooth_shading=True)
        actor.mapper.SetScaleArray("diameter")
        actor.mapper.SetScaleFactor(0.5)  # splat radius = d / 2
    else:
        sphere = pv.Sphere(radius=0.5, theta_resolution=resolution, phi_resolution=resolution)
        glyphs = cloud.glyph(geom=sphere, scale="diameter", factor=1.0, orient=False)
        plotter.add_mesh(glyphs, color=color, smooth_shading=True, specular=0.3)


def render_snapshot(positions, diameters, small, box, inclination=25.0, *, fixed=None,
                    out=None, title=None, window_size=(1200, 720), style="auto",
                    resolution=None, wrap=True, background="white"):
    """Render one snapshot of the particles off screen; optionally save it as PNG.

    Parameters
    ----------
    positions : array_like, shape (N, 3)
        Particle centres in the box frame (x down-slope, y across, z normal to the base),
        in units of d_s.
    diameters : array_like, shape (N,) or scalar
        Particle diameters in d_s (> 0); each sphere is drawn with its own diameter.
    small : array_like of bool, shape (N,)
        True for small particles (blue), False for large ones (orange).
    box : sequence of 2 or 3 floats
        Periodic box lengths (L_x, L_y[, L_z]) in d_s, all > 0. Without L_z the outline is as
        tall as the highest particle top.
    inclination : float, optional
        Slope angle theta in degrees, in [0, 90); the picture is rotated by it (default 25).
    fixed : array_like of bool, shape (N,), optional
        True for fixed base particles, drawn grey whatever their size or ``small``.
    out : str or path, optional
        Write the image here (PNG). Parent folders are created.
    title : str, optional
        Text in the top-left corner (e.g. ``"t = 60"``).
    window_size : (int, int), optional
        Image width and height in pixels (default 1200 x 720).
    style : {"auto", "spheres", "points"}, optional
        ``"spheres"``: a mesh per particle; ``"points"``: ``points_gaussian`` sphere
        imposters with a per-point radius; ``"auto"`` (default): spheres up to
        ``GLYPH_LIMIT`` particles, points above.
    resolution : int, optional
        Sphere mesh resolution, >= 4 (default ``glyph_resolution(N)``).
    wrap : bool, optional
        Map x and y into the periodic box before drawing (default True).
    background : str, optional
        Background colour (default white).

    Returns
    -------
    numpy.ndarray, shape (height, width, 3), uint8
        The rendered image.
    """
    positions, diameters, small, box, inclination, fixed = _check_inputs(
        positions, diameters, small, box, inclination, fixed)
    if style not in _STYLES:
        raise ValueError(f"style must be one of {_STYLES}, got {style!r}")
    w, h = (int(v) for v in window_size)
    if w < 16 or h < 16:
        raise ValueError(f"window_size must be at least (16, 16) pixels, got {window_size}")
    n = positions.shape[0]
    if style == "auto":
        style = "spheres" if n <= GLYPH_LIMIT else "points"
    if resolution is None:
        resolution = glyph_resolution(n)
    elif int(resolution) < 4:
        raise ValueError(f"resolution must be >= 4, got {resolution}")

    pos = positions.copy()
    if wrap:
        pos[:, :2] = np.mod(pos[:, :2], box[:2])
    z_top = float(np.max(pos[:, 2] + diameters / 2)) if box.size == 2 else float(box[2])
    z_low = min(0.0, float(np.min(pos[:, 2] - diameters / 2)))
    rotation = _rotation_y(inclination)
    pos = pos @ rotation.T

    pv = _import_pyvista()
    plotter = pv.Plotter(off_screen=True, window_size=(w, h))
    try:
        plotter.set_background(background)
        for mask, color in ((fixed, FIXED_COLOR), (~fixed & ~small, LARGE_COLOR),
                            (~fixed & small, SMALL_COLOR)):
            if np.any(mask):
                _add_species(plotter, pv, pos[mask], diameters[mask], color, style, int(resolution))
        outline = pv.Box(bounds=(0.0, box[0], 0.0, box[1], z_low, z_top)).outline()
        outline.points = np.asarray(outline.points) @ rotation.T
        plotter.add_mesh(outline, color=BOX_COLOR, line_width=2)
        if title:
            plotter.add_text(str(title), position="upper_left", font_size=14, color="black")
        _set_camera(plotter, box, z_low, z_top, rotation, (w, h))
        image = plotter.screenshot(return_img=True)
    finally:
        plotter.close()
    if out is not None:
        _write_png(out, image)
    return np.asarray(image, dtype=np.uint8)


def render_run(run_dir, t, *, out=None, title="auto", **render_kw):
    """Render the snapshot of a run directory nearest to time ``t`` (``segcal render``).

    Parameters
    ----------
    run_dir : str or path
        A run directory (docs/dem.md, "Run directory format"), read with ``dem.open_run``.
    t : float
        Time [sqrt(d_s/g)]; the nearest stored snapshot is drawn.
    out : str or path, optional
        PNG to write.
    title : str or None, optional
        ``"auto"`` (default) writes ``t = ...`` with the snapshot's own time; None, none.
    **render_kw
        Passed to :func:`render_snapshot` (``window_size``, ``style``, ``resolution``, ...).

    Returns
    -------
    image : numpy.ndarray, shape (height, width, 3), uint8
    t : float
        The time of the snapshot drawn.
    """
    from dem.snapshots import open_run

    t = float(t)
    if not np.isfinite(t):
        raise ValueError(f"t must be a finite time, got {t}")
    snap = open_run(run_dir).at(t)
    if title == "auto":
        title = f"t = {snap.t:.4g}"
    image = render_snapshot(snap.positions, snap.diameters, snap.small,
                            (snap.box_length, snap.box_width), snap.inclination,
                            fixed=snap.fixed, out=out, title=title, **render_kw)
    return image, float(snap.t)


def _rotation_y(inclination_deg):
    """Box frame -> laboratory frame: e_x = (cos t, 0, -sin t), e_z = (sin t, 0, cos t)."""
    t = np.radians(inclination_deg)
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _set_camera(plotter, box, z_low, z_top, rotation, window_size):
    """Parallel view from the -y side, a little from above, lab z up, fitted to the box."""
    corners = np.array([[x, y, z] for x in (0.0, box[0]) for y in (0.0, box[1])
                        for z in (z_low, z_top)]) @ rotation.T
    centre = 0.5 * (corners.min(axis=0) + corners.max(axis=0))
    back = np.array([0.0, -1.0, 0.25])
    back /= np.linalg.norm(back)
    up = np.array([0.0, 0.0, 1.0]) - back[2] * back
    up /= np.linalg.norm(up)
    right = np.cross(up, back)
    rel = corners - centre
    half_w = np.max(np.abs(rel @ right))
    half_h = np.max(np.abs(rel @ up))
    aspect = window_size[0] / window_size[1]
    camera = plotter.camera
    camera.parallel_projection = True
    camera.focal_point = tuple(centre)
    camera.position = tuple(centre + 4.0 * np.max(np.abs(rel)) * back)
    camera.up = tuple(up)
    camera.parallel_scale = 1.06 * max(half_h, half_w / aspect)
    plotter.reset_camera_clipping_range()


def _write_png(out, image):
    import matplotlib.image

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(out, np.asarray(image, dtype=np.uint8))
