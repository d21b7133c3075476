"""Benchmark 4 (issue 7): the beam scene at the ``fast`` preset (plane strain).

Converged numbers (benchmarks/beam.md, beam_d1e-2.md; plane strain, the paper preset ny 80 /
grading 1000 / nz 5 and finer): d = 1e-3 at 0.2 M → 0.24 M: u2_min = −0.58 W at t ≈ 110,
u2_max = +6.7 W at t ≈ 4.5e3.  The fast preset (12 × 2 cells) is 13 % (min) and 4 % (max) off them; the
tolerances below are ~2× those errors.  Without cross-diffusion the model bends right, then
LEFT (u2_min ≈ −10.5 W at t ≈ 1e4, converged), unlike the paper's prose: the ions lag the
solvent, the gel overshoots its shrinkage and re-swells from the permeable face.
"""
import subprocess
import sys

import numpy as np
import pytest
from conftest import read_run

from ngsgel import solve_equilibrium
from ngsgel.inputs import salt_bath, table1_model
from ngsgel.geometries import beam_section, beam_section_structured, beam3d_structured
from ngsgel.scenes import beam as bm

SCENE = bm.SCENE
U2_MIN, U2_MAX = -0.58, 6.7          # converged plane strain, d = 1e-3, 200 mM (beam.md)


