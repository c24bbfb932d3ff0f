"""Fits, figures, sweeps and the ``segcal`` command: where DEM meets the continuum model."""
