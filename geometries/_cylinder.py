"""Cylinder of benchmark 2: axisymmetric (r, z) quarter section and 3D 1/8 model."""

from __future__ import annotations

import ngsolve
from netgen.occ import Box, Cylinder, Face, OCCGeometry, Pnt, Segment, Wire, Z

from ._common import MATERIAL, check_positive, name_all, select, to_ngsolve, tolerance


def rectangle_face(a: float, b: float):
    """Face [0, a] x [0, b] in the plane z = 0, built from explicit segments."""
    pts = [(0.0, 0.0, 0.0), (a, 0.0, 0.0), (a, b, 0.0), (0.0, b, 0.0)]
    return Face(Wire([Segment(pts[i], pts[(i + 1) % 4]) for i in range(4)]))


def cylinder_section(radius: float = 1.0, half_length: float = 2.0, maxh: float = 0.2,
                     boundary_maxh: float | None = None,
                     boundary_layer: list | None = None) -> ngsolve.Mesh:
    """2D (r, z) rectangle [0, radius] x [0, half_length]: axisymmetric quarter section.

    Mesh coordinate x = r, y = z (dry coordinates, units of L0).  Volumes and
    weak forms need the weight 2*pi*x (e.g. V = Integrate(2*pi*x, mesh)).

    Parameters
    ----------
    radius : dry radius R, units of L0.
    half_length : dry half length H/2, units of L0 (the paper's cylinder has H = 4 R).
    maxh : global mesh size, units of L0.
    boundary_maxh : local mesh size on the permeable edges "side" and "end"; None: maxh.
    boundary_layer : thicknesses of the individual layers (units of L0, not cumulative; the
        first is at the surface) of
        quadrilateral layers grown inward from "side" and "end" (netgen boundary layers), so
        that the first time steps after a bath change see elements thinner than the
        diffusion length (consistent-mass FEM oscillates when Δt < h²/D at the surface).

    Boundaries (edges, ``mesh.GetBoundaries()``):
      "axis"     : r = 0 (u_r = 0, no flux),
      "midplane" : z = 0 (symmetry, u_z = 0, no flux),
      "side"     : r = radius (permeable),
      "end"      : z = half_length (permeable).
    Domain "gel".  Not curved (flat geometry).
    """
    check_positive(radius=radius, half_length=half_length, maxh=maxh, boundary_maxh=boundary_maxh)
    R, H2 = float(radius), float(half_length)
    tol = tolerance(R, H2)
    face = rectangle_face(R, H2)
    face.name = MATERIAL
    name_all(select(face.edges, tol, x=0.0), "axis")
    name_all(select(face.edges, tol, y=0.0), "midplane")
    name_all(select(face.edges, tol, x=R), "side", maxh=boundary_maxh)
    name_all(select(face.edges, tol, y=H2), "end", maxh=boundary_maxh)
    return to_ngsolve(OCCGeometry(face, dim=2), maxh,
                      layers=("side|end", boundary_layer) if boundary_layer else None)


def cylinder_eighth(radius: float = 1.0, half_length: float = 2.0, maxh: float = 0.25,
                    boundary_maxh: float | None = None, curve: int = 2,
                    boundary_layer: list | None = None) -> ngsolve.Mesh:
    """3D 1/8 of a cylinder of axis Z: {x >= 0, y >= 0, x^2 + y^2 <= R^2, 0 <= z <= H/2}.

    Parameters
    ----------
    radius : dry radius R, units of L0.
    half_length : dry half length H/2, units of L0.
    maxh : global mesh size, units of L0.
    boundary_maxh : local mesh size on the permeable faces "side" and "end"; None: maxh.
    curve : order of the curved geometry, 2 by default; 0/None: none.
    boundary_layer : thicknesses of the individual layers (units of L0, not cumulative, the
        first at the surface) of prismatic
        layers grown inward from "side" and "end" (see ``cylinder_section``); the faces
        between layers and interior are the extra boundaries "mapped_side", "mapped_end".

    Boundaries (faces, ``mesh.GetBoundaries()``), named by the coordinate that is zero:
      "x0"   : x = 0 (symmetry, u_x = 0),
      "y0"   : y = 0 (symmetry, u_y = 0),
      "z0"   : z = 0 (mid-plane, u_z = 0),
      "side" : the curved surface x^2 + y^2 = R^2 (permeable),
      "end"  : z = H/2 (permeable).
    Domain "gel".  Exact volume pi R^2 (H/2) / 4.
    """
    check_positive(radius=radius, half_length=half_length, maxh=maxh, boundary_maxh=boundary_maxh)
    R, H2 = float(radius), float(half_length)
    tol = tolerance(R, H2)
    solid = Cylinder(Pnt(0, 0, 0), Z, r=R, h=H2) * Box((0, 0, 0), (R, R, H2))
    solid.mat(MATERIAL)
    planes = {"x0": dict(x=0.0), "y0": dict(y=0.0), "z0": dict(z=0.0), "end": dict(z=H2)}
    named = []
    for nm, where in planes.items():
        sel = select(solid.faces, tol, **where)
        name_all(sel, nm, maxh=boundary_maxh if nm == "end" else None)
        named += sel
    side = []
    for f in solid.faces:
        if not any(f == o for o in named + side):
            side.append(f)
    if len(side) != 1:
        raise RuntimeError(f"cylinder_eighth: expected one curved face, found {len(side)}")
    name_all(side, "side", maxh=boundary_maxh)
    return to_ngsolve(OCCGeometry(solid), maxh, curve=curve,
                      layers=("side|end", boundary_layer) if boundary_layer else None)
