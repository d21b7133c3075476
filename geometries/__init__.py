"""Mesh builders of the ngsgel benchmark scenes (netgen / netgen.occ).

Every builder returns an ``ngsolve.Mesh`` in DRY reference coordinates: lengths
are dimensionless, already divided by the reference length L0 chosen by the
caller.  The single domain is named "gel"; every boundary is named; curved
geometries are curved to order 2 (``mesh.Curve(2)``; a revolved section by an
order-2 ``mesh.deformation``).

=====================  ====  ==================================================
builder                dim   boundaries (codim 1)  [codim 2]
=====================  ====  ==================================================
interval, line         1     bottom, top
column                 3     bottom, top, left, right, front, back
column_structured      3     bottom, top, back, front, left, right (hexahedra)
quarter_disk           2     outer, xsym (y=0), ysym (x=0)      [center]
cylinder_section       2     axis, midplane, side, end
cylinder_eighth        3     x0, y0, z0, side, end
revolve_section        3     x0, y0, z0, side, end (from cylinder_section)
beam3d (half=True)     3     bottom, top, left, right, xfree, xsym [support, tip]
beam3d (half=False)    3     bottom, top, left, right, front, back [support, tip]
beam_section           2     left, right, bottom, top           [support, tip]
square_structured      2     left, right, bottom, top (quadrilaterals)
=====================  ====  ==================================================

Codim-1 names: ``mesh.GetBoundaries()`` / ``mesh.Boundaries("name")``; codim-2
names (points of a 2D mesh, edges of a 3D mesh): ``mesh.GetBBoundaries()`` /
``mesh.BBoundaries("name")``, usable as ``H1(..., dirichlet_bbnd="support")``.
"""

from ._axon import quarter_disk
from ._beam import (beam3d, beam3d_structured, beam_section, beam_section_structured,
                    square_structured)
from ._column import column, column_structured
from ._common import MATERIAL, boundary_names, require_boundaries
from ._cylinder import cylinder_eighth, cylinder_section, revolve_section
from ._interval import interval, interval_nodes, line

__all__ = [
    "MATERIAL",
    "beam3d",
    "beam3d_structured",
    "beam_section",
    "beam_section_structured",
    "boundary_names",
    "column",
    "column_structured",
    "cylinder_eighth",
    "cylinder_section",
    "interval",
    "interval_nodes",
    "line",
    "quarter_disk",
    "square_structured",
    "require_boundaries",
    "revolve_section",
]
