"""Named DEM errors; each message says what went wrong and what to change."""

from __future__ import annotations

__all__ = ["DemError", "TimeStepTooLarge", "NonFiniteState", "ParticleLost", "ContactTableFull", "BadScene"]


class DemError(RuntimeError):
    """Base class of the DEM's run-time faults."""


class TimeStepTooLarge(DemError):
    """An overlap beyond ``numerics.max_overlap``: dt is too large for the stiffness."""


class NonFiniteState(DemError):
    """A position, velocity or force became NaN or infinite."""


class ParticleLost(DemError):
    """A flowing particle left through the base (or the wall)."""


class ContactTableFull(DemError):
    """The neighbour table could not be grown enough."""


class BadScene(ValueError):
    """A scene or particle set that cannot be simulated (a ValueError naming the field)."""
