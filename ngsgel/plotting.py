"""Figures: matplotlib without a screen (Agg), and fields drawn on a deformed mesh section.

:class:`Section` samples a field of the state on a 2D mesh, or on one named face of a 3D
mesh, element by element (each element's own values: fields derived from Grad u jump
between elements), on the deformed positions; :func:`draw_section` shades them smoothly
inside each element on the mesh's own triangles (no Delaunay triangles across concave edges,
no cell-mean stripes on graded meshes, no seams).
"""
import os

import numpy as np
import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plt", "Section", "draw_section"]

# per face type: reference points (vertices, edge midpoints [, centre]) and sub-triangles
_LOCAL = {
    "TRIG": ([(0, 0), (1, 0), (0, 1), (0.5, 0), (0.5, 0.5), (0, 0.5)],
             [(0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)]),
    "QUAD": ([(0, 0), (1, 0), (1, 1), (0, 1), (0.5, 0), (1, 0.5), (0.5, 1), (0, 0.5),
              (0.5, 0.5)],
             [(0, 4, 8), (4, 1, 8), (1, 5, 8), (5, 2, 8), (2, 6, 8), (6, 3, 8), (3, 7, 8),
              (7, 0, 8)]),
}


class Section:
    """Sample points of a mesh section: every element of a 2D mesh, or every face of the
    boundary ``face`` of a 3D mesh; ``axes``: the two coordinates drawn (e.g. (0, 2) for the
    x–z plane of a 3D mesh). Found once; :meth:`sample` evaluates a state on them."""

    def __init__(self, mesh, face=None, axes=(0, 1)):
        import ngsolve as ng
        from .distributed import Reduction
        self.mesh, self.axes = mesh, tuple(axes)
        # a distributed mesh: each rank samples its elements, rank 0 gathers them
        self.red = Reduction(mesh)
        vb = ng.VOL if face is None else ng.BND
        if face is None and mesh.dim != 2:
            raise ValueError("a section of a 3D mesh needs the name of one of its faces")
        elements = [el for el in mesh.Elements(vb) if face is None or el.mat == face]
        if not self.red.max(len(elements)):
            raise ValueError(f"mesh has no boundary named {face!r} for a section")
        rules = {et: ng.IntegrationRule(_LOCAL[str(et).split(".")[-1]][0],
                                        [0.0] * len(_LOCAL[str(et).split(".")[-1]][0]))
                 for et in {el.type for el in mesh.Elements(vb)}}
        counts = [len(rules[el.type].points) for el in mesh.Elements(vb)]
        start = np.concatenate([[0], np.cumsum(counts)]).astype(int)
        keep = [el.nr for el in elements]
        if keep:
            pts = mesh.MapToAllElements(rules, vb)
            X = np.asarray(ng.CF((ng.x, ng.y, ng.z)[: mesh.dim])(pts)).reshape(len(pts), -1)
        else:                   # a rank of a distributed mesh without elements of the section
            pts, X = None, np.zeros((0, mesh.dim))
        idx, tris, centres = [], [], []
        for nr in keep:
            local = _LOCAL[str(mesh[ng.ElementId(vb, nr)].type).split(".")[-1]][1]
            tris += [[len(idx) + a for a in tri] for tri in local]
            idx += list(range(start[nr], start[nr + 1]))
            centres += [X[start[nr]:start[nr + 1]].mean(axis=0)] * counts[nr]
        self.triangles = np.array(tris, int).reshape(-1, 3)
        self.X = X[idx].reshape(len(idx), mesh.dim)
        if self.red.parallel:
            parts = self.red.gather((self.triangles, len(idx)))
            if self.red.root:
                shifts = np.cumsum([0] + [n for _, n in parts[:-1]])
                self.triangles = np.vstack([t + k for (t, _), k in zip(parts, shifts)])
        if not keep:
            self.points = None
        elif face is None:
            self.points = pts[idx]
        else:   # points of the face, each nudged into its own face: one volume element each
            Y = self.X + 1e-9 * (np.array(centres) - self.X)
            self.points = mesh(*[Y[:, k] for k in range(mesh.dim)])

    def sample(self, u, field):
        """(deformed coordinates (n, 2) in ``axes``, values (n,)) of the CF ``field`` with the
        displacement CF ``u``."""
        n = len(self.X)
        if n:
            X = self.X + np.asarray(u(self.points)).reshape(n, -1)
            vals = np.asarray(field(self.points)).reshape(n)
        else:                   # a rank without elements of the section
            X, vals = self.X, np.zeros(0)
        xy = X[:, self.axes]
        if self.red.parallel:
            parts = self.red.gather((xy, vals))
            if self.red.root:
                xy = np.vstack([a for a, _ in parts])
                vals = np.concatenate([b for _, b in parts])
        return xy, vals


def draw_section(ax, triangles, xy, values, vmin=None, vmax=None, cmap="viridis"):
    """Shade ``values`` at the points ``xy`` over ``triangles`` (Gouraud: smooth inside each
    element, jumps between elements kept); equal axes fitted to the drawing."""
    import matplotlib.tri as mtri
    tri = mtri.Triangulation(xy[:, 0], xy[:, 1], triangles)
    im = ax.tripcolor(tri, values, shading="gouraud", vmin=vmin, vmax=vmax, cmap=cmap,
                      rasterized=True)
    ax.set_aspect("equal")
    pad = 0.02 * np.ptp(xy, axis=0).max()
    ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
    ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
    return im
