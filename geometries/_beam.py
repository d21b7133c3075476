"""Beam of benchmark 4: 3D box (optionally halved in X) and 2D plane-strain Y-Z section."""

from __future__ import annotations

import ngsolve
from netgen.occ import Box, OCCGeometry

from ._common import MATERIAL, check_positive, name_all, select, select_vertex, to_ngsolve, tolerance
from ._cylinder import rectangle_face


def beam3d(width: float = 1.0, depth: float = 1.0, length: float = 10.0, maxh: float = 0.5,
           half: bool = True, boundary_maxh: float | None = None,
           boundary_layer: list | None = None) -> ngsolve.Mesh:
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
    boundary_layer : thickness of each prism layer grown inward from "right", the one at the
        surface first, increasing (units of L0).  Netgen stacks them: the layers end at
        depth sum(boundary_layer) (measured).  The interface to the bulk is "mapped_right".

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
    return to_ngsolve(OCCGeometry(box), maxh,
                      layers=("right", boundary_layer) if boundary_layer else None)


def beam_section(width: float = 1.0, length: float = 10.0, maxh: float = 0.25,
                 boundary_maxh: float | None = None,
                 boundary_layer: list | None = None) -> ngsolve.Mesh:
    """2D plane-strain Y-Z section of the beam, dry coordinates.

    Mesh coordinate x = Y in [0, width], mesh coordinate y = Z in [0, length].

    Parameters
    ----------
    width : dry width W (bending direction), units of L0.
    length : dry length, units of L0.
    maxh : global mesh size, units of L0.
    boundary_maxh : local mesh size on the permeable edge "right"; None: maxh.
    boundary_layer : thickness of each quadrilateral layer grown inward from "right", the
        one at the surface first, increasing (units of L0).  Netgen stacks them: the layers
        end at depth sum(boundary_layer) (measured).  The interface to the bulk is
        "mapped_right".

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
    return to_ngsolve(OCCGeometry(face, dim=2), maxh,
                      layers=("right", boundary_layer) if boundary_layer else None)


def _graded(n: int, grading: float, length: float):
    """Mapping [0, 1] -> [0, length] of the structured meshes: node i/n goes to the i-th node
    of :func:`interval_nodes` (geometric cells, the smallest at ``length``; ``grading`` = largest
    / smallest cell)."""
    import numpy as np
    from ._interval import interval_nodes
    nodes = interval_nodes(length, n, grading)
    xi = np.linspace(0.0, 1.0, n + 1)
    return lambda s: float(np.interp(s, xi, nodes))


def beam_section_structured(width: float = 1.0, length: float = 10.0, ny: int = 16,
                            nz: int = 20, grading: float = 50.0) -> ngsolve.Mesh:
    """The plane-strain Y-Z section of :func:`beam_section` as a structured quadrilateral mesh.

    Mesh coordinate x = Y in [0, width], y = Z in [0, length] (dry, units of L0).  The problem
    is nearly one-dimensional (diffusion across Y), so ``ny`` cells across the width graded
    geometrically toward the permeable edge Y = width (``grading`` = largest / smallest cell,
    as :func:`interval_nodes`) and ``nz`` uniform cells along the length resolve it with far
    fewer elements than an unstructured mesh with boundary layers.

    Names as :func:`beam_section`: boundaries "left", "right", "bottom", "top"; points
    "support" (0, 0) and "tip" (0, length).  Domain "gel".
    """
    from ngsolve.meshes import MakeStructured2DMesh
    check_positive(width=width, length=length, grading=grading)
    if int(ny) < 1 or int(nz) < 1:
        raise ValueError(f"ny and nz must be >= 1, got {ny!r}, {nz!r}")
    W, L = float(width), float(length)
    fy = _graded(int(ny), grading, W)
    mesh = MakeStructured2DMesh(quads=True, nx=int(ny), ny=int(nz),
                                mapping=lambda s, t: (fy(s), L * t),
                                bbpts=[(0.0, 0.0), (0.0, L)], bbnames=["support", "tip"])
    mesh.ngmesh.SetMaterial(1, MATERIAL)
    return ngsolve.Mesh(mesh.ngmesh)


def square_structured(n: int = 8, grading: float = 20.0, side: float = 1.0) -> ngsolve.Mesh:
    """The square [0, side]² as n x n quadrilaterals graded geometrically toward X = side
    and Y = side (``grading`` = largest / smallest cell, as :func:`interval_nodes`): the
    quarter section of a free body whose permeable faces are "right" and "top" (symmetry
    planes "left", X = 0, and "bottom", Y = 0). Domain "gel"."""
    from ngsolve.meshes import MakeStructured2DMesh
    check_positive(side=side, grading=grading)
    if int(n) < 1:
        raise ValueError(f"n (cells a side) must be >= 1, got {n!r}")
    f = _graded(int(n), grading, float(side))
    mesh = MakeStructured2DMesh(quads=True, nx=int(n), ny=int(n),
                                mapping=lambda s, t: (f(s), f(t)))
    mesh.ngmesh.SetMaterial(1, MATERIAL)
    return ngsolve.Mesh(mesh.ngmesh)


def beam3d_structured(width: float = 1.0, depth: float = 1.0, length: float = 10.0,
                      nx: int = 1, ny: int = 16, nz: int = 10, grading: float = 50.0,
                      half: bool = True) -> ngsolve.Mesh:
    """The 3D beam as a structured hexahedral mesh: the cells of
    :func:`beam_section_structured` in Y and Z, ``nx`` uniform cells in X.

    Dry coordinates X in [0, depth/2] (half) or [0, depth], Y in [0, width], Z in [0, length].
    Boundaries: "left" (Y = 0), "right" (Y = width, permeable), "bottom" (Z = 0), "top"
    (Z = length); half=True: "xsym" (X = 0, the symmetry plane u_x = 0) and "xfree"
    (X = depth/2) -- note: the reverse of :func:`beam3d`, so that the symmetry plane passes
    through the origin and the homogeneous swollen state u = (λ − 1) X satisfies u_x = 0 on
    it; half=False: "front" (X = 0), "back" (X = depth).  Edges (codim 2): "support"
    (Y = 0, Z = 0) and "tip" (Y = 0, Z = length).  Domain "gel".
    """
    from netgen.meshing import EdgeDescriptor, Element1D
    from ngsolve.meshes import MakeStructured3DMesh
    check_positive(width=width, depth=depth, length=length, grading=grading)
    if min(int(nx), int(ny), int(nz)) < 1:
        raise ValueError(f"nx, ny and nz must be >= 1, got {nx!r}, {ny!r}, {nz!r}")
    W, L = float(width), float(length)
    X = float(depth) / 2.0 if half else float(depth)
    fy = _graded(int(ny), grading, W)
    mesh = MakeStructured3DMesh(hexes=True, nx=int(nx), ny=int(ny), nz=int(nz),
                                mapping=lambda s, t, r: (X * s, fy(t), L * r))
    ng = mesh.ngmesh
    names = {"back": "xsym" if half else "front", "front": "xfree" if half else "back"}
    for i, b in enumerate(mesh.GetBoundaries()):
        ng.SetBCName(i, names.get(b, b))
    ng.SetMaterial(1, MATERIAL)
    pts = ng.Points()
    tol = tolerance(W, X, L)
    segments = list(ng.Elements1D())
    for name, z in (("support", 0.0), ("tip", L)):
        chosen = {}
        for s in segments:
            if all(abs(pts[v][1]) <= tol and abs(pts[v][2] - z) <= tol for v in s.vertices):
                chosen[frozenset(v.nr for v in s.vertices)] = list(s.vertices)
        if not chosen:
            raise RuntimeError(f"geometry construction: no edge found for {name!r}")
        k = ng.Add(EdgeDescriptor())
        for vs in chosen.values():
            ng.Add(Element1D(vs, index=k))
        ng.SetCD2Name(k, name)
    return ngsolve.Mesh(ng)
