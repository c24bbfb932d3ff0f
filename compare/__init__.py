"""Fits, figures, sweeps and the ``segcal`` command: where DEM meets the continuum model."""

# Lazy (PEP 562) so that ``segcal --help`` does not pay for scipy: name -> module.
_LAZY = {
    "flow_bounds": "compare.bounds", "scale": "compare.bounds",
    "fit_peclet": "compare.fit", "fit_saturation": "compare.fit", "fit_profiles": "compare.fit",
    "halves_z": "compare.fit",
    "steady_state": "compare.steady", "steady_window": "compare.steady",
    "NotSteadyError": "compare.steady",
    "fit_transient": "compare.fit_transient", "transient_profiles": "compare.fit_transient",
    "TransientFit": "compare.fit_transient", "NotIdentifiableError": "compare.fit_transient",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'compare' has no attribute {name!r}")
