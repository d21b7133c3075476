"""Tests of the mesh builders in ngsgel.geometries (coarse meshes, a few seconds in all)."""

import math

import numpy as np
import pytest
from ngsolve import BND, ET, H1, VOL, CoefficientFunction, Integrate, specialcf, x, y, z

from ngsgel.geometries import (
    beam3d,
    beam_section,
    boundary_names,
    column,
    cylinder_eighth,
    cylinder_section,
    interval,
    interval_nodes,
    quarter_disk,
    require_boundaries,
    revolve_section,
)


def bnd_measure(mesh, name):
    """Length/area of a codim-1 boundary (number of points for a 1D mesh)."""
    return Integrate(1, mesh, definedon=mesh.Boundaries(name))


def bbnd_measure(mesh, name):
    """Length of a codim-2 edge of a 3D mesh (number of points for a 2D mesh)."""
    return Integrate(1, mesh, definedon=mesh.BBoundaries(name))


def count_bnd_elements(mesh, name):
    return sum(1 for el in mesh.Elements(BND) if el.mat == name)


def vertex_coords(mesh):
    return np.array([v.point for v in mesh.vertices])


# --------------------------------------------------------------------------- interval
def test_interval_uniform():
    m = interval(length=2.5, n=10)
    assert m.dim == 1 and m.ne == 10
    assert boundary_names(m) == {"bottom", "top"}
    assert m.GetMaterials() == ("gel",)
    assert Integrate(1, m) == pytest.approx(2.5, rel=1e-12)
    z = np.sort(vertex_coords(m)[:, 0])
    assert np.allclose(np.diff(z), 0.25)
    # boundary points sit where they should
    assert bnd_measure(m, "bottom") == pytest.approx(1.0)
    assert bnd_measure(m, "top") == pytest.approx(1.0)
    fes = H1(m, order=1, dirichlet="bottom")
    fixed = [i for i in range(fes.ndof) if not fes.FreeDofs()[i]]
    assert len(fixed) == 1
    assert m.vertices[fixed[0]].point[0] == pytest.approx(0.0, abs=1e-14)
    fes = H1(m, order=1, dirichlet="top")
    fixed = [i for i in range(fes.ndof) if not fes.FreeDofs()[i]]
    assert m.vertices[fixed[0]].point[0] == pytest.approx(2.5, rel=1e-14)


@pytest.mark.parametrize("grading", [1.0, 10.0, 1000.0])
def test_interval_grading(grading):
    n = 40
    m = interval(length=1.0, n=n, grading=grading)
    z = np.sort(vertex_coords(m)[:, 0])
    h = np.diff(z)
    assert len(h) == n
    assert z[0] == 0.0 and z[-1] == 1.0
    assert h.max() / h.min() == pytest.approx(grading, rel=1e-9)
    if grading > 1:
        assert np.argmin(h) == n - 1  # smallest cell at the top (permeable end)
        assert np.argmax(h) == 0
    assert np.all(np.diff(h) <= 1e-15)  # monotonically decreasing towards the top
    assert Integrate(1, m) == pytest.approx(1.0, rel=1e-12)
    assert np.allclose(z, interval_nodes(1.0, n, grading))


def test_interval_rejects_bad_grading():
    with pytest.raises(ValueError):
        interval(grading=0.5)
    with pytest.raises(ValueError):
        interval(n=0)


# --------------------------------------------------------------------------- column
def test_column():
    w, h = 0.25, 1.0
    m = column(width=w, height=h, maxh=0.125)
    assert m.dim == 3
    assert boundary_names(m) == {"bottom", "top", "left", "right", "front", "back"}
    assert Integrate(1, m) == pytest.approx(w * w * h, rel=1e-10)
    for nm in ("bottom", "top"):
        assert bnd_measure(m, nm) == pytest.approx(w * w, rel=1e-10)
    for nm in ("left", "right", "front", "back"):
        assert bnd_measure(m, nm) == pytest.approx(w * h, rel=1e-10)
    # the faces are where their names say
    assert Integrate(x, m, definedon=m.Boundaries("right")) == pytest.approx(w * w * h, rel=1e-10)
    assert Integrate(y, m, definedon=m.Boundaries("back")) == pytest.approx(w * w * h, rel=1e-10)