@pytest.fixture(scope="module")
def fast(tmp_path_factory):
    """`ngsgel run beam --preset fast` as a user types it (d = 1e-3, 0.2 M → 0.24 M)."""
    out = tmp_path_factory.mktemp("beam_fast")
    r = subprocess.run([sys.executable, "-m", "ngsgel", "run", "beam", "--preset", "fast",
                        "--set", "n_vtk=3", "--quiet", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=out)
    assert r.returncode == 0, r.stderr
    return out, read_run(out)


def _run(**over):
    p = SCENE.resolve("fast", dict(over, n_vtk=0))
    sim = SCENE.simulate(p)
    t, u = sim.series("t"), sim.series("u2_over_W")
    return sim, t, u, SCENE.numbers(t, u, p["sign_floor"])


@pytest.mark.slow
def test_left_then_right_then_straight(fast):
    out, (summary, series, columns) = fast
    assert columns[:2] == ["t", "u2_over_W"]
    assert summary["status"] == "finished" and summary["settled"]
    t, u = series["t"], series["u2_over_W"]
    assert t[0] == 0.0 and abs(u[0]) < 1e-12 and np.all(np.diff(t) > 0)
    assert summary["signs"] == "-+"
    assert summary["u2_min"] == pytest.approx(U2_MIN, rel=0.25)
    assert summary["u2_max"] == pytest.approx(U2_MAX, rel=0.1)
    assert 50 < summary["t_u2_min"] < 250 and 2e3 < summary["t_u2_max"] < 8e3
    assert summary["t_u2_min"] < summary["t_u2_max"]
    assert abs(u[-1]) < 1e-4 and abs(u[-2]) < 1e-4                     # straight again
    # ... because the gel reached the new equilibrium everywhere
    eq1 = solve_equilibrium(table1_model(1e-3), salt_bath(240.0), "plane_strain")
    assert series["volume"][-1] / 10.0 == pytest.approx(eq1.J, rel=1e-4)
    assert summary["J_final_equilibrium"] == pytest.approx(eq1.J, rel=1e-12)
    for f in ("deformed.png", "u2.png", "vtk/beam.pvd"):
        assert (out / f).is_file()


@pytest.mark.slow
def test_without_cross_diffusion_right_first_and_large():
    """No solvent-ion drag: the solvent leaves first, the right side shrinks: right.  Then the
    whole gel has over-shrunk and re-swells from the permeable face: left (the model
    disagrees with the paper's prose there; converged in benchmarks/beam.md)."""
    sim, t, u, n = _run(cross_diffusion=False)
    assert n["signs"] == "+-"
    assert u[1] > 0 and n["t_u2_max"] < n["t_u2_min"]
    assert n["u2_max"] > 10.0 and n["u2_min"] < -8.0        # converged: +14.0, −10.5
    assert abs(u[-1]) < 1e-4


@pytest.mark.parametrize("over", [{"d": 1e-1}, {"c_ion": 20.0}])
def test_fast_ions_or_low_salt_bend_right_only(over):
    """Paper Fig. 12a (d = 1e-1) and 12b (20 mM): only right, then straight."""
    sim, t, u, n = _run(**over)
    assert n["signs"] == "+"
    assert u.min() > -1.5e-3 and n["u2_max"] > 3.0
    assert abs(u[-1]) < 1e-4


def test_sign_sequence():
    t = np.linspace(0, 1, 201)
    assert bm.sign_sequence(-np.sin(2 * np.pi * t) * np.exp(-t), 1e-3) == "-+"
    assert bm.sign_sequence(np.sin(np.pi * t), 1e-3) == "+"
    bump = np.where(t < 0.1, 5e-4 * np.sin(10 * np.pi * t), -np.sin(np.pi * (t - 0.1) / 0.9))
    assert bm.sign_sequence(bump, 1e-3) == "-"              # a bump below the floor
    assert bm.sign_sequence(bump, 1e-4) == "+-"
    assert bm.sign_sequence(np.zeros(5), 1e-3) == ""


def test_settings_are_checked():
    with pytest.raises(ValueError, match="setting model must be one of"):
        SCENE.resolve("fast", {"model": "2d"})
    with pytest.raises(ValueError, match=r"setting d = 0.0 is outside the allowed range"):
        SCENE.resolve("fast", {"d": "0"})
    with pytest.raises(ValueError, match="scene 'beam' has no setting 'width'"):
        SCENE.resolve("fast", {"width": "2"})
    p = SCENE.resolve(None, {"d": "1e-2", "model": "3d"})
    assert p["d"] == 1e-2 and p["preset"] == "paper" and p["ratio"] == 1.2


def test_structured_meshes():
    from ngsolve import Integrate, x, y, z, CF
    m = beam_section_structured(1.0, 10.0, ny=8, nz=3, grading=100.0)
    assert set(m.GetBoundaries()) == {"left", "right", "bottom", "top"}
    assert set(m.GetBBoundaries()) == {"support", "tip"}
    assert Integrate(1, m) == pytest.approx(10.0, rel=1e-12)
    assert Integrate(y, m, definedon=m.BBoundaries("tip")) == pytest.approx(10.0)
    xs = sorted({v.point[0] for v in m.vertices})
    assert (xs[1] - xs[0]) / (xs[-1] - xs[-2]) == pytest.approx(100.0, rel=1e-9)
    m3 = beam3d_structured(1.0, 1.0, 10.0, nx=2, ny=4, nz=3)
    assert set(m3.GetBoundaries()) == {"left", "right", "bottom", "top", "xsym", "xfree"}
    assert Integrate(1, m3) == pytest.approx(5.0, rel=1e-12)
    assert Integrate(x, m3, definedon=m3.Boundaries("xsym")) == pytest.approx(0.0, abs=1e-12)
    assert Integrate(y, m3, definedon=m3.Boundaries("right")) == pytest.approx(5.0, rel=1e-12)
    for name, zz in (("support", 0.0), ("tip", 10.0)):      # the edge Y = 0, Z = zz, once
        assert Integrate(1, m3, definedon=m3.BBoundaries(name)) == pytest.approx(0.5, rel=1e-12)
        assert Integrate(CF((y, z - zz)) ** 2, m3, definedon=m3.BBoundaries(name)) < 1e-20
    # netgen stacks boundary layers: thicknesses, not depths
    ml = beam_section(maxh=0.5, boundary_layer=[0.01, 0.02, 0.03])
    assert {round(v.point[0], 9) for v in ml.vertices} >= {0.94, 0.97, 0.99, 1.0}


def test_3d_holds_the_initial_equilibrium():
    """3D half beam, no bath change: the homogeneous swollen state stays (u2 = 0, J = 31.62,
    docs/theory.md §8) — the support edge and the symmetry plane X = 0 do not fight free
    swelling. A fight would bend the beam by ~ the swelling strain (u2 ~ 1e-2 W or more);
    what u2 shows is round-off: at Δt ~ 1e-6 the ion modes are nearly singular and Newton
    turns residual round-off (~1e-17 in the mass rows) into μ updates of 1e-9 to 2e-8, below
    its tolerance (1e-9) in the displacement they bend."""
    p = SCENE.resolve("fast", {"model": "3d", "ratio": 1.0, "ny": 4, "nz": 2, "n_vtk": 0,
                               "t_end": 1e-2})
    sim = SCENE.simulate(p)
    u = sim.series("u2_over_W")
    assert np.abs(u).max() < 1e-9
    J0 = sim.summary["initial_J"]                            # the homogeneous initial state
    assert J0 == pytest.approx(31.63, rel=1e-3)              # docs/theory.md §8: J(200 mM)
    assert sim.series("volume")[-1] / 5.0 == pytest.approx(J0, rel=1e-10)
