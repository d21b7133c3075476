"""Benchmark 3 (1D constrained swelling, issue 4): fast checks of the scene.

Higher-resolution numbers (paper preset, phase diagram, convergence, 3D column) are in
benchmarks/constrained.md, produced by benchmarks/constrained.py.
"""
import numpy as np
import pytest

from ngsgel.equilibrium import solve_equilibrium
from ngsgel.inputs import salt_bath, table1_model
from ngsgel.kinematics import Confined1D
from ngsgel.scenes.constrained import SCENE, Decided, phase_point


def fast(**over):
    return SCENE.resolve("fast", over)


@pytest.fixture(scope="module")
def run_200():
    """Fast preset, 200 mM → 600 mM, d = 1e-2, with cross-diffusion, run to equilibrium."""
    sim, u_inf, lz0 = SCENE.simulate(fast())
    return sim, u_inf, lz0


# --- point 2: homogeneous states ---------------------------------------------------------
@pytest.mark.parametrize("c_mM, lz0", [(10.0, 6.850), (100.0, 4.679), (300.0, 4.072)])
def test_lambda_z0_theory(c_mM, lz0):
    """docs/theory.md §8: λz0 of the Table 1 gel at λf = 2 (quoted to 3 decimals)."""
    sim_model = table1_model(1e-2)
    lam = solve_equilibrium(sim_model, salt_bath(c_mM), Confined1D(2.0)).stretches[2]
    assert lam == pytest.approx(lz0, rel=1e-4)
    assert round(lam, 3) == lz0
    # the scene's own λz0 (what it reports in summary.json) is this value
    p = fast(c_ion=c_mM, t_end=1e-6)
    _, _, lz0_scene = SCENE.simulate(p, stop_when=None)
    assert lz0_scene == pytest.approx(lam, rel=1e-14)


def test_u_inf_is_the_equilibrium_change(run_200):
    sim, u_inf, lz0 = run_200
    model = table1_model(1e-2)
    eq0 = solve_equilibrium(model, salt_bath(200.0), Confined1D(2.0))
    eq1 = solve_equilibrium(model, salt_bath(600.0), Confined1D(2.0))
    assert u_inf == pytest.approx(eq1.stretches[2] - eq0.stretches[2], rel=1e-13)
    u = sim.series("u_top")
    assert u[0] == pytest.approx(0.0, abs=1e-13)
    assert abs(u[-1] - u_inf) < 1e-4 * abs(u_inf)          # stopped at equilibrium
    assert sim.t < 1e5


def test_long_time_limit_is_the_equilibrium():
    """Run on past the stop criterion: the FEM state converges to λz∞ of the equilibrium
    solver itself, not just to within the 1e-4 |u∞| stop criterion."""
    sim, u_inf, _ = SCENE.simulate(fast(t_end=1e6), stop_when=None)
    assert abs(sim.series("u_top")[-1] - u_inf) < 1e-6 * abs(u_inf)


# --- nonmonotonic vs monotonic --------------------------------------------------------------
def test_swells_first_at_200mM(run_200):
    """Fig. 9a: at 200 mM and d = 1e-2 the gel first swells (paper preset / reference:
    max u_top = 0.2658 / 0.2665 at t ≈ 900), then shrinks to u∞ < 0."""
    sim, u_inf, _ = run_200
    t, u = sim.series("t"), sim.series("u_top")
    i = int(np.argmax(u))
    assert u[i] == pytest.approx(0.2665, rel=0.01)
    assert 300 < t[i] < 3000
    assert u_inf < 0 and u[-1] < 0


def test_monotonic_at_10mM():
    sim, u_inf, _ = SCENE.simulate(fast(c_ion=10.0))
    u = sim.series("u_top")
    assert u.max() <= 1e-3
    # shrinks through the whole run; the last steps may undershoot u∞ by the time-stepping
    # error (5e-5 |u∞| here, 2e-5 |u∞| at the paper preset: numerical, not physics)
    assert np.all(np.diff(u) <= 1e-4 * abs(u_inf))
    assert u.min() > u_inf - 1e-4 * abs(u_inf)
    assert abs(u[-1] - u_inf) < 1e-4 * abs(u_inf)


# --- point 4: no cross-diffusion ------------------------------------------------------------
@pytest.mark.parametrize("c_mM, d, overshoot", [(184.5457, 0.0631, 2.06), (300.0, 1e-3, 8.385)])
def test_no_cross_diffusion_never_swells_first(c_mM, d, overshoot):
    """Without cross-diffusion the same baths give no swelling (these points swell by 0.016
    and 1.47 with it) but the gel overshoots its final shrinkage by ``overshoot`` |u∞|
    (phase diagram at the paper preset) and re-swells; the diagram's early stop waits for
    the minimum."""
    row = phase_point(fast(), c_mM, d, False, True)
    assert row["max_swell"] <= 1e-3
    assert row["stop"] == "min decided"
    assert row["overshoot"] == pytest.approx(overshoot, rel=0.01)
    assert row["min_u"] < row["u_inf"] < 0