def test_column_top_refinement():
    coarse = column(maxh=0.125)
    fine = column(maxh=0.125, top_maxh=0.03)
    assert fine.ne > coarse.ne
    assert Integrate(1, fine) == pytest.approx(0.0625, rel=1e-10)
    assert bnd_measure(fine, "top") == pytest.approx(0.0625, rel=1e-10)
    # top face triangles are much smaller than the bottom ones
    n_top = count_bnd_elements(fine, "top")
    n_bottom = count_bnd_elements(fine, "bottom")
    assert n_top > 4 * n_bottom


# --------------------------------------------------------------------------- quarter disk
def test_quarter_disk_area_and_arc():
    R = 1.0
    m = quarter_disk(radius=R, maxh=0.1)
    assert m.dim == 2
    assert boundary_names(m) == {"outer", "xsym", "ysym"}
    assert boundary_names(m, codim=2) == {"center"}
    area = Integrate(1, m)
    assert abs(area / (math.pi * R**2 / 4) - 1) < 1e-6
    assert bnd_measure(m, "outer") == pytest.approx(math.pi * R / 2, rel=1e-6)
    assert bnd_measure(m, "xsym") == pytest.approx(R, rel=1e-12)
    assert bnd_measure(m, "ysym") == pytest.approx(R, rel=1e-12)
    # xsym is the edge on y = 0, ysym the edge on x = 0
    assert Integrate(y * y, m, definedon=m.Boundaries("xsym")) == pytest.approx(0.0, abs=1e-14)
    assert Integrate(x * x, m, definedon=m.Boundaries("ysym")) == pytest.approx(0.0, abs=1e-14)
    assert Integrate(x * x + y * y, m, definedon=m.Boundaries("outer")) == pytest.approx(
        math.pi / 2 * R**2 * R, rel=1e-6)
    assert bbnd_measure(m, "center") == pytest.approx(1.0)


def test_quarter_disk_is_curved_order2():
    """Area error of the order-2 curved mesh falls like h^4 (and is far below the straight one)."""
    exact = math.pi / 4
    err = {}
    for h in (0.2, 0.1):
        err[h] = abs(Integrate(1, quarter_disk(maxh=h)) / exact - 1)
    straight = abs(Integrate(1, quarter_disk(maxh=0.1, curve=0)) / exact - 1)
    assert straight > 1e-3
    assert err[0.1] < 1e-6
    assert err[0.2] / err[0.1] > 10  # h^4: 16


def test_quarter_disk_scaled_and_boundary_layer():
    R = 2.0
    m = quarter_disk(radius=R, maxh=0.4, boundary_maxh=0.05)
    assert Integrate(1, m) == pytest.approx(math.pi * R**2 / 4, rel=1e-6)
    assert bnd_measure(m, "outer") == pytest.approx(math.pi * R / 2, rel=1e-6)
    assert m.ne > quarter_disk(radius=R, maxh=0.4).ne


# --------------------------------------------------------------------------- cylinder
def test_cylinder_section():
    R, H2 = 0.8, 1.6
    m = cylinder_section(radius=R, half_length=H2, maxh=0.2)
    assert m.dim == 2
    assert boundary_names(m) == {"axis", "midplane", "side", "end"}
    assert Integrate(1, m) == pytest.approx(R * H2, rel=1e-10)
    assert Integrate(2 * math.pi * x, m) == pytest.approx(math.pi * R**2 * H2, rel=1e-10)
    assert bnd_measure(m, "axis") == pytest.approx(H2, rel=1e-12)
    assert bnd_measure(m, "side") == pytest.approx(H2, rel=1e-12)
    assert bnd_measure(m, "midplane") == pytest.approx(R, rel=1e-12)
    assert bnd_measure(m, "end") == pytest.approx(R, rel=1e-12)
    assert Integrate(x, m, definedon=m.Boundaries("side")) == pytest.approx(R * H2, rel=1e-12)
    assert Integrate(y, m, definedon=m.Boundaries("end")) == pytest.approx(H2 * R, rel=1e-12)
    fine = cylinder_section(radius=R, half_length=H2, maxh=0.2, boundary_maxh=0.05)
    assert fine.ne > m.ne


