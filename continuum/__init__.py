"""The segregation-remixing equation (6) of Thornton et al. (2012), after Gray & Chugunov.

``steady_profile`` is the closed-form steady state (eq. 7); ``solve`` integrates the
time-dependent 1D equation with FiPy; ``solve_chute`` is the steady 2D chute (x, zhat)
with a prescribed down-slope velocity.
"""

from continuum.analytic import (
    diffusion_series,
    shock_solution,
    steady_centres_of_mass,
    steady_profile,
    steady_profile_mean,
)

__all__ = [
    "diffusion_series",
    "shock_solution",
    "steady_centres_of_mass",
    "steady_profile",
    "steady_profile_mean",
]

from continuum.solve import SCHEMES, SolverStats, cell_centres, solve  # noqa: E402

__all__ += ["SCHEMES", "SolverStats", "cell_centres", "solve"]
from continuum.chute import small_particle_flux, solve_chute  # noqa: E402

__all__ += ["small_particle_flux", "solve_chute"]
