"""Benchmark 1 (issue 5): the axon scene at the ``fast`` preset.

docs/theory.md §8 numbers (λ0 = 2.0003, λ∞ = 2.6973, nominal Na+ 50.1 → 82.4 mM,
Cl− 351.3 → 706.5 mM), the overshoot of paper Fig. 4, the FEM against the radial FD reference and the 1D
radial FEM against the 2D disk.  Tolerances come from benchmarks/axon.md (measured there).
"""
import subprocess
import sys

import numpy as np
import pytest
from conftest import read_run

from ngsgel import solve_equilibrium
from ngsgel.scenes import axon as ax

SCENE = ax.SCENE
# fd_fem_max_rel_diff, benchmarks/axon.md: fast preset (mesh M1, rtol 3e-3) 1.30e-3, M1 at
# rtol 1e-3 1.17e-3, paper preset 8.4e-4, finer meshes down to 2.2e-4; the unlayered meshes
# (first-step error) 1.9e-3 … 6.1e-3.  2.5e-3 is ~2× the fast value (room for round-off in
# the adaptive step selection on other platforms), fails the unlayered fast-size mesh
# (6.1e-3) and is half the 0.5 % target.
FD_FEM_TOL_FAST = 2.5e-3
# radial 1D FEM vs 2D FEM at the same times, fast preset: measured 1.0e-3 (each is within
# 1.3e-3 resp. 6e-4 of the FD; their difference is the 2D mesh error of M1 at t ≈ 3–50).
RADIAL_2D_TOL_FAST = 2.5e-3


