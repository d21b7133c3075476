"""Shared helpers of the mesh builders: shape selection, naming, boundary checks.

Selection of OCC sub-shapes is done here by bounding box (faces, edges) or by
point coordinates (vertices) with an explicit tolerance, rather than with
netgen.occ's ``shape.faces[X < tol]`` filters, because in netgen 6.2.2608

* the strict filters ``X < t`` / ``X > t`` shrink the interval by an internal
  epsilon (about 1e-7 for faces of a Box, about 1e-6 for edges of a 2D face),
  so ``edges[X < 1e-6]`` misses the edge x = 0 of a ``Rectangle(...).Face()``;
* filters on ``shape.vertices`` do not work at all (a vertex's centre is
  reported as (0, 0, 0)), so ``vertices[X < 1e-6]`` returns every vertex;
* ``shape.edges`` / ``shape.vertices`` list each sub-shape once per parent
  (a TopExp explorer without de-duplication), e.g. 8 vertices for a
  rectangle.  Naming a sub-shape twice is harmless.
"""

from __future__ import annotations

from collections.abc import Iterable

import ngsolve

_AXES = {"x": 0, "y": 1, "z": 2}

#: Name given to the (only) domain of every mesh built here.
MATERIAL = "gel"


def tolerance(*lengths: float) -> float:
    """Geometric tolerance for selections: 1e-6 times the largest length (at least 1e-6)."""
    return 1e-6 * max([1.0] + [abs(float(v)) for v in lengths])


def _on_plane(shape, axis: str, value: float, tol: float) -> bool:
    """True when the bounding box of ``shape`` lies within ``tol`` of the plane axis = value."""
    i = _AXES[axis]
    pmin, pmax = shape.bounding_box
    lo, hi = (pmin.x, pmin.y, pmin.z)[i], (pmax.x, pmax.y, pmax.z)[i]
    return abs(lo - value) <= tol and abs(hi - value) <= tol


def select(shapes, tol: float, **where: float) -> list:
    """Sub-shapes (faces or edges) lying on all the planes given, e.g. ``select(s.faces, tol, x=0)``.

    ``where`` maps an axis name ("x", "y", "z") to the coordinate value; a shape is
    selected when its whole bounding box lies within ``tol`` of every plane.
    Duplicates of the OCC explorer are removed.
    """
    out = []
    for s in shapes:
        if all(_on_plane(s, ax, val, tol) for ax, val in where.items()):
            if not any(s == o for o in out):
                out.append(s)
    return out


def select_vertex(shape, point, tol: float) -> list:
    """Vertices of ``shape`` within ``tol`` of ``point`` (2 or 3 coordinates), de-duplicated."""
    p = tuple(point) + (0.0,) * (3 - len(point))
    out = []
    for v in shape.vertices:
        q = v.p
        if max(abs(q.x - p[0]), abs(q.y - p[1]), abs(q.z - p[2])) <= tol:
            if not any(v == o for o in out):
                out.append(v)
    return out


def name_all(selected: list, name: str, maxh: float | None = None, what: str = "boundary") -> None:
    """Give every selected sub-shape ``name`` (and a local mesh size ``maxh`` if given).

    Raises RuntimeError if nothing was selected: a builder must never silently
    produce a mesh with a missing boundary.
    """
    if not selected:
        raise RuntimeError(f"geometry construction: no {what} found for {name!r}")
    for s in selected:
        s.name = name
        if maxh is not None:
            s.maxh = maxh


def check_positive(**values: float) -> None:
    for key, val in values.items():
        if val is None:
            continue
        if not (float(val) > 0.0):
            raise ValueError(f"{key} must be positive, got {val!r}")


def boundary_names(mesh: ngsolve.Mesh, codim: int = 1) -> set[str]:
    """Set of the named boundaries of ``mesh``.

    codim=1 (default): the boundaries of co-dimension one (``mesh.GetBoundaries()``):
    points of a 1D mesh, edges of a 2D mesh, faces of a 3D mesh.
    codim=2: ``mesh.GetBBoundaries()`` (points of a 2D mesh, edges of a 3D mesh);
    codim=3: ``mesh.GetBBBoundaries()`` (points of a 3D mesh).
    Unnamed entities of codim >= 2 are reported by netgen as "default"; that name is
    dropped, as is the empty string.
    """
    if codim == 1:
        names = mesh.GetBoundaries()
    elif codim == 2:
        names = mesh.GetBBoundaries()
    elif codim == 3:
        names = mesh.GetBBBoundaries()
    else:
        raise ValueError(f"codim must be 1, 2 or 3, got {codim!r}")
    drop = {""} if codim == 1 else {"", "default"}
    return {n for n in names if n not in drop}


def require_boundaries(mesh: ngsolve.Mesh, names: str | Iterable[str], codim: int = 1) -> None:
    """Raise ValueError unless every name in ``names`` is a boundary of ``mesh``.

    The message reads ``mesh has no boundary named 'foo'; its boundaries are [...]``
    (sorted).  ``codim`` as in :func:`boundary_names` (2 for the "support" edge of
    beam3d or the "support" point of beam_section).
    """
    if isinstance(names, str):
        names = [names]
    have = boundary_names(mesh, codim=codim)
    kind = "boundary" if codim == 1 else f"codim-{codim} boundary"
    kinds = "boundaries" if codim == 1 else f"codim-{codim} boundaries"
    for n in names:
        if n not in have:
            raise ValueError(f"mesh has no {kind} named {n!r}; its {kinds} are {sorted(have)}")


def to_ngsolve(geo, maxh: float, curve: int | None = None, grading: float | None = None,
               layers: tuple | None = None) -> ngsolve.Mesh:
    """Mesh an OCCGeometry with netgen, wrap it as ngsolve.Mesh and curve it if asked.

    layers: (boundary regex, thicknesses) of quadrilateral (2D) / prismatic (3D) boundary
    layers grown inward into the domain, one thickness per layer (not cumulative), the
    outermost first (netgen BoundaryLayerParameters; curving of the layers is enabled,
    netgen disables it by default). The faces between
    layers and interior appear as extra boundaries "mapped_<name>"."""
    kwargs = {"maxh": float(maxh)}
    if grading is not None:
        kwargs["grading"] = float(grading)
    if layers:
        from netgen.meshing import BoundaryLayerParameters
        where, thickness = layers
        thickness = [float(t) for t in thickness]
        if any(not (t > 0) for t in thickness):
            raise ValueError(f"boundary layer thicknesses must be positive, got {thickness}")
        kwargs["boundary_layers"] = [BoundaryLayerParameters(
            boundary=where, thickness=thickness, new_material=MATERIAL, domain=MATERIAL,
            outside=False, disable_curving=False)]
    mesh = ngsolve.Mesh(geo.GenerateMesh(**kwargs))
    if curve:
        from ..distributed import active
        mesh.curve_order = int(curve)
        if active() is None:     # to be distributed: curved after (ngsgel.distributed)
            mesh.Curve(int(curve))
    return mesh
