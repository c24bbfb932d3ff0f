"""One DEM simulation described as frozen, validated dataclasses; TOML in and out.

Units are the paper's (Thornton et al. 2012): lengths in d_s, times in sqrt(d_s/g), masses in
the small particle's mass (rho = 6/pi, a particle of diameter d has mass d^3). Axes: x
down-slope, y across (both periodic), z normal to the base; gravity
g (sin theta, 0, -cos theta).

The contact law (section 2 of the paper) is set by the restitution ``r_c`` and duration
``t_c`` of a small-small collision (eq. 2 with the small-small reduced mass 1/2); the same
``k_n``, ``gamma_n``, ``k_t = (k_t/k_n) k_n``, ``gamma_t = (gamma_t/gamma_n) gamma_n`` serve every
pair, so collisions involving large or fixed particles last longer and dissipate less.

Presets: :meth:`Scene.paper` (the caption of Table 1: r_c 0.6, t_c 0.005, mu 0.5) and
:meth:`Scene.paper_as_run` (the values the authors' driver ran: k_n = 29.00 N/m,
gamma = 1.17e-3 kg/s, mu 0.8; see DESIGN.md), and :meth:`Scene.tiny` for tests.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field, fields

from .contact import si_to_paper_units, spring_damping

__all__ = ["Scene", "Particles", "Box", "Base", "Contact", "Time", "Start", "Numerics",
           "CONTACT_MODELS", "START_KINDS", "BASE_KINDS"]

CONTACT_MODELS = ("normal", "tangential-dissipation", "friction")
START_KINDS = ("random", "mixed", "segregated", "profile")
BASE_KINDS = ("random", "none")


# ----------------------------------------------------------------------------- checks
def _num(section, name, value, lo=None, hi=None, lo_open=False, hi_open=False):
    where = f"{section}.{name}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} = {value!r}: must be a number")
    value = float(value)
    bad = not math.isfinite(value)
    if lo is not None:
        bad |= value <= lo if lo_open else value < lo
    if hi is not None:
        bad |= value >= hi if hi_open else value > hi
    if bad:
        lo_s = "-inf" if lo is None else repr(lo)
        hi_s = "inf" if hi is None else repr(hi)
        rng = ("(" if lo_open or lo is None else "[") + f"{lo_s}, {hi_s}" + (")" if hi_open or hi is None else "]")
        raise ValueError(f"{where} = {value!r}: must be finite and in {rng}")
    return value


def _int(section, name, value, lo):
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ValueError(f"{section}.{name} = {value!r}: must be an integer >= {lo}")
    return int(value)


def _choice(section, name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{section}.{name} = {value!r}: must be one of {', '.join(map(repr, allowed))}")
    return value


def _set(obj, name, value):
    object.__setattr__(obj, name, value)


# ----------------------------------------------------------------------------- parts
@dataclass(frozen=True)
class Particles:
    """The flowing particles.

    Attributes
    ----------
    size_ratio : float
        d_l / d_s (the paper's sigma^-1), in [1, 4].
    n_small : int
        Number of small flowing particles (5000 in the paper).
    phi0 : float
        Small particles' share of the flowing solid volume, in (0, 1]; sets the number of
        large ones: ``n_large = round(n_small (1 - phi0) / (phi0 size_ratio^3))``.
    """

    size_ratio: float = 2.0
    n_small: int = 5000
    phi0: float = 0.5

    def __post_init__(self):
        _set(self, "size_ratio", _num("particles", "size_ratio", self.size_ratio, 1.0, 4.0))
        _set(self, "n_small", _int("particles", "n_small", self.n_small, 1))
        _set(self, "phi0", _num("particles", "phi0", self.phi0, 0.0, 1.0, lo_open=True))

    @property
    def n_large(self) -> int:
        """Number of large flowing particles (equal volume to within one large particle)."""
        return int(round(self.n_small * (1.0 - self.phi0) / (self.phi0 * self.size_ratio ** 3)))

    @property
    def n_flowing(self) -> int:
        return self.n_small + self.n_large


@dataclass(frozen=True)
class Box:
    """The periodic box: ``length`` (x, down-slope) and ``width`` (y) in d_s; inclination in degrees."""

    length: float = 83.3333333333
    width: float = 5.0
    inclination: float = 25.0

    def __post_init__(self):
        _set(self, "length", _num("box", "length", self.length, 0.0, lo_open=True))
        _set(self, "width", _num("box", "width", self.width, 0.0, lo_open=True))
        _set(self, "inclination", _num("box", "inclination", self.inclination, 0.0, 90.0, hi_open=True))

    @property
    def gravity(self) -> tuple[float, float, float]:
        """Gravity (sin theta, 0, -cos theta) in units of g."""
        th = math.radians(self.inclination)
        return (math.sin(th), 0.0, -math.cos(th))


@dataclass(frozen=True)
class Base:
    """The rough base: fixed spheres with centres on z = 0 over a flat wall.

    Attributes
    ----------
    kind : {"random", "none"}
        ``random``: random sequential addition of non-overlapping spheres until
        ``max_misses`` misses in a row (the paper); ``none``: the flat wall only.
    diameter : float
        Diameter of the base spheres [d_s] (the paper: d_s).
    max_misses : int
        Consecutive failed insertions that end the random sequential addition (500).
    wall : bool
        Whether a flat frictional wall (infinite mass, same contact law) lies at ``wall_z``.
    wall_z : float
        Height of the wall [d_s] (below the base spheres' centres: -d_s/4).
    """

    kind: str = "random"
    diameter: float = 1.0
    max_misses: int = 500
    wall: bool = True
    wall_z: float = -0.25

    def __post_init__(self):
        _choice("base", "kind", self.kind, BASE_KINDS)
        _set(self, "diameter", _num("base", "diameter", self.diameter, 0.1, 4.0))
        _set(self, "max_misses", _int("base", "max_misses", self.max_misses, 1))
        if not isinstance(self.wall, bool):
            raise ValueError(f"base.wall = {self.wall!r}: must be true or false")
        _set(self, "wall_z", _num("base", "wall_z", self.wall_z, -10.0, 10.0))
        if self.kind == "none" and not self.wall:
            raise ValueError("base.wall = false with base.kind = 'none': particles would fall "
                             "forever; set base.wall = true or base.kind = 'random'")


@dataclass(frozen=True)
class Contact:
    """Linear spring-dashpot contact law (section 2 and eq. 2 of the paper).

    Attributes
    ----------
    model : {"normal", "tangential-dissipation", "friction"}
        ``normal``: normal spring-dashpot only (no rotation); ``tangential-dissipation``:
        plus a tangential dashpot gamma_t capped by mu |f_n|; ``friction``: plus the
        tangential spring k_t with history and the rotation correction of eq. (1), Coulomb
        limit mu (the default).
    r_c : float
        Restitution of a small-small collision, in (0, 1].
    t_c : float
        Duration of a small-small collision [sqrt(d_s/g)].
    kt_over_kn, gammat_over_gamman : float
        k_t / k_n (2/7) and gamma_t / gamma_n (1).
    mu : float
        Coulomb friction coefficient (microscopic, mu^p).
    """

    model: str = "friction"
    r_c: float = 0.6
    t_c: float = 0.005
    kt_over_kn: float = 2.0 / 7.0
    gammat_over_gamman: float = 1.0
    mu: float = 0.5

    def __post_init__(self):
        _choice("contact", "model", self.model, CONTACT_MODELS)
        _set(self, "r_c", _num("contact", "r_c", self.r_c, 0.0, 1.0, lo_open=True))
        _set(self, "t_c", _num("contact", "t_c", self.t_c, 0.0, 10.0, lo_open=True))
        _set(self, "kt_over_kn", _num("contact", "kt_over_kn", self.kt_over_kn, 0.0, 10.0))
        _set(self, "gammat_over_gamman", _num("contact", "gammat_over_gamman", self.gammat_over_gamman, 0.0, 10.0))
        _set(self, "mu", _num("contact", "mu", self.mu, 0.0, 100.0))

    @property
    def k_n(self) -> float:
        """Normal spring [m_s g / d_s], from r_c and t_c with the small-small reduced mass."""
        return spring_damping(self.r_c, self.t_c, 0.5)[0]

    @property
    def gamma_n(self) -> float:
        """Normal damping [m_s sqrt(g/d_s)]."""
        return spring_damping(self.r_c, self.t_c, 0.5)[1]

    @property
    def k_t(self) -> float:
        """Tangential spring (0 unless model = friction)."""
        return self.kt_over_kn * self.k_n if self.model == "friction" else 0.0

    @property
    def gamma_t(self) -> float:
        """Tangential damping (0 for model = normal)."""
        return self.gammat_over_gamman * self.gamma_n if self.model != "normal" else 0.0


@dataclass(frozen=True)
class Time:
    """Time stepping [sqrt(d_s/g)].

    Attributes
    ----------
    dt_over_tc : float
        dt / t_c of a small-small collision (the paper: 1/50).
    t_end : float
        End time.
    output_interval : float
        Time between particle snapshots.
    checkpoint_interval : float
        Time between checkpoints (one is always written at the end).
    """

    dt_over_tc: float = 0.02
    t_end: float = 100.0
    output_interval: float = 1.0
    checkpoint_interval: float = 10.0

    def __post_init__(self):
        _set(self, "dt_over_tc", _num("time", "dt_over_tc", self.dt_over_tc, 0.0, 1.0, lo_open=True))
        _set(self, "t_end", _num("time", "t_end", self.t_end, 0.0))
        _set(self, "output_interval", _num("time", "output_interval", self.output_interval, 0.0, lo_open=True))
        _set(self, "checkpoint_interval", _num("time", "checkpoint_interval", self.checkpoint_interval, 0.0, lo_open=True))


@dataclass(frozen=True)
class Start:
    """Initial packing of the flowing particles in a slab above the base.

    Attributes
    ----------
    kind : {"random", "mixed", "segregated", "profile"}
        ``random``: independent uniform positions without an overlap check (the paper), whose
        overlaps are then relaxed away before the first step (see docs/dem.md); ``mixed``:
        overlap-free random sequential insertion, species well mixed; ``segregated``:
        overlap-free, all small particles below all large ones; ``profile``: overlap-free,
        the small particles' volume fraction following the steady profile of eq. (7) at
        ``peclet`` over the slab's height (a start near a guessed steady state: the run has
        less segregating to do; docs/trade.md measures what it changes).
    solid_fraction : float
        Solid fraction of the slab, in (0, 0.45] (0.30 as the LAMMPS reference scene).
    peclet : float or None
        P_s of eq. (7) for ``kind = "profile"``, in [0, 1000] (0: well mixed, large: as
        ``segregated``); must be left out (None) for the other kinds. Not written to TOML
        when None, so scenes without it keep their TOML and run keys.
    """

    kind: str = "mixed"
    solid_fraction: float = 0.3
    peclet: float | None = None

    def __post_init__(self):
        _choice("start", "kind", self.kind, START_KINDS)
        _set(self, "solid_fraction", _num("start", "solid_fraction", self.solid_fraction, 0.0, 0.45, lo_open=True))
        if self.kind == "profile":
            if self.peclet is None:
                raise ValueError("start.peclet: required for start.kind = 'profile' "
                                 "(P_s of eq. 7, in [0, 1000])")
            _set(self, "peclet", _num("start", "peclet", self.peclet, 0.0, 1000.0))
        elif self.peclet is not None:
            raise ValueError(f"start.peclet = {self.peclet!r}: only for start.kind = 'profile' "
                             f"(got kind {self.kind!r}); leave it out (Scene.replace: "
                             "start={'kind': ..., 'peclet': None})")


@dataclass(frozen=True)
class Numerics:
    """Numerical knobs that do not change the physics.

    Attributes
    ----------
    skin : float
        Verlet-list skin [d_s]; lists are rebuilt when a particle has moved skin/2.
    max_overlap : float
        Largest tolerated overlap as a fraction of the smaller diameter of a pair; beyond it
        the run stops with :class:`dem.TimeStepTooLarge`.
    """

    skin: float = 0.1
    max_overlap: float = 0.3

    def __post_init__(self):
        _set(self, "skin", _num("numerics", "skin", self.skin, 0.0, 2.0, lo_open=True))
        _set(self, "max_overlap", _num("numerics", "max_overlap", self.max_overlap, 0.0, 1.0, lo_open=True, hi_open=True))


_PARTS = {"particles": Particles, "box": Box, "base": Base, "contact": Contact,
          "time": Time, "start": Start, "numerics": Numerics}


@dataclass(frozen=True)
class Scene:
    """A complete, validated simulation: see the module docstring for units and axes."""

    particles: Particles = field(default_factory=Particles)
    box: Box = field(default_factory=Box)
    base: Base = field(default_factory=Base)
    contact: Contact = field(default_factory=Contact)
    time: Time = field(default_factory=Time)
    start: Start = field(default_factory=Start)
    numerics: Numerics = field(default_factory=Numerics)
    seed: int = 0

    def __post_init__(self):
        for name, cls in _PARTS.items():
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name}: must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        _set(self, "seed", _int("scene", "seed", self.seed, 0))
        d_max = max(self.particles.size_ratio, 1.0, self.base.diameter)
        need = 2.0 * (d_max + self.numerics.skin)
        for name in ("length", "width"):
            if getattr(self.box, name) < need:
                raise ValueError(f"box.{name} = {getattr(self.box, name)!r}: must be >= {need:g} "
                                 "(twice the largest diameter plus skin) for the periodic images")

    # -- derived
    @property
    def dt(self) -> float:
        """Time step: dt_over_tc * t_c [sqrt(d_s/g)]."""
        return self.time.dt_over_tc * self.contact.t_c

    @property
    def n_flowing(self) -> int:
        return self.particles.n_flowing

    def replace(self, **parts) -> "Scene":
        """A copy with some fields changed: ``scene.replace(contact={"mu": 0.3}, seed=2)``."""
        return self._with({n: getattr(self, n) for n in list(_PARTS) + ["seed"]}, parts)

    @classmethod
    def _with(cls, base: dict, parts: dict) -> "Scene":
        """The scene of ``base`` (part name -> part, and ``seed``) with ``parts`` applied.

        All changes are applied before the scene is validated, so changes that are only valid
        together (a size ratio with the wider box it needs) can be made in one call.
        """
        kw = dict(base)
        for name, value in parts.items():
            if name == "seed":
                kw["seed"] = value
            elif name in _PARTS:
                if isinstance(value, dict):
                    _check_keys(name, value, _PARTS[name])
                    value = dataclasses.replace(kw[name], **value)
                kw[name] = value
            else:
                raise ValueError(f"{name}: unknown scene part (allowed: {', '.join(list(_PARTS) + ['seed'])})")
        return cls(**kw)

    # -- presets
    @classmethod
    def paper(cls, size_ratio: float = 2.0, **parts) -> "Scene":
        """The paper's scene as its Table 1 caption states it (r_c 0.6, t_c 0.005, mu 0.5).

        83.3 x 5 d_s box at 25 degrees, 5000 small particles and equal-volume large ones, a
        random rough base, dt = t_c / 50, the random start; t_end = 100.
        """
        return cls._with(dict(
            particles=Particles(size_ratio=size_ratio, n_small=5000, phi0=0.5),
            box=Box(), base=Base(), contact=Contact(model="friction", r_c=0.6, t_c=0.005, mu=0.5),
            time=Time(dt_over_tc=0.02, t_end=100.0, output_interval=1.0, checkpoint_interval=10.0),
            start=Start(kind="random"), numerics=Numerics(), seed=0), parts)

    @classmethod
    def paper_as_run(cls, size_ratio: float = 2.0, **parts) -> "Scene":
        """The paper's scene with the contact law its authors' driver ran (see DESIGN.md).

        k_n = 29.00 N/m and gamma_n = gamma_t = 1.17e-3 kg/s (r_c = 0.6 and t_c = 4e-4 s for
        the mass of a 0.45 mm-radius particle), mu = 0.8; in the toolkit's units a small-small
        collision then has t_c = 0.0287 and r_c = 0.38. t_end = 2000.
        """
        r_c, t_c = _as_run_contact()
        return cls._with(dict(
            particles=Particles(size_ratio=size_ratio, n_small=5000, phi0=0.5),
            box=Box(), base=Base(), contact=Contact(model="friction", r_c=r_c, t_c=t_c, mu=0.8),
            time=Time(dt_over_tc=0.02, t_end=2000.0, output_interval=10.0, checkpoint_interval=50.0),
            start=Start(kind="random"), numerics=Numerics(), seed=0), parts)

    @classmethod
    def tiny(cls, size_ratio: float = 1.5, n_small: int = 200, *, model: str = "friction",
             t_end: float = 1.0, **parts) -> "Scene":
        """A cheap chute for tests: a 10 x 5 d_s box, ``n_small`` small particles, the as-run law."""
        r_c, t_c = _as_run_contact()
        return cls._with(dict(
            particles=Particles(size_ratio=size_ratio, n_small=n_small, phi0=0.5),
            box=Box(length=10.0, width=5.0, inclination=25.0), base=Base(),
            contact=Contact(model=model, r_c=r_c, t_c=t_c, mu=0.8),
            time=Time(dt_over_tc=0.02, t_end=t_end, output_interval=t_end / 4, checkpoint_interval=t_end / 2),
            start=Start(kind="mixed"), numerics=Numerics(), seed=0), parts)

    # -- TOML
    def to_dict(self) -> dict:
        out = {"seed": self.seed}
        for name in _PARTS:
            # None marks an optional field left out (TOML has no null)
            out[name] = {k: v for k, v in dataclasses.asdict(getattr(self, name)).items()
                         if v is not None}
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "Scene":
        if not isinstance(data, dict):
            raise ValueError("scene: must be a table")
        unknown = set(data) - set(_PARTS) - {"seed"}
        if unknown:
            raise ValueError(f"{sorted(unknown)[0]}: unknown scene key (allowed: {', '.join(['seed'] + list(_PARTS))})")
        kw = {}
        for name, part in _PARTS.items():
            sub = data.get(name, {})
            if not isinstance(sub, dict):
                raise ValueError(f"{name}: must be a table")
            _check_keys(name, sub, part)
            kw[name] = part(**sub)
        if "seed" in data:
            kw["seed"] = data["seed"]
        return cls(**kw)

    def to_toml_string(self) -> str:
        d = self.to_dict()
        lines = ["# segcal DEM scene (units: d_s, sqrt(d_s/g), small-particle mass)",
                 f"seed = {_toml_value(d.pop('seed'))}", ""]
        for name, sub in d.items():
            lines.append(f"[{name}]")
            for k, v in sub.items():
                lines.append(f"{k} = {_toml_value(v)}")
            lines.append("")
        return "\n".join(lines)

    def to_toml(self, path) -> None:
        """Write the scene as TOML (atomically)."""
        from ._io import atomic_write_text

        atomic_write_text(path, self.to_toml_string())

    @classmethod
    def from_toml_string(cls, text: str) -> "Scene":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"scene TOML: {err}") from None
        return cls.from_dict(data)

    @classmethod
    def from_toml(cls, path) -> "Scene":
        """Read a scene; unknown keys and out-of-range values raise ValueError naming the key."""
        if not os.path.exists(path):
            raise ValueError(f"scene file {str(path)!r}: does not exist")
        with open(path, "rb") as f:
            text = f.read().decode()
        return cls.from_toml_string(text)


def _check_keys(section, sub, part):
    allowed = [f.name for f in fields(part)]
    for key in sub:
        if key not in allowed:
            raise ValueError(f"{section}.{key}: unknown key (allowed: {', '.join(allowed)})")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {v!r} to TOML")


def _as_run_contact() -> tuple[float, float]:
    """r_c, t_c of a small-small collision under the authors' driver's law (DESIGN.md)."""
    from .contact import restitution_contact_time

    d_s, rho, g = 0.6e-3, 2400.0, 9.8
    m_driver = rho * 4.0 / 3.0 * math.pi * 0.45e-3 ** 3           # 0.45 mm radius
    k_si, gamma_si = spring_damping(0.6, 4e-4, 0.5 * m_driver)    # 29.00 N/m, 1.17e-3 kg/s
    k, gamma = si_to_paper_units(k_si, gamma_si, d_s=d_s, rho=rho, g=g)
    r_c, t_c = restitution_contact_time(k, gamma, 0.5)
    return r_c, t_c
