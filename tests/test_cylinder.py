"""Benchmark 2 (issue 6): the cylinder under cyclic ionic strength, coarse settings.

What is exact for any mesh is checked tightly (initial volume = J(50 mM); the long-time
limits = the equilibrium solver; conservation; the grand potential never rises within a
bath); the kinetics are checked for what Fig. 6 shows (the corner leads the core) and for
the axisymmetric/3D agreement on the same coarse section.  Mesh and tolerance convergence
of the default presets: benchmarks/cylinder.md.
"""
import subprocess
import sys

import numpy as np
import pytest
from conftest import read_run

from ngsgel import solve_equilibrium, salt_bath
from ngsgel.scenes import cylinder as cy

SCENE = cy.SCENE
# a very coarse section (42 elements, 3 boundary layers): seconds per run
COARSE = {"maxh": 1.2, "boundary_maxh": 0.6, "layers": 3, "layer0": 0.004, "layer_growth": 4.0,
          "maxh_3d": 1.2, "boundary_maxh_3d": 0.6}


def max_rel_diff_3d(axi, full):
    """``max_rel_diff_3d_vs_axisymmetric`` of ``Cylinder.compare``: max |V − V_axi| / V_axi
    of V/V_dry on the 3d run's steps (V_axi interpolated in t_h)."""
    th, V = full.series("t_h"), full.series("volume_ratio")
    Va = np.interp(th, axi.series("t_h"), axi.series("volume_ratio"))
    return float(np.max(np.abs(V - Va) / Va))


@pytest.fixture(scope="module")
def fast(tmp_path_factory):
    """`ngsgel run cylinder --preset fast` as a user types it."""
    out = tmp_path_factory.mktemp("cylinder_fast")
    r = subprocess.run([sys.executable, "-m", "ngsgel", "run", "cylinder", "--preset", "fast",
                        "--quiet", "--out", str(out)], capture_output=True, text=True,
                       timeout=600, cwd=out)
    assert r.returncode == 0, r.stderr
    summary, series, _ = read_run(out)
    return out, summary, series


@pytest.fixture(scope="module")
def equilibria():
    model = SCENE.model(SCENE.resolve())
    return (solve_equilibrium(model, salt_bath(50.0)).J,
            solve_equilibrium(model, salt_bath(200.0)).J)


@pytest.mark.slow
def test_outputs_and_columns(fast):
    out, summary, s = fast
    for name in ("series.csv", "summary.json", "fig6.png", "fig6.csv", "fig7.png",
                 "equilibrium.png", "equilibrium.csv", "vtk/cylinder_axisymmetric.pvd"):
        assert (out / name).exists(), name
    for col in ("t_h", "volume_ratio", "volume_ratio_prepared"):
        assert col in s
    np.testing.assert_allclose(s["volume_ratio_prepared"] * cy.J_PREPARED, s["volume_ratio"],
                               rtol=1e-10)
    # series.csv holds 12 significant digits
    np.testing.assert_allclose(s["t_h"], s["t"] * summary["time_scale_s"] / 3600.0, rtol=1e-10)
    assert summary["status"] == "finished"


@pytest.mark.slow
def test_initial_volume_is_J_at_50mM(fast, equilibria):
    _, summary, s = fast
    J_low, _ = equilibria
    assert abs(J_low - 48.8636) < 5e-5          # docs/theory.md §8 / Table 1: 48.86
    assert s["volume_ratio"][0] == pytest.approx(J_low, rel=1e-9)


@pytest.mark.slow
def test_shrinks_in_high_salt_and_swells_back(fast, equilibria):
    _, summary, s = fast
    J_low, J_high = equilibria
    end_high, end_low = summary["segment_end_volume_ratio"]
    assert J_high < end_high < J_low - 1.0       # on its way, not there after 6 h
    assert end_high < end_low < J_low
    # back in 0.05 M the gel first goes on shrinking (measured: minimum 42.73 at 7.13 h,
    # 1.1 h after the transfer): the ions leave first and drag solvent out with them
    i = int(np.argmin(s["volume_ratio"]))
    assert 6.0 < s["t_h"][i] < 9.0
    assert s["volume_ratio"][i] < end_high - 0.2


@pytest.mark.slow
def test_conservation_and_dissipation(fast):
    _, _, s = fast
    for k in ("solvent", "Na", "Cl"):
        a, q = s[f"amount_{k}"], s[f"inflow_{k}"]
        assert np.max(np.abs(a - a[0] - q)) < 1e-8 * np.max(np.abs(a)), k
    th, G = s["t_h"], s["grand_potential"]
    high = th <= 6.0                             # one bath: G never increases
    assert np.all(np.diff(G[high]) <= 1e-10 * np.abs(G).max())
    low = th >= 6.0
    assert np.all(np.diff(G[low][1:]) <= 1e-10 * np.abs(G).max())


@pytest.mark.slow
def test_corner_leads_the_core_on_shrinking(fast):
    _, summary, _ = fast
    lead = summary["corner_lead"]["shrinking"]
    assert lead["t_h"] == 3.97
    assert lead["corner_leads"]
    assert lead["dJ_corner"] < -10.0 and lead["dJ_centre"] > 0.0    # measured −16.6, +8.2


