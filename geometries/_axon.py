"""2D plane-strain quarter disk of the axon (benchmark 1)."""

from __future__ import annotations

import math

import ngsolve
from netgen.occ import ArcOfCircle, Face, OCCGeometry, Segment, Wire

from ._common import MATERIAL, check_positive, name_all, select, select_vertex, to_ngsolve, tolerance


def quarter_disk(radius: float = 1.0, maxh: float = 0.1, boundary_maxh: float | None = None,
                 curve: int = 2, boundary_layer: list | None = None) -> ngsolve.Mesh:
    """2D quarter disk {x >= 0, y >= 0, x^2 + y^2 <= radius^2}, dry coordinates.

    Parameters
    ----------
    radius : dry radius R0 in units of L0 (dimensionless; 1.0 when L0 = R0).
    maxh : global mesh size, units of L0.
    boundary_maxh : local mesh size on the arc (permeable surface, boundary layer);
        None: maxh.
    curve : order of the curved (isoparametric) geometry, 2 by default; 0/None: none.
    boundary_layer : thicknesses of the individual layers (units of L0, not cumulative, the
        first at the arc) of quadrilateral
        layers grown inward from the arc: they resolve the radial boundary layer of the
        first steps after a bath change without refining along the arc.

    Boundaries (edges, ``mesh.GetBoundaries()``):
      "outer" : the arc r = radius (permeable, traction free),
      "xsym"  : the edge on y = 0 (symmetry, u_y = 0),
      "ysym"  : the edge on x = 0 (symmetry, u_x = 0).
    Point (``mesh.GetBBoundaries()``): "center" at the origin.
    Domain "gel".
    """
    check_positive(radius=radius, maxh=maxh, boundary_maxh=boundary_maxh)
    R = float(radius)
    tol = tolerance(R)
    s = R / math.sqrt(2.0)
    wire = Wire([Segment((0, 0, 0), (R, 0, 0)),
                 ArcOfCircle((R, 0, 0), (s, s, 0), (0, R, 0)),
                 Segment((0, R, 0), (0, 0, 0))])
    face = Face(wire)
    face.name = MATERIAL
    xsym = select(face.edges, tol, y=0.0)
    ysym = select(face.edges, tol, x=0.0)
    name_all(xsym, "xsym")
    name_all(ysym, "ysym")
    outer = [e for e in face.edges if not any(e == o for o in xsym + ysym)]
    outer = [e for i, e in enumerate(outer) if not any(e == o for o in outer[:i])]
    name_all(outer, "outer", maxh=boundary_maxh)
    name_all(select_vertex(face, (0.0, 0.0), tol), "center", what="vertex")
    return to_ngsolve(OCCGeometry(face, dim=2), maxh, curve=curve,
                      layers=("outer", boundary_layer) if boundary_layer else None)
