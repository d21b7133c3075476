"""1D mesh of the constrained-swelling column (benchmark 3)."""

from __future__ import annotations

import numpy as np
import ngsolve
from netgen.meshing import Element0D, Element1D, MeshPoint, Pnt
from netgen.meshing import Mesh as NetgenMesh

from ._common import MATERIAL, check_positive


def interval_nodes(length: float = 1.0, n: int = 64, grading: float | None = None) -> np.ndarray:
    """Node coordinates 0 = z_0 < ... < z_n = length of :func:`interval`.

    With ``grading`` = g > 1 the cell sizes form a geometric sequence decreasing
    towards the top, h_i = h_0 q^i with q = g^(-1/(n-1)), so that
    max(h)/min(h) = h_0/h_{n-1} = g and the smallest cell is the top one.
    """
    check_positive(length=length)
    n = int(n)
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n!r}")
    if grading is None or grading == 1.0 or n == 1:
        if grading is not None and grading < 1.0:
            raise ValueError(f"grading must be >= 1 (largest/smallest cell), got {grading!r}")
        return np.linspace(0.0, float(length), n + 1)
    if not grading >= 1.0:
        raise ValueError(f"grading must be >= 1 (largest/smallest cell), got {grading!r}")
    q = float(grading) ** (-1.0 / (n - 1))
    h = q ** np.arange(n)
    z = np.concatenate([[0.0], np.cumsum(h)])
    z *= float(length) / z[-1]
    z[-1] = float(length)
    return z


def interval(length: float = 1.0, n: int = 64, grading: float | None = None) -> ngsolve.Mesh:
    """1D mesh of the dry column [0, length] for the laterally confined gel (benchmark 3).

    Parameters
    ----------
    length : dry length in units of the reference length L0 (dimensionless; 1.0 when
        L0 is the dry length itself).
    n : number of cells.
    grading : ratio largest cell / smallest cell (>= 1) of a geometric grading with the
        smallest cell at the top (Z = length, the permeable end, where the boundary
        layer forms).  None or 1: uniform cells.

    Returns
    -------
    ngsolve.Mesh of dimension 1.  The mesh coordinate ``x`` is the dry coordinate Z.
    Domain "gel"; boundary points (``mesh.GetBoundaries()``):
      "bottom" : Z = 0 (fixed, impermeable),
      "top"    : Z = length (free, permeable).
    Note: ``specialcf.normal(1)`` evaluates to +1 at both end points of a 1D mesh in
    NGSolve 6.2.2608; write boundary terms with explicit signs.
    """
    return line(interval_nodes(length, n, grading))


def line(nodes) -> ngsolve.Mesh:
    """1D mesh with the given increasing node coordinates (e.g. the dry radius of a radially
    symmetric body on the nodes of a reference solver). Domain "gel"; boundary points
    "bottom" (the first node) and "top" (the last), as :func:`interval`."""
    z = np.asarray(nodes, float)
    if z.ndim != 1 or len(z) < 2 or not np.all(np.diff(z) > 0):
        raise ValueError("line nodes must be at least two increasing coordinates")
    m = NetgenMesh(dim=1)
    pids = [m.Add(MeshPoint(Pnt(float(zi), 0.0, 0.0))) for zi in z]
    idx = m.AddRegion(MATERIAL, dim=1)
    idx_bottom = m.AddRegion("bottom", dim=0)
    idx_top = m.AddRegion("top", dim=0)
    # same orientation as ngsolve.meshes.Make1DMesh
    for i in range(len(pids) - 1):
        m.Add(Element1D([pids[i + 1], pids[i]], index=idx))
    m.Add(Element0D(pids[0], index=idx_bottom))
    m.Add(Element0D(pids[-1], index=idx_top))
    return ngsolve.Mesh(m)