def test_early_stop_keeps_max_swell():
    p = fast(c_ion=300.0, d=0.0631)
    early = phase_point(p, 300.0, 0.0631, True, True)
    full = phase_point(p, 300.0, 0.0631, True, False)
    assert early["stop"] == "max decided" and early["steps"] < full["steps"]
    assert early["max_swell"] == full["max_swell"] and early["nonmonotonic"]


def test_decided_rule_on_synthetic_curves():
    class Fake:
        rows = []
    u_inf = -1.0

    def first_stop(curve, need_min):
        f, rule = Fake(), Decided(need_min)
        f.rows = []
        for k, u in enumerate(curve):
            f.rows.append({"u_top": u})
            if k and rule(f, u_inf):
                return k
        return None
    swell = [0, 0.2, 0.5, 0.3, -0.2, -0.6, -0.9, -1.0]
    assert first_stop(swell, False) == 5            # past the peak, below u∞/2 and falling
    assert first_stop([0, -0.3, -0.6, -0.4], False) == 2
    assert first_stop([0, 0.1, 0.2, 0.3, 0.4], False) is None
    over = [0, -0.5, -1.5, -2.0, -1.8, -1.6, -1.4, -1.2]
    assert first_stop(over, True) == 6              # recovered half of the undershoot
    assert first_stop([0, -0.5, -0.9, -0.99, -0.999], True) is None   # needs equilibrium


# --- point 6: FEM vs the independent reference solver ---------------------------------------
def test_fem_matches_reference_solver(run_200):
    """Fast FEM (30 cells, grading 100, atol_u = 3e-4 |u∞|) against the finite-volume solver
    of ngsgel.reference at 100 cells, rtol 1e-5, at the FEM's own step times.

    Measured (benchmarks/constrained.md): fast FEM vs the converged reference (400 cells,
    rtol 1e-7) 0.72 % of |u∞|, reference at 100 cells / 1e-5 vs converged 0.13 %, this
    difference 0.80 %; tolerance 1 % = the sum of both errors plus 0.15 % margin."""
    from ngsgel.reference import solve_confined1d
    sim, u_inf, _ = run_200
    t, u = sim.series("t"), sim.series("u_top")
    ref = solve_confined1d(table1_model(1e-2), salt_bath(200.0), salt_bath(600.0), n_cells=100,
                           rtol=1e-5, t_out=t, t_end=float(t[-1]))
    assert ref.u_inf == pytest.approx(u_inf, rel=1e-12)
    assert np.max(np.abs(ref.u_top - u)) < 0.01 * abs(u_inf)
    assert u.max() == pytest.approx(ref.max_swell, rel=0.01)


# --- point 5 (cheap version): the 3D column reproduces the 1D reduction ---------------------
def test_3d_structured_column_equals_1d():
    """The extruded hexahedral column (roller walls at λf = 2, permeable top) has the 1D
    solution in its discrete space: the curves agree to the Newton/time tolerances, not
    just to the 0.5 % of the issue (benchmarks/constrained.md: full run)."""
    p = fast(n_cells=8, grading=30.0, t_end=0.3)
    one, u_inf, _ = SCENE.simulate(p, stop_when=None)
    three, _, _ = SCENE.simulate(dict(p, model="3d"), stop_when=None)
    t1, t3 = one.series("t"), three.series("t")
    assert len(t1) == len(t3) and np.allclose(t1, t3, rtol=1e-12)
    assert np.max(np.abs(one.series("u_top") - three.series("u_top"))) < 1e-6 * abs(u_inf)


def test_chord_iterations_give_the_newton_solution_with_fewer_factorisations(run_200):
    """jacobian=reuse (the scene's default) against Newton: the same steps (the Newton
    tolerance is met either way), the swelling peak and the final displacement to 1e-6, in
    fewer than 0.6 of the factorisations."""
    assert SCENE.resolve("fast")["jacobian"] == "reuse"
    chord, u_inf, _ = run_200
    sim, u_inf2, _ = SCENE.simulate(fast(jacobian="fresh"))
    assert chord.stats.accepted == sim.stats.accepted and u_inf2 == u_inf
    u, v = sim.series("u_top"), chord.series("u_top")
    assert v.max() == pytest.approx(u.max(), rel=1e-6)
    assert v[-1] == pytest.approx(u[-1], rel=1e-6)
    assert chord.factorizations < 0.6 * sim.factorizations
    with pytest.raises(ValueError, match=r"setting jacobian must be one of \['fresh', 'reuse', 'keep'\]"):
        fast(jacobian="sometimes")
