"""VTK output written by ngsgel itself: one .vtu per frame, a .pvd series over them.

Fields are CoefficientFunctions of the state on the dry (reference) mesh. They are evaluated
there, at material points of each element (its vertices and, for ``order=2``, its edge
midpoints), and written on the deformed positions X + u of those points, as VTK quadratic
cells: the P2 displacement (and a curved reference geometry) is represented exactly, and no
field is ever evaluated on a moved mesh (``ngsolve.VTKOutput`` evaluates on the mesh as it is,
so with ``SetDeformation`` active it takes Grad u on the deformed mesh).

Every element has its own points (fields derived from Grad u jump between elements); the cell
data ``element`` is the NGSolve element number. Binary data (base64, Float64) round-trips
exactly. :func:`read_vtu` parses these files (and ASCII ones) back into numpy arrays.
"""
import base64
import os
import xml.etree.ElementTree as ET_xml

import numpy as np
import ngsolve as ng

from .files import atomic_write

# per element type: reference vertices in VTK order, the edges whose midpoints a quadratic
# cell adds (VTK order), and the VTK cell types (linear, quadratic)
_CELLS = {
    ng.ET.SEGM: ([(0.0,), (1.0,)], [(0, 1)], 3, 21),
    ng.ET.TRIG: ([(0, 0), (1, 0), (0, 1)], [(0, 1), (1, 2), (2, 0)], 5, 22),
    ng.ET.QUAD: ([(0, 0), (1, 0), (1, 1), (0, 1)], [(0, 1), (1, 2), (2, 3), (3, 0)], 9, 23),
    ng.ET.TET: ([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)],
                [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)], 10, 24),
    ng.ET.PYRAMID: ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1)],
                    [(0, 1), (1, 2), (2, 3), (3, 0), (0, 4), (1, 4), (2, 4), (3, 4)], 14, 27),
    # VTK's wedge: the base (0, 1, 2) has its right-hand normal pointing away from (3, 4, 5)
    ng.ET.PRISM: ([(0, 0, 0), (0, 1, 0), (1, 0, 0), (0, 0, 1), (0, 1, 1), (1, 0, 1)],
                  [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5)],
                  13, 26),
    ng.ET.HEX: ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1),
                 (0, 1, 1)],
                [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5),
                 (2, 6), (3, 7)], 12, 25),
}


# vertex permutations that reverse a cell's orientation (used where an element's map from
# the reference element has a negative Jacobian, as the revolved mesh's prisms do)
_MIRROR = {ng.ET.TRIG: (0, 2, 1), ng.ET.QUAD: (0, 3, 2, 1), ng.ET.TET: (0, 2, 1, 3),
           ng.ET.PYRAMID: (0, 3, 2, 1, 4), ng.ET.PRISM: (0, 2, 1, 3, 5, 4),
           ng.ET.HEX: (0, 3, 2, 1, 4, 7, 6, 5)}


def _mirrored(et, order):
    """Node order of the mirrored cell: its vertices permuted, each edge midpoint moved to
    the position of the edge it lies on in the new numbering."""
    verts, edges, _, _ = _CELLS[et]
    perm = _MIRROR[et]
    nodes = list(perm)
    if order == 2:
        index = {frozenset(e): len(verts) + i for i, e in enumerate(edges)}
        nodes += [index[frozenset((perm[a], perm[b]))] for a, b in edges]
    return np.array(nodes, np.int64)


def reference_points(et, order=2):
    """The material points of one element of type ``et`` in VTK node order."""
    verts, edges, _, _ = _CELLS[et]
    pts = [tuple(float(c) for c in v) for v in verts]
    if order == 2:
        pts += [tuple(0.5 * (a + b) for a, b in zip(verts[i], verts[j])) for i, j in edges]
    return pts


def _pad3(a):
    a = np.asarray(a, float).reshape(len(a), -1)
    return np.hstack([a, np.zeros((len(a), 3 - a.shape[1]))]) if a.shape[1] < 3 else a


