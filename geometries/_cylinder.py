"""Cylinder of benchmark 2: axisymmetric (r, z) quarter section and 3D 1/8 model."""

from __future__ import annotations

import functools
import math

import numpy as np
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


def revolve_section(section: ngsolve.Mesh, sectors: int = 4, angle: float = 0.5 * math.pi,
                    names: dict | None = None, curve: bool = True) -> ngsolve.Mesh:
    """3D mesh swept from an axisymmetric (r, z) section mesh about the z axis.

    Each section element and each of ``sectors`` equal sectors of [0, angle] give one solid:
    quad → hexahedron, triangle → prism; elements touching the axis degenerate into prisms
    (quad with an edge on it), pyramids (triangle with a vertex on it) or tetrahedra (triangle
    with an edge on it). The solution of an axisymmetric problem does not vary with θ, so few
    sectors suffice, while the section keeps the anisotropic boundary layers it was meshed
    with (a tetrahedral mesher cannot grade them in r and z only).

    names: section boundary → 3D boundary name (default: side → "side", end → "end",
        midplane → "z0"); other section boundaries (the axis, netgen's internal "moved_*"
        layer interfaces) give no face. The planes θ = 0 (y = 0) and θ = angle are the
        boundaries "y0" and "x0" for a quarter (angle π/2), "theta0" and "theta1" otherwise
        (0 < angle < 2π).
    curve: put the elements on the circles of revolution by an order-2 isoparametric map
        (``mesh.SetDeformation``; ``mesh.deformation`` holds it), so that chords do not
        shrink the surface-to-volume ratio by 1/cos(Δθ/2).
    Domain "gel".
    """
    from netgen.meshing import Element2D, Element3D, FaceDescriptor, Mesh, MeshPoint, Pnt
    if section.dim != 2:
        raise ValueError(f"revolve_section needs a 2D (r, z) section mesh, got {section.dim}D")
    if int(sectors) != sectors or sectors < 1:
        raise ValueError(f"sectors must be a positive integer, got {sectors!r}")
    if not 0 < angle < 2 * math.pi:
        raise ValueError(f"angle must lie in (0, 2π), got {angle!r}")
    names = {"side": "side", "end": "end", "midplane": "z0"} if names is None else dict(names)
    thetas = [angle * j / sectors for j in range(sectors + 1)]
    pts2 = [tuple(v.point) for v in section.vertices]
    scale = max(max(abs(c) for c in p) for p in pts2)
    on_axis = [abs(p[0]) <= 1e-9 * scale for p in pts2]

    m = Mesh(dim=3)
    ids = {}

    def pid(v, j):
        key = (v, 0 if on_axis[v] else j)
        if key not in ids:
            r, z = pts2[v]
            th = thetas[key[1]]
            ids[key] = m.Add(MeshPoint(Pnt(r * math.cos(th), r * math.sin(th), z)))
        return ids[key]

    def xyz(i):
        return np.array(m.Points()[i].p)

    def oriented(pts, base):
        """Netgen's volume orientation: (p1 − p0) × (p_base−1 − p0) · (p_base − p0) < 0 (as
        netgen's own meshes); reverse both base polygons otherwise."""
        p = [xyz(i) for i in pts]
        if np.dot(np.cross(p[1] - p[0], p[base - 1] - p[0]), p[base] - p[0]) > 0:
            rev = list(reversed(pts[:base]))
            top = list(reversed(pts[base:])) if len(pts) == 2 * base else pts[base:]
            pts = rev + top
        return pts

    m.SetMaterial(1, MATERIAL)
    for el in section.Elements(ngsolve.VOL):
        vs = [v.nr for v in el.vertices]
        ax = [on_axis[v] for v in vs]
        for j in range(sectors):
            a, b = j, j + 1
            if not any(ax):                       # prism or hexahedron
                pts = [pid(v, a) for v in vs] + [pid(v, b) for v in vs]
                m.Add(Element3D(1, oriented(pts, len(vs))))
                continue
            k = len(vs)
            first = next(i for i in range(k) if ax[i] and not ax[i - 1]) if not all(ax) else 0
            ring = vs[first:] + vs[:first]        # ring[0] is the first axis vertex
            nax = sum(ax)
            if k == 3 and nax == 1:               # pyramid: apex on the axis
                _, p, q = ring
                pts = [pid(p, a), pid(q, a), pid(q, b), pid(p, b), pid(ring[0], a)]
                m.Add(Element3D(1, oriented(pts, 4)))
            elif k == 3 and nax == 2:             # tetrahedron
                o1, o2, q = ring
                m.Add(Element3D(1, oriented([pid(o1, a), pid(o2, a), pid(q, a), pid(q, b)], 3)))
            elif k == 4 and nax == 2 and ax[(first + 1) % 4]:   # prism: an edge on the axis
                o1, o2, q2, q1 = ring             # edges o1–q1 and o2–q2 sweep the triangles
                pts = [pid(o1, a), pid(q1, a), pid(q1, b), pid(o2, a), pid(q2, a), pid(q2, b)]
                m.Add(Element3D(1, oriented(pts, 3)))
            else:
                raise ValueError("revolve_section: a section element touches the axis in a "
                                 f"way that does not sweep into one solid ({el.type}, "
                                 f"{nax} vertices on the axis)")

    def add_face(name, pts, outward):
        if name not in faces:
            faces[name] = m.Add(FaceDescriptor(surfnr=len(faces) + 1, domin=1, domout=0,
                                               bc=len(faces) + 1))
            m.SetBCName(faces[name] - 1, name)
        p = [xyz(i) for i in pts]
        if np.dot(np.cross(p[1] - p[0], p[2] - p[0]), outward(p)) < 0:
            pts = list(reversed(pts))
        m.Add(Element2D(faces[name], pts))

    faces = {}
    inner = {}        # section edge -> centroid of its element (to orient the faces outward)
    for el in section.Elements(ngsolve.VOL):
        vs = [v.nr for v in el.vertices]
        c = np.mean([pts2[v] for v in vs], axis=0)
        for i in range(len(vs)):
            inner[frozenset((vs[i - 1], vs[i]))] = c
    for el in section.Elements(ngsolve.BND):
        if el.mat not in names:
            continue
        v1, v2 = [v.nr for v in el.vertices]
        p1, p2 = np.array(pts2[v1]), np.array(pts2[v2])
        n_rz = np.array([p2[1] - p1[1], p1[0] - p2[0]])
        if np.dot(n_rz, 0.5 * (p1 + p2) - inner[frozenset((v1, v2))]) < 0:
            n_rz = -n_rz
        for j in range(sectors):
            ring = [pid(v1, j), pid(v2, j), pid(v2, j + 1), pid(v1, j + 1)]
            ring = [q for i, q in enumerate(ring) if q not in ring[:i]]    # axis: a triangle
            th = 0.5 * (thetas[j] + thetas[j + 1])
            out = np.array([n_rz[0] * math.cos(th), n_rz[0] * math.sin(th), n_rz[1]])
            add_face(names[el.mat], ring, lambda p, out=out: out)
    n0 = np.array([-math.sin(thetas[0]), math.cos(thetas[0]), 0.0])
    n1 = np.array([-math.sin(thetas[-1]), math.cos(thetas[-1]), 0.0])
    plane0, plane1 = ("y0", "x0") if abs(angle - 0.5 * math.pi) < 1e-12 else ("theta0", "theta1")
    for el in section.Elements(ngsolve.VOL):
        vs = [v.nr for v in el.vertices]
        add_face(plane0, [pid(v, 0) for v in vs], lambda p: -n0)
        add_face(plane1, [pid(v, sectors) for v in vs], lambda p: n1)
    mesh = ngsolve.Mesh(m)
    if curve:
        _curve_revolved(mesh, angle / sectors)
        # how a distributed copy is curved again (ngsgel.distributed.distribute)
        mesh.recurve = functools.partial(_curve_revolved, dtheta=angle / sectors)
    return mesh