@pytest.fixture(scope="module")
def fast(tmp_path_factory):
    """`ngsgel run axon --preset fast` as a user types it (2D disk + FD reference)."""
    out = tmp_path_factory.mktemp("axon_fast")
    r = subprocess.run([sys.executable, "-m", "ngsgel", "run", "axon", "--preset", "fast",
                        "--no-vtk", "--quiet", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=out)
    assert r.returncode == 0, r.stderr
    return read_run(out)


@pytest.fixture(scope="module")
def radial_runs(fast):
    """The 1D radial FEM (fast preset), landing on the 2D run's times; with and without
    cross-diffusion."""
    _, series, _ = fast
    p = SCENE.resolve("fast", {"model": "radial"})
    return {cross: SCENE.simulate(dict(p, cross_diffusion=cross),
                                  land_at=series["t"] if cross else None)
            for cross in (True, False)}


def _equilibria():
    model = ax.axon_model()
    before, after = ax.axon_baths()
    return (model, solve_equilibrium(model, before, "plane_strain"),
            solve_equilibrium(model, after, "plane_strain"))


@pytest.mark.slow
def test_series_columns_and_status(fast):
    summary, series, columns = fast
    assert columns[:5] == ["t", "stretch", "C_Na_center", "C_K_center", "C_Cl_center"]
    assert summary["status"] == "finished"
    assert series["t"][0] == 0.0 and np.all(np.diff(series["t"]) > 0)
    assert series["t"][1] == pytest.approx(1e-6, rel=1e-12)           # dt0 = 1e-6
    assert summary["settings"]["model"] == "2d" and summary["kinematics"] == "plane_strain"


@pytest.mark.slow
def test_initial_and_final_stretch(fast):
    summary, series, _ = fast
    _, eq0, eq1 = _equilibria()
    lam = series["stretch"]
    assert abs(lam[0] - 2.0003) < 1e-4 and abs(lam[-1] - 2.6973) < 1e-4
    assert lam[0] == pytest.approx(eq0.free_stretch, abs=1e-10)      # csv: 12 digits
    # ran until equilibrium: within `settle` (1e-5) of λ∞
    assert abs(lam[-1] - eq1.free_stretch) < summary["settings"]["settle"]
    assert summary["lambda_inf"] == pytest.approx(eq1.free_stretch, rel=1e-14)


@pytest.mark.slow
def test_nominal_concentrations_start_and_end(fast):
    _, series, _ = fast
    model, eq0, eq1 = _equilibria()
    n0, n1 = eq0.nominal_mM(model), eq1.nominal_mM(model)
    for n in ("Na", "K", "Cl"):
        c = series[f"C_{n}_center"]
        assert c[0] == pytest.approx(n0[n], rel=1e-4)
        assert c[-1] == pytest.approx(n1[n], rel=1e-4)
    for n, a, b in (("Na", 50.1, 82.4), ("Cl", 351.3, 706.5)):       # docs/theory.md §8
        assert abs(n0[n] - a) < 0.05 and abs(n1[n] - b) < 0.05


@pytest.mark.slow
def test_centre_overshoot_with_cross_diffusion(fast):
    """Paper Fig. 4: Na+ and Cl− at the centre rise above their final values, then relax."""
    summary, series, _ = fast
    t = series["t"]
    for n in ("Na", "Cl"):
        c = series[f"C_{n}_center"]
        peak, final = summary[f"C_{n}_center_peak"], summary[f"C_{n}_center_final"]
        assert peak > 1.015 * final and c.max() > 1.015 * c[-1]
        assert 100.0 < summary[f"C_{n}_center_t_peak"] < 400.0
        # the FD reference has the same peak (converged FD: Na 83.93, Cl 723.2 at t ≈ 205)
        assert peak == pytest.approx(summary["fig4"]["cross"]["fd"][f"C_{n}_center_peak"],
                                     rel=5e-3)
        assert t[np.argmax(c)] < t[-1]


@pytest.mark.slow
def test_fem_matches_fd_reference(fast):
    summary, series, _ = fast
    rel = np.abs(series["stretch"] - series["stretch_fd"]) / series["stretch_fd"]
    assert summary["fd_fem_max_rel_diff"] == pytest.approx(rel.max(), rel=1e-6)
    assert summary["fd_fem_max_rel_diff"] < FD_FEM_TOL_FAST
    assert abs(series["stretch_fd"][0] - series["stretch"][0]) < 1e-10
    assert abs(series["stretch_fd"][-1] - summary["lambda_inf"]) < 1e-4


@pytest.mark.slow
def test_radial_fem_agrees_with_2d(fast, radial_runs):
    summary, series, _ = fast
    sim = radial_runs[True]
    assert sim.forms.kin.name == "radial" and sim.mesh.dim == 1
    t, lam = sim.series("t"), sim.series("stretch")
    idx = np.searchsorted(t, series["t"])
    assert np.allclose(t[idx], series["t"], rtol=1e-12, atol=0)       # landed on every time
    rel = np.abs(lam[idx] - series["stretch"]) / series["stretch"]
    assert rel.max() < RADIAL_2D_TOL_FAST
    assert abs(lam[0] - 2.0003) < 1e-4 and abs(lam[-1] - 2.6973) < 1e-4
    for n in ("Na", "Cl"):
        assert sim.series(f"C_{n}_center").max() == pytest.approx(
            summary[f"C_{n}_center_peak"], rel=3e-3)


@pytest.mark.slow
def test_no_cross_diffusion_dips_instead_of_overshooting(radial_runs):
    """Without the solvent–ion drag the centre loses ions first (dip, converged FD: Na 48.29 mM
    at t ≈ 36) and then fills monotonically: no overshoot."""
    sim = radial_runs[False]
    model, _, eq1 = _equilibria()
    fin = eq1.nominal_mM(model)
    t = sim.series("t")
    for n, dip in (("Na", 48.29), ("Cl", 331.24)):
        c = sim.series(f"C_{n}_center")
        assert c.max() < fin[n] * (1 + 1e-4)
        assert c[-1] == pytest.approx(fin[n], rel=1e-4)
        tm, cm = ax.extremum(t, c, "min")
        assert cm == pytest.approx(dip, rel=2e-3) and 20.0 < tm < 60.0
