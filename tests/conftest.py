"""Shared test set-up: one Numba cache for the whole suite, headless rendering."""

import os
import pathlib

# Must happen before numba is imported anywhere: every test process shares compiled kernels.
_root = pathlib.Path(__file__).resolve().parent.parent
os.environ.setdefault("NUMBA_CACHE_DIR", str(_root / ".numba_cache"))
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("MPLBACKEND", "Agg")


import importlib.util  # noqa: E402  (after the environment above)
import sys  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def load_benchmark():
    """``load_benchmark("cut_runs")``: benchmarks/cut_runs.py as a module (the benchmarks are
    scripts, not a package), registered in sys.modules so its dataclasses find their module."""
    def load(name):
        spec = importlib.util.spec_from_file_location(name, _root / "benchmarks" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
        return mod
    return load