def _edge_bubble_at_midpoint():
    """The value of NGSolve's order-2 H1 edge bubble at its edge's midpoint, found on a
    one-element mesh of this process: evaluating a GridFunction of a distributed mesh
    is collective, and ranks hold different edges."""
    from ngsolve.meshes import MakeStructured3DMesh
    cube = MakeStructured3DMesh(hexes=True, nx=1, ny=1, nz=1)
    fes = ngsolve.H1(cube, order=2)
    probe = ngsolve.GridFunction(fes)
    edge = next(iter(cube.edges))
    probe.vec[fes.GetDofNrs(edge)[0]] = 1.0
    a, b = (np.array(cube[v].point) for v in edge.vertices)
    return probe(cube(*(0.5 * (a + b))))


def _curve_revolved(mesh, dtheta):
    """Order-2 isoparametric map of a revolved mesh onto its circles: the order-2 interpolant
    of the radial map that sends each chord onto its arc. The map is zero at the vertices and
    on the sector planes, and linear in X on the plane of each sector's middle angle, so the
    interpolant has only the bubbles of the θ edges (chord midpoint X_m → X_m / cos(Δθ/2));
    NGSolve's ``Set`` (a local L2 projection) would move the vertices."""
    fes = ngsolve.H1(mesh, order=2)
    d = ngsolve.GridFunction(ngsolve.VectorH1(mesh, order=2))
    lift = 1.0 / math.cos(0.5 * dtheta) - 1.0
    bubble = _edge_bubble_at_midpoint()
    values = [c.vec.FV().NumPy() for c in d.components]
    for edge in mesh.edges:
        a, b = (np.array(mesh[v].point) for v in edge.vertices)
        if np.hypot(*a[:2]) == 0.0 or abs(a[2] - b[2]) > 1e-12 * (1.0 + abs(a[2])) or \
                abs(np.hypot(*a[:2]) - np.hypot(*b[:2])) > 1e-12 * np.hypot(*a[:2]):
            continue                              # not a θ edge (same r and z, other angle)
        dof = fes.GetDofNrs(edge)[0]
        mid = 0.5 * (a + b)
        for k in (0, 1):
            values[k][dof] = lift * mid[k] / bubble
    mesh.SetDeformation(d)
