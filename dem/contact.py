"""Restitution and contact time <-> spring and damping of the linear spring-dashpot (eq. 2).

For a linear spring-dashpot with spring ``k`` and damping ``gamma`` between two bodies of
reduced mass ``m = m_i m_j / (m_i + m_j)`` (a fixed base particle or the wall has infinite
mass, so ``m`` is the moving particle's mass), the collision lasts

    t_c = pi / sqrt(k / m - (gamma / (2 m))^2)                               (eq. 2)

and the coefficient of restitution is ``r_c = exp(-gamma t_c / (2 m))``.  The toolkit's
units are the paper's: lengths in d_s, times in sqrt(d_s / g), masses in the small
particle's mass (so rho = 6 / pi and a particle of diameter d has mass d^3).
"""

from __future__ import annotations

import math

__all__ = [
    "spring_damping",
    "restitution_contact_time",
    "reduced_mass",
    "particle_mass",
    "si_to_paper_units",
]


def particle_mass(diameter: float) -> float:
    """Mass of a sphere of ``diameter`` [d_s] in units of the small particle's mass: d^3."""
    return float(diameter) ** 3


def reduced_mass(m_i: float, m_j: float | None) -> float:
    """``m_i m_j / (m_i + m_j)``; ``m_j=None`` (or inf) is a fixed partner: ``m_i``."""
    if m_j is None or math.isinf(m_j):
        return float(m_i)
    return m_i * m_j / (m_i + m_j)


def spring_damping(r_c: float, t_c: float, m_red: float = 0.5) -> tuple[float, float]:
    """Spring ``k`` and damping ``gamma`` giving restitution ``r_c`` and duration ``t_c``.

    Parameters
    ----------
    r_c : float
        Coefficient of restitution, in (0, 1].
    t_c : float
        Contact duration [sqrt(d_s/g)], > 0.
    m_red : float
        Reduced mass of the pair [small-particle masses]; 0.5 is a small-small pair.

    Returns
    -------
    k, gamma : float
        Spring constant [m_s g / d_s] and damping [m_s sqrt(g / d_s)], eq. (2) inverted.
    """
    if not (0.0 < r_c <= 1.0):
        raise ValueError(f"r_c = {r_c!r}: must be in (0, 1]")
    if not (t_c > 0.0 and math.isfinite(t_c)):
        raise ValueError(f"t_c = {t_c!r}: must be finite and > 0")
    gamma = -2.0 * m_red * math.log(r_c) / t_c
    k = m_red * ((math.pi / t_c) ** 2 + (gamma / (2.0 * m_red)) ** 2)
    return k, gamma


def restitution_contact_time(k: float, gamma: float, m_red: float) -> tuple[float, float]:
    """Restitution and contact time (eq. 2) of a pair of reduced mass ``m_red``.

    Returns ``(r_c, t_c)``; an overdamped pair gives ``(0.0, inf)``.
    """
    w2 = k / m_red - (gamma / (2.0 * m_red)) ** 2
    if w2 <= 0.0:
        return 0.0, math.inf
    t_c = math.pi / math.sqrt(w2)
    return math.exp(-gamma * t_c / (2.0 * m_red)), t_c


def si_to_paper_units(k_si: float, gamma_si: float, *, d_s: float = 0.6e-3,
                      rho: float = 2400.0, g: float = 9.8) -> tuple[float, float]:
    """Convert a spring [N/m] and damping [kg/s] to the toolkit's units.

    Returns ``(k, gamma)`` in [m_s g / d_s] and [m_s sqrt(g / d_s)], where
    ``m_s = rho pi d_s^3 / 6``.
    """
    m_s = rho * math.pi / 6.0 * d_s ** 3
    return k_si * d_s / (m_s * g), gamma_si * math.sqrt(d_s / g) / m_s
