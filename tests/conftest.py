"""Shared test set-up: one Numba cache for the whole suite, headless rendering."""

import os
import pathlib

# Must happen before numba is imported anywhere: every test process shares compiled kernels.
_root = pathlib.Path(__file__).resolve().parent.parent
os.environ.setdefault("NUMBA_CACHE_DIR", str(_root / ".numba_cache"))
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("MPLBACKEND", "Agg")