@pytest.mark.slow
def test_long_time_limits_equal_the_equilibrium_solver(equilibria):
    """One long bath each way: the end states are the homogeneous equilibria to 1e-3."""
    J_low, J_high = equilibria
    p = SCENE.resolve("paper", dict(COARSE, cycles=1, hours_high=5000.0, hours_low=5000.0))
    sim = SCENE.simulate(p, snapshots=False)
    s = SCENE.numbers(sim, p)
    end_high, end_low = s["segment_end_volume_ratio"]
    assert end_high == pytest.approx(J_high, rel=1e-3)
    assert end_low == pytest.approx(J_low, rel=1e-3)
    assert abs(J_high - 31.62) < 0.01           # Table 1 (docs/theory.md §8 writes 31.63)


@pytest.mark.slow
def test_axisymmetric_and_3d_agree_on_the_same_coarse_section(tmp_path):
    """The 3D 1/8 model on the coarse section revolved in 2 sectors against the axisymmetric
    section itself, 2 h at 0.2 M and 1 h back at 0.05 M: measured 2.7e-4 apart (the
    default meshes over two cycles: 1.4e-4, benchmarks/cylinder_3d.md), so what is left is
    the θ discretisation and the 3D kinematics, not the section."""
    p = SCENE.resolve("paper", dict(COARSE, cycles=1, hours_high=2.0, hours_low=1.0))
    axi = SCENE.simulate(p, "axisymmetric", snapshots=False)
    full = SCENE.simulate(p, "3d", out=str(tmp_path), vtk=True, snapshots=False)
    diff = max_rel_diff_3d(axi, full)
    # the VTK output (deformed by u) gave the curved geometry back to the mesh
    assert full.mesh.deformation is not None
    R, H2 = SCENE.dry_size(p)
    assert full.dry_volume == pytest.approx(np.pi * R**2 * H2 / 4, rel=2e-3)
    assert len(list((tmp_path / "vtk").glob("*.vtu"))) >= 3
    assert diff < 1e-3
    V = full.series("volume_ratio")
    assert V.min() < V[0] - 3.0                 # it did shrink
    assert axi.series("volume_ratio")[0] == pytest.approx(V[0], rel=1e-8)


@pytest.mark.slow
def test_tetrahedral_3d_mesh_agrees_early():
    """netgen's tetrahedra with prism layers (``mesh_3d=tetrahedral``) against the section
    with the same surface resolution, 72 s at 0.2 M and 72 s back at 0.05 M: measured
    5.7e-4 apart (this mesh's error grows later: 6.0e-2 on the default tetrahedral mesh over
    24 h, benchmarks/cylinder.md E)."""
    p = SCENE.resolve("paper", dict(COARSE, cycles=1, hours_high=0.02, hours_low=0.02,
                                    layers=2, layers_3d=2, mesh_3d="tetrahedral"))
    axi = SCENE.simulate(p, "axisymmetric", snapshots=False)
    full = SCENE.simulate(p, "3d", snapshots=False)
    diff = max_rel_diff_3d(axi, full)
    assert diff < 2e-3
    assert full.series("volume_ratio")[-1] < full.series("volume_ratio")[0] - 0.1


@pytest.mark.slow
def test_chord_iterations_give_the_newton_solution_with_fewer_factorisations():
    """``jacobian=reuse`` (the scene's default) and ``keep`` against Newton (``fresh``) on
    the coarse section, 2 h + 1 h: the same accepted steps, V/V_dry equal to the Newton
    tolerance, and conservation as tight; measured: 302 factorisations with Newton, 118 with
    reuse."""
    assert SCENE.resolve("paper")["jacobian"] == "reuse"
    sims = {}
    for jac in ("fresh", "reuse", "keep"):
        p = SCENE.resolve("paper", dict(COARSE, cycles=1, hours_high=2.0, hours_low=1.0,
                                        jacobian=jac))
        sims[jac] = SCENE.simulate(p, "axisymmetric", snapshots=False)
    fresh = sims["fresh"]
    for chord in (sims["reuse"], sims["keep"]):
        assert chord.stats.accepted == fresh.stats.accepted
        np.testing.assert_allclose(chord.series("volume_ratio"), fresh.series("volume_ratio"),
                                   rtol=1e-7)
        assert chord.factorizations < 0.6 * fresh.factorizations
        for k in ("solvent", "Na", "Cl"):
            a, q = chord.series(f"amount_{k}"), chord.series(f"inflow_{k}")
            assert np.max(np.abs(a - a[0] - q)) < 1e-8 * np.max(np.abs(a)), k
    assert sims["keep"].factorizations < sims["reuse"].factorizations
    with pytest.raises(ValueError, match="jacobian"):
        SCENE.resolve("paper", {"jacobian": "sometimes"})
    from ngsgel.solvers import NewtonSolver
    with pytest.raises(ValueError, match="jacobian must be 'fresh'"):
        NewtonSolver(jacobian="sometimes")


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="model"):
        SCENE.resolve("paper", {"model": "2d"})
    with pytest.raises(ValueError, match="layer_growth"):
        SCENE.resolve("paper", {"layer_growth": "0.5"})
    with pytest.raises(ValueError, match="no setting"):
        SCENE.resolve("paper", {"radius": "3"})
