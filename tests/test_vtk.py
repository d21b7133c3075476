"""VTK output read back: every field of every frame equals the in-memory state.

The .vtu files are parsed (``ngsgel.vtk.read_vtu``, plain XML + base64). Each point's material
position X = x − u must be the point of the dry mesh it was written for (element by element:
fields derived from Grad u jump between elements; vertices checked against the mesh), and every
field must equal the CoefficientFunction of the state that was written, evaluated on the dry
mesh at that point, to 1e-8 of the field's magnitude. One case per kinematics: 3D tetrahedra, plane
strain, axisymmetric, and the curved revolved 3D mesh (hexahedra, prisms, pyramids).
"""
import math

import ngsolve as ng
import numpy as np
import pytest

from ngsgel import geometries as geo
import ngsgel as g
from ngsgel.inputs import table1_model
from ngsgel.observers import Timed
from ngsgel.vtk import read_pvd, read_vtu, reference_points

pytestmark = pytest.mark.slow

# 50 -> 60 mM NaCl at t = 0+: non-uniform fields near the permeable faces in the later frames
BEFORE, AFTER = g.salt_bath(50.0), g.salt_bath(60.0)
TIMES = [1e-3, 1e-2]


def _cases():
    ax_section = geo.cylinder_section(1.0, 1.0, maxh=0.5)
    return {
        "3d": (geo.cylinder_eighth(1.0, 1.0, maxh=0.6), "3d",
               {"x0": "fix_x", "y0": "fix_y", "z0": "fix_z", "side": "permeable",
                "end": "permeable"}),
        "plane_strain": (geo.quarter_disk(1.0, maxh=0.4), "plane_strain",
                         {"outer": "permeable", "xsym": "fix_y", "ysym": "fix_x"}),
        "axisymmetric": (ax_section, "axisymmetric",
                         {"axis": "fix_x", "midplane": "fix_y", "side": "permeable",
                          "end": "permeable"}),
        "revolved": (geo.revolve_section(ax_section, 2), "3d",
                     {"x0": "fix_x", "y0": "fix_y", "z0": "fix_z", "side": "permeable",
                      "end": "permeable"}),
    }


class Frames(Timed):
    """Keeps a copy of the state vector at each VTK time (the state that was written)."""

    def __init__(self, times):
        super().__init__(times)
        self.states = []

    def act(self, sim):
        self.states.append((sim.t, sim.forms.gf.vec.FV().NumPy().copy()))


def _run(case, tmp_path):
    mesh, kin, bcs = _cases()[case]
    model = table1_model(1e-2, cross_diffusion=True)
    frames = Frames([0.0] + TIMES)
    sim = g.Simulation(mesh, model, kin, bcs, g.Protocol.step(BEFORE, AFTER), out=str(tmp_path),
                       vtk=True, vtk_times=TIMES, vtk_land=True, observers=[frames],
                       name=case, dt0=1e-4, rtol=1e-2)
    sim.run(TIMES[-1])
    return sim, frames


def _material_points(mesh, data):
    """The file's points as NGSolve mesh points: element by element (cell data "element"),
    the element's vertices and edge midpoints (its material points, in the reference
    element's coordinates) mapped by the dry mesh's own element maps."""
    types = {el.type for el in mesh.Elements(ng.VOL)}
    rules = {et: ng.IntegrationRule(reference_points(et, 2), [0.0] * len(reference_points(et, 2)))
             for et in types}
    assert np.array_equal(data["cell_data"]["element"], np.arange(mesh.ne))
    return mesh.MapToAllElements(rules, ng.VOL)


def _check_vertices(mesh, X, data):
    """Independently of the element maps: each cell's vertex nodes sit (before the
    displacement) on the mesh vertices of its element."""
    verts = np.array([v.point for v in mesh.vertices])[:, :mesh.dim]
    off = np.concatenate([[0], data["offsets"]])
    for k, el in enumerate(mesh.Elements(ng.VOL)):
        nodes = data["connectivity"][off[k]:off[k + 1]][:len(el.vertices)]
        want = sorted(map(tuple, np.round(verts[[v.nr for v in el.vertices]], 12)))
        got = sorted(map(tuple, np.round(X[nodes], 12)))
        # 1e-9: NGSolve's curved-element map of the revolved mesh's pyramids places their
        # apex on the axis only to ~5e-11
        assert np.allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("case", ["3d", "plane_strain", "axisymmetric", "revolved"])