class FrameWriter:
    """Writes the fields of the current state of one mesh as .vtu files.

    fields: name -> CoefficientFunction (scalars, or vectors of up to 3 components, padded
    to 3 so that ParaView treats them as vectors). displacement: the CF u moving the
    points (None: reference positions). order: 2 (quadratic cells, default) or 1.
    The points and cells depend on the mesh only and are found once.
    """

    def __init__(self, mesh, fields, displacement=None, order=2):
        if order not in (1, 2):
            raise ValueError(f"VTK order must be 1 (linear cells) or 2 (quadratic), got {order!r}")
        self.mesh, self.order = mesh, order
        self.names = list(fields)
        self.dims = [fields[n].dim for n in self.names]
        types = sorted({el.type for el in mesh.Elements(ng.VOL)}, key=int)
        rules = {et: ng.IntegrationRule(reference_points(et, order), [0.0] *
                                        len(reference_points(et, order))) for et in types}
        self.points = mesh.MapToAllElements(rules, ng.VOL)
        counts = np.array([len(rules[el.type].points) for el in mesh.Elements(ng.VOL)])
        cell_type = {et: _CELLS[et][3 if order == 2 else 2] for et in types}
        self.cell_types = np.array([cell_type[el.type] for el in mesh.Elements(ng.VOL)],
                                   np.uint8)
        self.offsets = np.cumsum(counts).astype(np.int64)
        self.connectivity = self._connectivity(mesh, types, counts)
        coords = (ng.x, ng.y, ng.z)[: mesh.dim]
        parts = list(coords) + ([displacement] if displacement is not None else [])
        for n in self.names:
            parts.append(fields[n])
        # one compiled vector CF: a single evaluation per frame
        self._cf = ng.CoefficientFunction(tuple(parts)).Compile()
        self._has_u = displacement is not None

    def _connectivity(self, mesh, types, counts):
        """Each element's own points, mirrored where the element map reverses orientation
        (VTK's cells are then positively oriented, as ParaView's normals and volumes expect)."""
        conn = np.arange(self.offsets[-1], dtype=np.int64)
        if mesh.dim == 1:
            return conn
        det = np.ravel(ng.Det(ng.specialcf.JacobianMatrix(mesh.dim))(self.points))
        mirror = {et: _mirrored(et, self.order) for et in types}
        start = self.offsets - counts
        for k, el in enumerate(mesh.Elements(ng.VOL)):
            if det[start[k]:self.offsets[k]].sum() < 0:
                conn[start[k]:self.offsets[k]] = start[k] + mirror[el.type]
        return conn

    def values(self):
        """(deformed positions (n, 3), {name: values (n,) or (n, 3)}) of the current state."""
        v = np.asarray(self._cf(self.points)).reshape(len(self.points), -1)
        d = self.mesh.dim
        X = v[:, :d]
        col = d
        if self._has_u:
            X = X + v[:, d:2 * d]
            col = 2 * d
        out = {}
        for n, k in zip(self.names, self.dims):
            block = v[:, col:col + k]
            out[n] = block[:, 0] if k == 1 else _pad3(block)
            col += k
        return _pad3(X), out

    def write(self, path, time=None):
        """Write the current state to ``path`` (.vtu), atomically."""
        X, fields = self.values()
        write_vtu(path, X, self.connectivity, self.offsets, self.cell_types, fields,
                  {"element": np.arange(len(self.cell_types), dtype=np.int64)}, time)


# -------------------------------------------------------------------------------- files
def _b64(a):
    raw = np.ascontiguousarray(a).tobytes()
    return base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")


_VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.int64): "Int64",
              np.dtype(np.uint8): "UInt8"}


def _array(name, a, ncomp=None):
    a = np.asarray(a)
    ncomp = ncomp or (a.shape[1] if a.ndim == 2 else 1)
    return (f'<DataArray type="{_VTK_TYPES[a.dtype]}" Name="{name}" '
            f'NumberOfComponents="{ncomp}" format="binary">{_b64(a)}</DataArray>')


def write_vtu(path, points, connectivity, offsets, types, point_data, cell_data=None,
              time=None):
    """An UnstructuredGrid .vtu (XML, binary base64 data, UInt64 headers), atomically."""
    pd = "".join(_array(n, np.asarray(a, np.float64)) for n, a in point_data.items())
    cd = "".join(_array(n, a) for n, a in (cell_data or {}).items())
    fd = ("" if time is None else
          f'<FieldData>{_array("TimeValue", np.array([float(time)]))}</FieldData>')
    text = ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" '
            'byte_order="LittleEndian" header_type="UInt64">\n<UnstructuredGrid>' + fd +
            f'<Piece NumberOfPoints="{len(points)}" NumberOfCells="{len(types)}">'
            f'<Points>{_array("Points", np.asarray(points, np.float64), 3)}</Points>'
            f'<Cells>{_array("connectivity", np.asarray(connectivity, np.int64))}'
            f'{_array("offsets", np.asarray(offsets, np.int64))}'
            f'{_array("types", np.asarray(types, np.uint8))}</Cells>'
            f'<PointData>{pd}</PointData><CellData>{cd}</CellData></Piece>'
            '</UnstructuredGrid>\n</VTKFile>\n')
    atomic_write(path, text)


def write_pvd(path, entries):
    """A .pvd collection of (time, file name relative to the .pvd) entries, atomically."""
    lines = "".join(f'<DataSet timestep="{t:.17g}" part="0" file="{f}"/>\n' for t, f in entries)
    atomic_write(path, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="1.0" '
                       f'byte_order="LittleEndian">\n<Collection>\n{lines}</Collection>\n'
                       '</VTKFile>\n')


