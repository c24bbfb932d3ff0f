"""Write a particle snapshot as VTK XML PolyData (``.vtp``) for ParaView, without VTK itself.

Points are the particle centres; point data: ``diameter``, ``radius``, ``species`` (0 small,
1 large, 2 base), ``velocity`` and ``angular_velocity``. In ParaView use the Glyph filter
(sphere, scale by ``diameter``, factor 1) to draw spheres.
"""

from __future__ import annotations

import numpy as np

from ._io import atomic_write_text

__all__ = ["write_vtp"]


def _arr(name, a, ncomp):
    a = np.asarray(a)
    typ = "Int32" if a.dtype.kind in "iub" else "Float64"
    fmt = "%d" if typ == "Int32" else "%.9g"
    body = " ".join(fmt % v for v in a.ravel())
    return (f'        <DataArray type="{typ}" Name="{name}" NumberOfComponents="{ncomp}" format="ascii">\n'
            f"          {body}\n        </DataArray>\n")


def write_vtp(path, snap) -> None:
    """Write ``snap`` (a :class:`dem.Snapshot`) to ``path`` as ASCII VTK PolyData."""
    n = snap.n
    conn = " ".join(str(i) for i in range(n))
    offs = " ".join(str(i + 1) for i in range(n))
    text = (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">\n'
        "  <PolyData>\n"
        f'    <Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">\n'
        "      <Points>\n" + _arr("points", snap.positions, 3).replace("        <", "        <", 1) + "      </Points>\n"
        '      <PointData Scalars="diameter" Vectors="velocity">\n'
        + _arr("diameter", snap.diameters, 1) + _arr("radius", 0.5 * snap.diameters, 1)
        + _arr("species", snap.species.astype(np.int32), 1) + _arr("velocity", snap.velocities, 3)
        + _arr("angular_velocity", snap.angular_velocities, 3)
        + "      </PointData>\n"
        "      <Verts>\n"
        f'        <DataArray type="Int32" Name="connectivity" format="ascii">\n          {conn}\n        </DataArray>\n'
        f'        <DataArray type="Int32" Name="offsets" format="ascii">\n          {offs}\n        </DataArray>\n'
        "      </Verts>\n"
        "    </Piece>\n"
        "  </PolyData>\n"
        f"  <!-- segcal DEM snapshot t = {snap.t!r} step = {snap.step} box = {snap.box!r} -->\n"
        "</VTKFile>\n"
    )
    atomic_write_text(path, text)
