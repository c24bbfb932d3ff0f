"""Numba DEM of bidisperse spheres in a periodic inclined box on a rough base."""

from dem.render import render_snapshot  # noqa: E402,F401  (pyvista loads only when it renders)
