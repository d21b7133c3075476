"""Beam of benchmark 4: 3D box (optionally halved in X) and 2D plane-strain Y-Z section."""

from __future__ import annotations

import ngsolve
from netgen.occ import Box, OCCGeometry

from ._common import MATERIAL, check_positive, name_all, select, select_vertex, to_ngsolve, tolerance
from ._cylinder import rectangle_face


def beam3d(width: float = 1.0, depth: float = 1.0, length: float = 10.0, maxh: float = 0.5,
           half: bool = True, boundary_maxh: float | None = None) -> ngsolve.Mesh:
    """3D beam, dry coordinates: X in [0, depth] (or [0, depth/2] if half), Y in [0, width],
    Z in [0, length].  Bends in Y; only the face Y = width is permeable.

    Parameters
    ----------
    width : dry width W in Y (bending direction), units of L0 (1.0 when L0 = W).
    depth : dry depth in X, units of L0.
    length : dry length in Z (long, vertical axis), units of L0.
    maxh : global mesh size, units of L0.
    half : model only X in [0, depth/2]; the face X = depth/2 is then the symmetry plane.
    boundary_maxh : local mesh size on the permeable face "right"; None: maxh.

    Boundaries (faces, ``mesh.GetBoundaries()``):
      "bottom" : Z = 0 (support, u_z = 0),      "top"   : Z = length,
      "left"   : Y = 0 (impermeable),           "right" : Y = width (permeable),
      half=True : "xfree" (X = 0, traction free), "xsym" (X = depth/2, u_x = 0),
      half=False: "front" (X = 0), "back" (X = depth).
    Edges (``mesh.GetBBoundaries()``, codim 2):
      "support" : Z = 0, Y = 0 (line support u_y = 0; use dirichlet_bbnd="support"),
      "tip"     : Z = length, Y = 0 (the top-left edge whose u_y is u2).
    Domain "gel".  Not curved (flat geometry).
    """
    check_positive(width=width, depth=depth, length=length, maxh=maxh, boundary_maxh=boundary_maxh)
    W, D, L = float(width), float(depth), float(length)
    xmax = D / 2.0 if half else D
    tol = tolerance(W, D, L)
    box = Box((0, 0, 0), (xmax, W, L))
    box.mat(MATERIAL)
    name_all(select(box.faces, tol, z=0.0), "bottom")
    name_all(select(box.faces, tol, z=L), "top")
    name_all(select(box.faces, tol, y=0.0), "left")
    name_all(select(box.faces, tol, y=W), "right", maxh=boundary_maxh)
    name_all(select(box.faces, tol, x=0.0), "xfree" if half else "front")
    name_all(select(box.faces, tol, x=xmax), "xsym" if half else "back")
    name_all(select(box.edges, tol, z=0.0, y=0.0), "support", what="edge")
    name_all(select(box.edges, tol, z=L, y=0.0), "tip", what="edge")
    return to_ngsolve(OCCGeometry(box), maxh)


def beam_section(width: float = 1.0, length: float = 10.0, maxh: float = 0.25,
                 boundary_maxh: float | None = None) -> ngsolve.Mesh:
    """2D plane-strain Y-Z section of the beam, dry coordinates.

    Mesh coordinate x = Y in [0, width], mesh coordinate y = Z in [0, length].

    Parameters
    ----------
    width : dry width W (bending direction), units of L0.
    length : dry length, units of L0.
    maxh : global mesh size, units of L0.
    boundary_maxh : local mesh size on the permeable edge "right"; None: maxh.

    Boundaries (edges, ``mesh.GetBoundaries()``):
      "left" (Y = 0, impermeable), "right" (Y = width, permeable),
      "bottom" (Z = 0, u_z = 0), "top" (Z = length).
    Points (``mesh.GetBBoundaries()``, codim 2):
      "support" : (0, 0), the point support u_y = 0 (dirichlet_bbnd="support"),
      "tip"     : (0, length), the top-left corner whose u_y is u2.
    Domain "gel".
    """
    check_positive(width=width, length=length, maxh=maxh, boundary_maxh=boundary_maxh)
    W, L = float(width), float(length)
    tol = tolerance(W, L)
    face = rectangle_face(W, L)
    face.name = MATERIAL
    name_all(select(face.edges, tol, x=0.0), "left")
    name_all(select(face.edges, tol, x=W), "right", maxh=boundary_maxh)
    name_all(select(face.edges, tol, y=0.0), "bottom")
    name_all(select(face.edges, tol, y=L), "top")
    name_all(select_vertex(face, (0.0, 0.0), tol), "support", what="vertex")
    name_all(select_vertex(face, (0.0, L), tol), "tip", what="vertex")
    return to_ngsolve(OCCGeometry(face, dim=2), maxh)