def test_vtk_fields_equal_the_state(case, tmp_path):
    sim, frames = _run(case, tmp_path)
    series = read_pvd(str(tmp_path / "vtk" / f"{case}.pvd"))
    stamps = [t for t, _ in series]
    assert stamps == pytest.approx([0.0] + TIMES, rel=1e-12)
    assert len(frames.states) == len(series)
    fields = sim.output_fields()
    mesh = sim.mesh
    for (t_file, path), (t_state, state) in zip(series, frames.states):
        assert t_file == pytest.approx(t_state, rel=1e-12)
        data = read_vtu(path)
        assert data["time"] == pytest.approx(t_state, rel=1e-12)
        sim.forms.gf.vec.FV().NumPy()[:] = state
        mips = _material_points(mesh, data)
        X = data["points"][:, :mesh.dim] - data["point_data"]["u"][:, :mesh.dim]
        _check_vertices(mesh, X, data)
        coords = np.asarray(ng.CF((ng.x, ng.y, ng.z)[:mesh.dim])(mips)).reshape(len(X), -1)
        assert np.max(np.abs(coords - X)) <= 1e-12 * max(1.0, np.max(np.abs(X)))
        for name, cf in fields.items():
            mem = np.asarray(cf(mips)).reshape(len(X), -1)
            got = data["point_data"][name].reshape(len(X), -1)[:, :mem.shape[1]]
            scale = np.max(np.abs(mem))
            assert np.max(np.abs(got - mem)) <= 1e-8 * scale, (case, t_state, name)
        if t_state == 0.0:                  # homogeneous equilibrium in the first bath
            J0 = sim.eq0.J
            assert data["point_data"]["J"] == pytest.approx(J0, rel=1e-10)
    # the last frame is not homogeneous: the comparison above was not of constants
    J = read_vtu(series[-1][1])["point_data"]["J"]
    assert np.ptp(J) > 1e-3 * np.mean(J)


def test_cylinder_first_frame_J(tmp_path):
    """Issue 17: the cylinder starts swollen in 0.05 M NaCl, J = 48.8636 (docs/theory.md §8)
    at every point of the first frame (the old VTKOutput wrote 5.146)."""
    mesh, kin, bcs = _cases()["axisymmetric"]
    model = table1_model(1e-2, cross_diffusion=True)
    g.Simulation(mesh, model, kin, bcs, g.Protocol.step(BEFORE, AFTER), out=str(tmp_path),
                 vtk=True, vtk_times=[1e-6], name="cyl", dt0=1e-6).run(1e-6)
    t0, first = read_pvd(str(tmp_path / "vtk" / "cyl.pvd"))[0]
    J = read_vtu(first)["point_data"]["J"]
    assert t0 == 0.0
    assert J == pytest.approx(48.8636, abs=5e-5)


def test_axon_first_frame_J(tmp_path):
    """The axon starts at λ0 = 2.0003 in plane strain: J = λ0² = 4.0010 everywhere."""
    from ngsgel.scenes import get
    scene = get("axon")
    p = scene.resolve("fast", {"figures": False, "reference": False, "t_end": 1e-4})
    scene.simulate(p, out=str(tmp_path), vtk=True, land_at=[1e-5])
    t0, first = read_pvd(str(tmp_path / "vtk" / "axon.pvd"))[0]
    J = read_vtu(first)["point_data"]["J"]
    assert t0 == 0.0
    assert J == pytest.approx(4.0010, abs=5e-5)
    assert math.isclose(float(np.mean(J)), 2.0003 ** 2, rel_tol=2e-4)


def test_api_default_vtk_times_are_log_spaced_per_bath_segment(tmp_path):
    """A Simulation with vtk=True and no times: frames at t = 0, then log-spaced (asked 2 per
    decade from 10·dt0 after every bath change to its end; written at the first accepted step
    at or after each, so the steps are not changed by asking for output), and at the end."""
    mesh, kin, bcs = _cases()["plane_strain"]
    prot = g.Protocol(BEFORE, [(0.0, AFTER), (1.0, BEFORE)])
    sim = g.Simulation(mesh, table1_model(1e-2), kin, bcs, prot, out=str(tmp_path), vtk=True,
                       name="auto", dt0=1e-4, rtol=1e-2)
    sim.run(10.0)
    stamps = np.array([t for t, _ in read_pvd(str(tmp_path / "vtk" / "auto.pvd"))])
    assert stamps[0] == 0.0 and stamps[-1] == pytest.approx(10.0)
    assert np.all(np.diff(stamps) > 0)
    steps = sim.series("t")
    assert all(np.min(np.abs(steps - t)) <= 1e-12 * max(t, 1.0) for t in stamps)
    for seg, length in ((stamps[(stamps > 0) & (stamps <= 1.0)], 1.0),
                        (stamps[stamps > 1.0] - 1.0, 9.0)):
        assert 1e-3 <= seg.min() < 1e-2                  # from 10·dt0 after the bath change
        # at least one frame per decade up to the segment's end
        assert len(seg) >= np.log10(length / 1e-3) and seg.max() == pytest.approx(length)