def test_cylinder_eighth():
    R, H2 = 1.0, 2.0
    m = cylinder_eighth(radius=R, half_length=H2, maxh=0.25)
    assert m.dim == 3
    assert boundary_names(m) == {"x0", "y0", "z0", "side", "end"}
    vol = Integrate(1, m)
    assert abs(vol / (math.pi * R**2 * H2 / 4) - 1) < 5e-5
    assert bnd_measure(m, "side") == pytest.approx(math.pi * R / 2 * H2, rel=5e-5)
    assert bnd_measure(m, "end") == pytest.approx(math.pi * R**2 / 4, rel=5e-5)
    assert bnd_measure(m, "z0") == pytest.approx(math.pi * R**2 / 4, rel=5e-5)
    assert bnd_measure(m, "x0") == pytest.approx(R * H2, rel=1e-10)
    assert bnd_measure(m, "y0") == pytest.approx(R * H2, rel=1e-10)
    straight = Integrate(1, cylinder_eighth(radius=R, half_length=H2, maxh=0.25, curve=0))
    assert abs(straight / (math.pi * R**2 * H2 / 4) - 1) > 1e-3


def test_revolve_section():
    """The (r, z) section with boundary layers, revolved: every element type the axis makes,
    the exact volume to O(Δθ⁴) through the order-2 deformation (chords alone: O(Δθ²)),
    outward normals (∫ X·n dS = 3 V), and the vertices left where the section put them."""
    R, H2 = 1.0, 2.0
    sec = cylinder_section(radius=R, half_length=H2, maxh=0.5, boundary_layer=[0.05, 0.1])
    exact = math.pi * R**2 * H2 / 4
    errors = {}
    for sectors in (2, 4):
        m = revolve_section(sec, sectors)
        assert boundary_names(m) == {"x0", "y0", "z0", "side", "end"}
        kinds = {el.type for el in m.Elements(VOL)}
        assert {ET.HEX, ET.PRISM} <= kinds and kinds <= {ET.HEX, ET.PRISM, ET.PYRAMID, ET.TET}
        vol = Integrate(1, m, order=8)
        errors[sectors] = abs(vol / exact - 1)
        X = CoefficientFunction((x, y, z))
        flux = Integrate(X * specialcf.normal(3), m, BND, order=8)
        assert flux == pytest.approx(3 * vol, rel=1e-9)
        assert bnd_measure(m, "x0") == pytest.approx(R * H2, rel=1e-10)   # planes stay flat
        assert bnd_measure(m, "y0") == pytest.approx(R * H2, rel=1e-10)
        assert Integrate(x, m, BND, definedon=m.Boundaries("x0")) == pytest.approx(0, abs=1e-12)
        side = bnd_measure(m, "side")
        assert side == pytest.approx(math.pi * R / 2 * H2, rel=2 * errors[sectors] + 1e-6)
        assert m.nv == sec.nv + sectors * sum(1 for v in sec.vertices if v.point[0] > 1e-9)
        for v in m.vertices:                # on their circles
            px, py, pz = v.point
            assert math.hypot(px, py) <= R * (1 + 1e-12)
    assert errors[2] < 1e-3 and errors[4] < 1e-4
    assert errors[2] / errors[4] > 12                      # fourth order: 16
    chords = Integrate(1, revolve_section(sec, 2, curve=False))
    assert chords == pytest.approx(exact * math.sin(math.pi / 4) / (math.pi / 4), rel=1e-9)
    with pytest.raises(ValueError, match="2D"):
        revolve_section(cylinder_eighth(radius=R, half_length=H2, maxh=1.0))
    with pytest.raises(ValueError, match="sectors"):
        revolve_section(sec, 0)


