"""Numba DEM of bidisperse spheres in a periodic inclined box on a rough base."""
