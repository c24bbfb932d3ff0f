"""Numba DEM of bidisperse spheres in a periodic inclined box on a rough base.

Public API: :class:`Scene` (and its parts), :class:`Simulation`, :func:`simulate`,
:func:`simulate_particles`, :func:`build`, :func:`open_run`, :func:`read_snapshots`, and the
errors (:class:`DemError` and subclasses). See docs/dem.md.
"""

from .contact import restitution_contact_time, spring_damping
from .errors import (BadScene, ContactTableFull, DemError, NonFiniteState, ParticleLost,
                     TimeStepTooLarge)
from .scene import Base, Box, Contact, Numerics, Particles, Scene, Start, Time
from .snapshots import Run, Snapshot, open_run, read_snapshot, read_snapshots

__all__ = [
    "Scene", "Particles", "Box", "Base", "Contact", "Time", "Start", "Numerics",
    "Snapshot", "Run", "open_run", "read_snapshots", "read_snapshot",
    "spring_damping", "restitution_contact_time",
    "DemError", "TimeStepTooLarge", "NonFiniteState", "ParticleLost", "ContactTableFull", "BadScene",
]


from dem.render import render_snapshot  # noqa: E402,F401  (pyvista loads only when it renders)

from .build import ParticleSet, build  # noqa: E402
from .simulate import Simulation, Trajectory, set_threads, simulate, simulate_particles  # noqa: E402

__all__ += ["build", "ParticleSet", "Simulation", "Trajectory", "simulate", "simulate_particles", "set_threads"]
from .profiles import block_average, centres_of_mass, coarse_grain, profiles, profiles_from_snapshots, read_lammps_dump, read_lammps_run, time_average  # noqa: E402,F401,E501 (coarse-graining, issue 4)
from .version import ENGINE_VERSION  # noqa: E402,F401 (bump when the kernels change results; compare.sweep keys runs by it)
