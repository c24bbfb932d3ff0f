"""SWEEP.toml: any Scene field over a list or a grid, for ``segcal sweep``.

A sweep file::

    preset = "quick"          # base preset: quick | depth10 | paper-depth | ... | paper-as-run (default quick)
    mode = "grid"             # grid: every combination; zip: the i-th values together
    out = "sweep-mu"          # output directory (default: sweep-<file stem>)

    [sweep]                   # the swept fields: a list of values each
    size_ratio = [1.5, 2.0]   # a bare name is fine where it is one Scene field's (particles.size_ratio)
    contact.mu = [0.3, 0.5]   # section.key names any Scene field (docs/dem.md)

    [scene]                   # fixed changes to the base scene, for every run (optional)
    time.t_end = 200.0

    [analysis]                # changes to the preset's analysis (optional)
    width = 0.5               # coarse-graining width; also dz, kappa, n_blocks, window

``mode`` may also be given inside ``[sweep]``. Every key is checked at the door: an unknown
key, a bare name that belongs to two sections (``kind``: base.kind or start.kind), a swept
value that is not a non-empty list, lists of unequal length in ``zip`` mode, and any value a
Scene refuses raise ``ValueError`` naming the key (``sweep.contact.mu``, ...).
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["SweepSpec", "load_spec", "parse_spec", "resolve_field", "scene_fields", "series_fields", "MODES",
           "RUN_CONTROL_FIELDS"]

MODES = ("grid", "zip")
#: Fields that say how long a run goes and how often it writes, not what flows: zipped with
#: the size ratio (each ratio its own run length, as the presets run them) they do not split a
#: sweep into series (:func:`series_fields`).
RUN_CONTROL_FIELDS = ("time.t_end", "time.output_interval", "time.checkpoint_interval")
_TOP_KEYS = ("preset", "mode", "out", "sweep", "scene", "analysis")
_ANALYSIS_KEYS = ("width", "dz", "kappa", "n_blocks", "window")


def scene_fields() -> dict:
    """Every Scene field by its full name: ``{"particles.size_ratio": Particles, ..., "seed": None}``."""
    from dem.scene import _PARTS

    out = {"seed": None}
    for section, part in _PARTS.items():
        for f in dataclasses.fields(part):
            out[f"{section}.{f.name}"] = part
    return out


def resolve_field(key: str, where: str = "sweep") -> str:
    """The full ``section.key`` of a (possibly bare) field name; ValueError naming it if none."""
    fields_ = scene_fields()
    if key in fields_:
        return key
    if "." in key:
        section, name = key.split(".", 1)
        sections = sorted({k.split(".")[0] for k in fields_ if "." in k})
        if section not in sections:
            raise ValueError(f"{where}.{key}: unknown scene section {section!r} (allowed: "
                             f"{', '.join(sections)}, or seed)")
        allowed = [k.split(".", 1)[1] for k in fields_ if k.startswith(section + ".")]
        raise ValueError(f"{where}.{key}: unknown key {name!r} in [{section}] (allowed: {', '.join(allowed)})")
    matches = [k for k in fields_ if k.split(".")[-1] == key]
    if len(matches) == 1:
        return matches[0]
    if len(matches) > 1:
        raise ValueError(f"{where}.{key}: ambiguous, name one of {', '.join(matches)}")
    raise ValueError(f"{where}.{key}: not a Scene field (write section.key, e.g. contact.mu; "
                     "see docs/dem.md for the fields)")


def series_fields(rows, fields, x_field):
    """The swept fields whose combinations make a sweep's series (the curves of its plot, its
    eq. 13 fits): every field but ``x_field``, less the :data:`RUN_CONTROL_FIELDS` that take
    one value at each value of ``x_field`` among ``rows`` (a zip of size ratios with their own
    run lengths is one curve, not one point per length; a grid over run lengths keeps a curve
    per length)."""
    def follows_x(f):
        seen = {}
        return all(seen.setdefault(repr(r[x_field]), repr(r[f])) == repr(r[f]) for r in rows)

    return [f for f in fields if f != x_field and not (f in RUN_CONTROL_FIELDS and follows_x(f))]


def _flatten(table, prefix=""):
    """``{"contact": {"mu": [..]}}`` (TOML's dotted keys) -> ``{"contact.mu": [..]}``."""
    out = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def _nest(flat: dict) -> dict:
    """``{"contact.mu": 0.3, "seed": 2}`` -> Scene.replace keywords ``{"contact": {"mu": 0.3}, "seed": 2}``."""
    out = {}
    for key, value in flat.items():
        if "." in key:
            section, name = key.split(".", 1)
            out.setdefault(section, {})[name] = value
        else:
            out[key] = value
    return out


def _label(value) -> str:
    text = format(value, "g") if isinstance(value, float) else str(value).lower() if isinstance(value, bool) else str(value)
    return re.sub(r"[^A-Za-z0-9._+-]", "_", text)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep.

    Attributes
    ----------
    preset : compare.presets.Preset
        The base preset, with ``[scene]`` and ``[analysis]`` applied.
    fields : tuple of str
        The swept fields, full names (``particles.size_ratio``, ``contact.mu``), file order.
    values : dict
        Field -> tuple of values.
    mode : {"grid", "zip"}
    out : str
        Default output directory.
    fixed : dict
        The ``[scene]`` changes (full names -> value).
    analysis : dict
        The ``[analysis]`` changes.
    points : tuple of dict
        One dict per run: field -> value (grid: the last field varies fastest).
    """

    preset: object
    fields: tuple
    values: dict
    mode: str = "grid"
    out: str = "sweep"
    fixed: dict = field(default_factory=dict)
    analysis: dict = field(default_factory=dict)
    points: tuple = ()
    names: tuple = ()

    def scenes(self) -> dict:
        """``{name: dem.Scene}`` for :func:`compare.sweep.run_sweep`, in point order.

        A point that sets the size ratio gets the preset's run length for that ratio
        (``Preset.t_end_by_ratio``, as ``segcal reproduce`` runs it) unless ``time.t_end`` is
        fixed under ``[scene]`` or swept."""
        own_t_end = "time.t_end" in self.fixed or "time.t_end" in self.values
        out = {}
        for name, p in zip(self.names, self.points):
            scene = self.preset.base.replace(**_nest(p))
            if "particles.size_ratio" in p and not own_t_end:
                t_end = self.preset.t_end_by_ratio.get(round(float(p["particles.size_ratio"]), 9))
                if t_end is not None:
                    scene = scene.replace(time={"t_end": t_end})
            out[name] = scene
        return out

    def with_preset(self, preset) -> "SweepSpec":
        """The same sweep over another base preset (re-validated)."""
        return parse_spec(self.to_dict() | {"preset": getattr(preset, "name", preset)})

    def to_dict(self) -> dict:
        """The spec as the TOML table it came from (full field names)."""
        return {"preset": self.preset.name, "mode": self.mode, "out": self.out,
                "sweep": {k: list(v) for k, v in self.values.items()},
                "scene": dict(self.fixed), "analysis": dict(self.analysis)}


def parse_spec(data: dict, *, preset=None, default_out="sweep") -> SweepSpec:
    """Validate a sweep table (as read from SWEEP.toml) into a :class:`SweepSpec`.

    ``preset`` overrides the table's ``preset``. Raises ``ValueError`` naming the bad key.
    """
    from compare.presets import get_preset

    if not isinstance(data, dict):
        raise ValueError("sweep file: must be a TOML table")
    data = dict(data)
    for key in data:
        if key not in _TOP_KEYS:
            raise ValueError(f"{key}: unknown key (allowed at the top: {', '.join(_TOP_KEYS)}; "
                             "swept fields go under [sweep], fixed ones under [scene])")
    swept = data.get("sweep")
    if not isinstance(swept, dict) or not swept:
        raise ValueError("sweep: missing or empty; give at least one field, e.g. "
                         "[sweep] size_ratio = [1.5, 2.0]")
    swept = dict(swept)
    mode = data.get("mode", "grid")
    if "mode" in swept:
        if "mode" in data and data["mode"] != swept["mode"]:
            raise ValueError(f"sweep.mode = {swept['mode']!r}: contradicts mode = {data['mode']!r}")
        mode = swept.pop("mode")
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r}: must be one of {', '.join(map(repr, MODES))}")

    name = preset if preset is not None else data.get("preset", "quick")
    base = get_preset(name)  # ValueError "preset = ...: must be one of ..." for an unknown name

    fixed = {}
    scene_tab = data.get("scene", {})
    if not isinstance(scene_tab, dict):
        raise ValueError("scene: must be a table of section.key = value")
    for key, value in _flatten(scene_tab).items():
        fixed[resolve_field(key, "scene")] = value
    if fixed:
        try:
            base = base.replace(base=_nest(fixed))
        except ValueError as err:
            # a fixed field valid only with a swept one (start.kind = "profile" needs the swept
            # start.peclet): validate it with the first point; every point sets the swept fields
            first = {resolve_field(k, "sweep"): v[0] for k, v in _flatten(swept).items()
                     if isinstance(v, list) and v}
            try:
                base = base.replace(base=_nest({**first, **fixed}))
            except ValueError:
                raise ValueError(f"scene: {err}") from None

    analysis = data.get("analysis", {})
    if not isinstance(analysis, dict):
        raise ValueError("analysis: must be a table")
    for key in analysis:
        if key not in _ANALYSIS_KEYS:
            raise ValueError(f"analysis.{key}: unknown key (allowed: {', '.join(_ANALYSIS_KEYS)})")
    if analysis:
        kw = dict(analysis)
        if "window" in kw:
            w = kw["window"]
            if not (isinstance(w, list) and len(w) == 2):
                raise ValueError(f"analysis.window = {w!r}: must be [t_start, t_end]")
            kw["window"] = tuple(float(v) for v in w)
        try:
            base = base.replace(**kw)
        except (ValueError, TypeError) as err:
            raise ValueError(f"analysis: {err}") from None

    values = {}
    for key, vals in _flatten(swept).items():
        full = resolve_field(key, "sweep")
        if full in values:
            raise ValueError(f"sweep.{key}: {full} is swept twice")
        if full in fixed:
            raise ValueError(f"sweep.{key}: {full} is also fixed under [scene]; keep one")
        if not isinstance(vals, list) or not vals:
            raise ValueError(f"sweep.{key} = {vals!r}: must be a non-empty list of values "
                             "(a single fixed value goes under [scene])")
        if mode == "grid" and len({repr(v) for v in vals}) != len(vals):
            raise ValueError(f"sweep.{key} = {vals!r}: values must be distinct")
        for v in vals:  # each value on its own, so the error names this key
            try:
                base.base.replace(**_nest({full: v}))
            except ValueError as err:
                raise ValueError(f"sweep.{key} = {v!r}: {err}") from None
        values[full] = tuple(vals)
    fields_ = tuple(values)
    if mode == "zip":
        lengths = {k: len(v) for k, v in values.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError("sweep: mode = 'zip' needs lists of one length, got "
                             + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
        combos = list(zip(*values.values()))
    else:
        combos = list(itertools.product(*values.values()))
    points = tuple(dict(zip(fields_, c)) for c in combos)
    seen = {}
    for i, c in enumerate(combos):
        if repr(c) in seen:
            raise ValueError(f"sweep: points {seen[repr(c)]} and {i} are the same ({dict(zip(fields_, c))})")
        seen[repr(c)] = i
    short = {f: f.split(".")[-1] for f in fields_}
    names = []
    for i, p in enumerate(points):
        label = "_".join(f"{short[f]}{_label(v)}" for f, v in p.items())
        names.append(f"p{i:03d}_{label}"[:100])
    for name_, p in zip(names, points):  # combinations (e.g. box length vs size ratio) checked too
        try:
            base.base.replace(**_nest(p))
        except ValueError as err:
            raise ValueError(f"sweep: the point {name_} ({p}): {err}") from None
    out = data.get("out", default_out)
    if not isinstance(out, str) or not out:
        raise ValueError(f"out = {out!r}: must be a directory name")
    return SweepSpec(preset=base, fields=fields_, values=values, mode=mode, out=out, fixed=fixed,
                     analysis=dict(analysis), points=points, names=tuple(names))


def load_spec(source, *, preset=None) -> SweepSpec:
    """Read and validate SWEEP.toml (a path), a TOML string or an already-parsed table."""
    if isinstance(source, dict):
        return parse_spec(source, preset=preset)
    text, stem = None, "sweep"
    if isinstance(source, (str, os.PathLike)) and os.path.exists(source):
        path = Path(source)
        text, stem = path.read_text(), f"sweep-{path.stem}"
    elif isinstance(source, str) and ("=" in source or "[" in source):
        text = source
    else:
        raise ValueError(f"sweep file {str(source)!r}: does not exist")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"sweep file: {err}") from None
    return parse_spec(data, preset=preset, default_out=stem)
