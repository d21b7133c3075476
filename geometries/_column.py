"""3D column for checking the 1D reduction of benchmark 3."""

from __future__ import annotations

import numpy as np
import ngsolve
from netgen.occ import Box, OCCGeometry

from ._common import MATERIAL, check_positive, name_all, select, to_ngsolve, tolerance


def column(width: float = 0.25, height: float = 1.0, maxh: float = 0.125,
           top_maxh: float | None = None) -> ngsolve.Mesh:
    """3D box [0, width] x [0, width] x [0, height] (tetrahedra), dry coordinates.

    Parameters
    ----------
    width : side of the square cross-section, units of L0 (dimensionless).
    height : dry length along Z, units of L0.
    maxh : global mesh size, units of L0.
    top_maxh : local mesh size on the permeable top face (boundary layer); None: maxh.

    Boundaries (faces, ``mesh.GetBoundaries()``):
      "bottom" (Z = 0), "top" (Z = height, permeable),
      "left" (X = 0), "right" (X = width), "front" (Y = 0), "back" (Y = width)
      -- the four side walls carry roller conditions.
    Domain "gel".  Not curved (flat geometry).
    """
    check_positive(width=width, height=height, maxh=maxh, top_maxh=top_maxh)
    w, h = float(width), float(height)
    tol = tolerance(w, h)
    box = Box((0, 0, 0), (w, w, h))
    box.mat(MATERIAL)
    name_all(select(box.faces, tol, z=0.0), "bottom")
    name_all(select(box.faces, tol, z=h), "top", maxh=top_maxh)
    name_all(select(box.faces, tol, x=0.0), "left")
    name_all(select(box.faces, tol, x=w), "right")
    name_all(select(box.faces, tol, y=0.0), "front")
    name_all(select(box.faces, tol, y=w), "back")
    return to_ngsolve(OCCGeometry(box), maxh)


def column_structured(width: float, nodes, n_lateral: int = 1) -> ngsolve.Mesh:
    """Hexahedral column [0, width]² × [0, 1] whose Z nodes are ``nodes`` (a 1D mesh of the
    column extruded). Boundaries (``ngsolve.meshes.MakeStructured3DMesh``): back/front
    X = 0/width, left/right Y = 0/width, bottom/top Z = 0/1."""
    from ngsolve.meshes import MakeStructured3DMesh
    check_positive(width=width)
    nodes = np.asarray(nodes, float)
    nz = len(nodes) - 1
    xi = np.linspace(0.0, 1.0, nz + 1)

    def mapping(x, y, z):
        return width * x, width * y, float(np.interp(z, xi, nodes))
    return MakeStructured3DMesh(hexes=True, nx=int(n_lateral), ny=int(n_lateral), nz=nz,
                                mapping=mapping)