# --------------------------------------------------------------------------- beam
def test_beam3d_half():
    W, D, L = 1.0, 1.0, 10.0
    m = beam3d(width=W, depth=D, length=L, maxh=0.5, half=True)
    assert boundary_names(m) == {"bottom", "top", "left", "right", "xfree", "xsym"}
    assert {"support", "tip"} <= boundary_names(m, codim=2)
    assert Integrate(1, m) == pytest.approx(W * D / 2 * L, rel=1e-10)
    assert bnd_measure(m, "right") == pytest.approx(D / 2 * L, rel=1e-10)
    assert bnd_measure(m, "xsym") == pytest.approx(W * L, rel=1e-10)
    assert bnd_measure(m, "bottom") == pytest.approx(W * D / 2, rel=1e-10)
    # xsym is the plane X = depth/2, right the face Y = width
    assert Integrate(x, m, definedon=m.Boundaries("xsym")) == pytest.approx(D / 2 * W * L, rel=1e-10)
    assert Integrate(x, m, definedon=m.Boundaries("xfree")) == pytest.approx(0.0, abs=1e-12)
    assert Integrate(y, m, definedon=m.Boundaries("right")) == pytest.approx(W * D / 2 * L, rel=1e-10)
    assert bbnd_measure(m, "support") == pytest.approx(D / 2, rel=1e-10)
    assert bbnd_measure(m, "tip") == pytest.approx(D / 2, rel=1e-10)
    # the support edge is usable as a Dirichlet line
    fes = H1(m, order=2, dirichlet_bbnd="support")
    n_fixed = fes.ndof - sum(fes.FreeDofs())
    assert n_fixed >= 2


def test_beam3d_full_and_refined():
    m = beam3d(width=1.0, depth=1.0, length=4.0, maxh=0.5, half=False)
    assert boundary_names(m) == {"bottom", "top", "left", "right", "front", "back"}
    assert Integrate(1, m) == pytest.approx(4.0, rel=1e-10)
    assert bbnd_measure(m, "support") == pytest.approx(1.0, rel=1e-10)
    coarse = beam3d(length=4.0, maxh=0.5)
    fine = beam3d(length=4.0, maxh=0.5, boundary_maxh=0.2)
    assert fine.ne > coarse.ne
    assert Integrate(1, fine) == pytest.approx(2.0, rel=1e-10)


def test_beam_section():
    W, L = 1.0, 10.0
    m = beam_section(width=W, length=L, maxh=0.5)
    assert m.dim == 2
    assert boundary_names(m) == {"left", "right", "bottom", "top"}
    assert boundary_names(m, codim=2) == {"support", "tip"}
    assert Integrate(1, m) == pytest.approx(W * L, rel=1e-10)
    assert bnd_measure(m, "left") == pytest.approx(L, rel=1e-12)
    assert bnd_measure(m, "right") == pytest.approx(L, rel=1e-12)
    assert bnd_measure(m, "bottom") == pytest.approx(W, rel=1e-12)
    assert bnd_measure(m, "top") == pytest.approx(W, rel=1e-12)
    assert Integrate(x, m, definedon=m.Boundaries("right")) == pytest.approx(W * L, rel=1e-12)
    assert Integrate(y, m, definedon=m.Boundaries("top")) == pytest.approx(L * W, rel=1e-12)
    # the support is one point, at (0, 0); the tip one point, at (0, L)
    assert bbnd_measure(m, "support") == pytest.approx(1.0)
    assert Integrate(x * x + y * y, m, definedon=m.BBoundaries("support")) == pytest.approx(0.0, abs=1e-14)
    assert Integrate((y - L) ** 2 + x * x, m, definedon=m.BBoundaries("tip")) == pytest.approx(0.0, abs=1e-12)
    fes = H1(m, order=1, dirichlet_bbnd="support")
    assert fes.ndof - sum(fes.FreeDofs()) == 1
    fine = beam_section(width=W, length=L, maxh=0.5, boundary_maxh=0.1)
    assert fine.ne > m.ne


# --------------------------------------------------------------------------- helpers
def test_require_boundaries():
    m = beam_section(maxh=1.0)
    require_boundaries(m, ["left", "right"])
    require_boundaries(m, "top")
    require_boundaries(m, ["support"], codim=2)
    with pytest.raises(ValueError, match=r"mesh has no boundary named 'foo'; its boundaries are "
                                         r"\['bottom', 'left', 'right', 'top'\]"):
        require_boundaries(m, ["left", "foo"])
    with pytest.raises(ValueError, match="no codim-2 boundary named 'axis'"):
        require_boundaries(m, "axis", codim=2)


def test_bad_arguments():
    with pytest.raises(ValueError):
        quarter_disk(radius=-1.0)
    with pytest.raises(ValueError):
        column(maxh=0.0)