def write_pvtu(path, pieces, point_data, cell_data=(), time=None):
    """A parallel .pvtu over the ``pieces`` (.vtu file names relative to it) of a distributed
    mesh, one per rank with elements; ``point_data`` / ``cell_data``: (name, components, VTK
    type) of their arrays. Atomically."""
    def arrays(spec):
        return "".join(f'<PDataArray type="{t}" Name="{n}" NumberOfComponents="{k}"/>'
                       for n, k, t in spec)
    fd = ("" if time is None else
          f'<FieldData>{_array("TimeValue", np.array([float(time)]))}</FieldData>')
    text = ('<?xml version="1.0"?>\n<VTKFile type="PUnstructuredGrid" version="1.0" '
            'byte_order="LittleEndian" header_type="UInt64">\n<PUnstructuredGrid GhostLevel="0">'
            + fd + '<PPoints><PDataArray type="Float64" NumberOfComponents="3"/></PPoints>'
            f'<PPointData>{arrays(point_data)}</PPointData>'
            f'<PCellData>{arrays(cell_data)}</PCellData>'
            + "".join(f'<Piece Source="{f}"/>' for f in pieces) +
            '</PUnstructuredGrid>\n</VTKFile>\n')
    atomic_write(path, text)


# -------------------------------------------------------------------------------- reading
def _decode(el, header):
    dtype = {"Float64": np.float64, "Float32": np.float32, "Int64": np.int64,
             "Int32": np.int32, "UInt8": np.uint8, "UInt32": np.uint32,
             "UInt64": np.uint64}[el.get("type")]
    ncomp = int(el.get("NumberOfComponents", "1"))
    text = (el.text or "").strip()
    if el.get("format", "ascii") == "ascii":
        a = np.array(text.split(), dtype=dtype)
    else:
        raw = base64.b64decode(text)
        h = np.dtype(header).itemsize
        n = int(np.frombuffer(raw[:h], header)[0])
        a = np.frombuffer(raw[h:h + n], dtype).copy()
    return a.reshape(-1, ncomp) if ncomp > 1 else a


def read_vtu(path):
    """Parse a .vtu (XML, ascii or inline binary) into {"points", "connectivity", "offsets",
    "types", "point_data": {name: array}, "cell_data": {...}, "time"}."""
    root = ET_xml.parse(path).getroot()
    header = {"UInt64": np.uint64, "UInt32": np.uint32}[root.get("header_type", "UInt32")]
    piece = root.find("UnstructuredGrid/Piece")
    out = {"points": _decode(piece.find("Points/DataArray"), header), "time": None}
    for el in piece.find("Cells"):
        out[el.get("Name")] = _decode(el, header)
    for group, key in (("PointData", "point_data"), ("CellData", "cell_data")):
        node = piece.find(group)
        out[key] = {el.get("Name"): _decode(el, header) for el in (node if node is not None
                                                                     else [])}
    fd = root.find("UnstructuredGrid/FieldData")
    if fd is not None:
        for el in fd:
            if el.get("Name") == "TimeValue":
                out["time"] = float(_decode(el, header)[0])
    return out


def read_pvtu(path):
    """A .pvtu's pieces read (:func:`read_vtu`) and joined into one grid of the same form
    (points, cells and data in piece order; ``pieces``: the number of pieces)."""
    root = ET_xml.parse(path).getroot()
    base = os.path.dirname(path)
    parts = [read_vtu(os.path.join(base, el.get("Source"))) for el in root.iter("Piece")]
    if not parts:
        raise ValueError(f"{path} lists no pieces")
    shift = np.cumsum([0] + [len(p["points"]) for p in parts[:-1]])
    ends = np.cumsum([0] + [p["offsets"][-1] if len(p["offsets"]) else 0 for p in parts[:-1]])
    out = {"points": np.vstack([p["points"] for p in parts]),
           "connectivity": np.concatenate([p["connectivity"] + s
                                           for p, s in zip(parts, shift)]),
           "offsets": np.concatenate([p["offsets"] + e for p, e in zip(parts, ends)]),
           "types": np.concatenate([p["types"] for p in parts]),
           "time": parts[0]["time"], "pieces": len(parts)}
    for key in ("point_data", "cell_data"):
        out[key] = {n: np.concatenate([p[key][n] for p in parts]) for n in parts[0][key]}
    return out


def read_frame(path):
    """A frame of a .pvd: a .vtu (:func:`read_vtu`) or a distributed run's .pvtu."""
    return read_pvtu(path) if path.endswith(".pvtu") else read_vtu(path)


def read_pvd(path):
    """[(time, file path)] of a .pvd collection, in file order."""
    root = ET_xml.parse(path).getroot()
    base = os.path.dirname(path)
    return [(float(d.get("timestep")), os.path.join(base, d.get("file")))
            for d in root.iter("DataSet")]
