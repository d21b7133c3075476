"""After failed steps: the stability check of the state they started from, and the ramp of a
bath jump that the mesh cannot take (issue 23; docs/theory.md §9)."""
import json

import numpy as np
import pytest

from ngsgel import geometries as geo
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.forms import GelForms
from ngsgel.inputs import salt_bath, table1_model
from ngsgel.kinematics import make_kinematics
from ngsgel.protocol import Protocol
from ngsgel.simulation import (CHECKPOINT, RunControl, Simulation, SimulationError,
                               SimulationInterrupted, read_checkpoint)
from ngsgel.solvers import symmetric_spectrum
from ngsgel.stepper import Step
from ngsgel.studies import stress

SECTION = {"left": "fix_x", "bottom": "fix_y", "right": "permeable", "top": "permeable"}
#: CaCl₂ × 17 on the coarsest section (3 cells a side) of a χ = 0.5 gel: a jump no step takes
COLLAPSE = dict(c_ion=545.0, d=1.0, ratio=17.0, chi=0.5, N_Omega=1e-3, C_f_mM=371.0,
                dt0=1e-3, resolution=0.0, pH=7.0, kinematics="plane_strain", ions="CaCl2",
                mobility_law="reference")


def _equilibrated_section(n=4):
    model = table1_model(1.0)
    f = GelForms(geo.square_structured(n, 20.0), model, "plane_strain", SECTION)
    bath = model.bath_state(salt_bath(100.0))
    f.set_homogeneous(solve_equilibrium(model, bath, make_kinematics("plane_strain")))
    f.set_bath(bath.mu)
    for g in (f.gf_old, f.gf_older, f.gf_mob):
        g.vec.data = f.gf.vec
    return f


@pytest.mark.parametrize("dt", [1e-8, 1e2])
def test_the_swollen_equilibrium_is_a_saddle_with_one_negative_mode_per_potential_dof(dt):
    """Min in u, max in μ: the step matrix at the equilibrium has exactly as many negative
    eigenvalues as free μ dofs, at tiny (undrained) and long (drained) steps."""
    f = _equilibrated_section()
    st = Step.make(1, dt, dt)
    f.set_step(st.coefficients, st.extrapolation)
    f.begin_solve()
    values = symmetric_spectrum(f.linearization(f.gf.vec), f._free_idx)
    n_mu = int(np.sum(f._free_idx >= f.X.Range(1).start))
    assert n_mu > 0 and int(np.sum(values < 0)) == n_mu
    assert f.stability(f.gf.vec) == (0, "")


def test_boundary_layer_thickness_is_the_thinnest_cell_at_the_bath():
    """The graded section's cells at the bath are 1 − 0.9607 = 0.0393 wide (3 cells, grading
    20): the thinnest cell touching a permeable face is the corner square."""
    f = _equilibrated_section(n=3)
    nodes = geo.interval_nodes(1.0, 3, 20.0)
    assert f.boundary_layer_thickness() == pytest.approx(nodes[-1] - nodes[-2], rel=1e-12)


@pytest.mark.slow
def test_an_unresolvable_jump_is_ramped_and_the_collapse_passed_with_the_network_viscosity(
        monkeypatch):
    """CaCl₂ × 17 on the coarsest section (3 cells a side) of a χ = 0.5 gel: the jump cannot
    be taken even at Δt = 1e-12 (a boundary layer far thinner than a cell), so it is spread
    over the solvent's diffusion time across the thinnest cell (h²/D1, h = 0.0393 L0). Inside
    the ramp the steps stall at a state with a negative stiffness mode (every accepted state
    of this run has one from the first step on: the bath corner creases as the gel
    collapses). The network's viscosity is engaged there, and the run reaches its
    equilibrium with every check met. With the rescue off, the run stops inside the ramp,
    reported unstable with the mode, as it did before the viscosity."""
    q = COLLAPSE
    caught, run = {}, stress._sample_run

    def spy(q, cap):
        try:
            caught["run"] = run(q, cap)
            return caught["run"]
        except SimulationError as err:
            caught["err"] = err
            raise
    monkeypatch.setattr(stress, "_sample_run", spy)
    nodes = geo.interval_nodes(1.0, 3, 20.0)
    h = nodes[-1] - nodes[-2]
    row = stress.run_case(("collapse", "sample", "kinematics", "plane_strain", q), cap=240.0)
    assert row["outcome"] == "ok", row["message"]
    assert row["eq_volume"] < stress.EQ_TOL and row["conservation"] < stress.CONS_TOL
    summary = caught["run"][0].summary
    (ramp,) = summary["bath_ramps"]
    assert ramp["t"] == 0.0 and ramp["duration"] == pytest.approx(h * h, rel=1e-12)
    (rec,) = summary["stabilizations"]
    assert 0.0 < rec["t"] < h * h and rec["negative_modes"] >= 1 and row["stabilized"] == 1
    # the rescue off: the instability is the run's end
    monkeypatch.setattr(Simulation, "_stabilize", lambda self, t: False)
    row = stress.run_case(("unstable", "sample", "kinematics", "plane_strain", q), cap=120.0)
    assert row["outcome"] == "unstable" and "negative mode" in row["message"]
    err = caught["err"]
    (ramp,) = err.summary["bath_ramps"]
    assert ramp["t"] == 0.0 and ramp["duration"] == pytest.approx(h * h, rel=1e-12)
    assert err.summary["steps_accepted"] > 10 and 0.0 < err.summary["t_reached"] < h * h
    assert err.unstable_modes >= 1 and "MECHANICALLY UNSTABLE" in str(err)
    assert err.summary["stabilizations"] == []


def _collapse_run(out):
    model, before, after = stress._sample_problem(COLLAPSE)
    mesh, kin, bcs, eq_kin = stress._sample_body(COLLAPSE)
    return Simulation(mesh, model, kin, bcs, Protocol.step(before, after), dt0=1e-5,
                      rtol=1e-4, newton_tol=1e-9, equilibrium=eq_kin, out=str(out), name="collapse")


def test_the_ramp_is_in_the_files_and_a_resume_inside_it_equals_the_uninterrupted_run(
        tmp_path):
    """The ramp written to summary.json and the checkpoint is the run's; a run stopped after
    5 steps inside the ramp and resumed gives the series of one that never stopped (without
    the ramp restored, the resumed run would see the whole jump at its next step)."""
    t_end = 1e-4                  # inside the ramp (h² = 1.5e-3), before the instability
    whole = _collapse_run(tmp_path / "whole").run(t_end)
    assert len(whole.bath_ramps) == 1
    with pytest.raises(SimulationInterrupted):
        _collapse_run(tmp_path / "part").run(t_end, control=RunControl(max_steps=5))
    meta, _ = read_checkpoint(tmp_path / "part" / CHECKPOINT)
    summary = json.loads((tmp_path / "part" / "summary.json").read_text())
    assert summary["bath_ramps"] == [whole.bath_ramps[1]]
    assert meta["bath_ramps"] == {"1": whole.bath_ramps[1]}
    resumed = _collapse_run(tmp_path / "part").run(t_end, resume=True)
    assert resumed.bath_ramps == whole.bath_ramps
    a, b = (np.genfromtxt(tmp_path / d / "series.csv", delimiter=",", names=True)
            for d in ("part", "whole"))
    assert a.dtype.names == b.dtype.names and len(a) == len(b) > 5
    for name in a.dtype.names:
        if "wall" not in name and "cpu" not in name:
            np.testing.assert_allclose(a[name], b[name], rtol=1e-12, atol=0.0, err_msg=name)


def test_within_a_ramp_the_grand_potential_is_not_held_to_decrease(tmp_path):
    """While a ramp moves the bath, G(t) under the bath of t may rise (here it does): the
    stepper compares no energies across different baths (no backward-Euler redo for such a
    rise: there were 55 in a 351-step sample case before), and the stress checks count the
    ramp as a change of the bath (``Simulation.bath_changes``)."""
    sim = _collapse_run(tmp_path).run(1e-4)
    (ramp,) = sim.bath_ramps.values()
    assert sim.bath_changes() == [(0.0, ramp["duration"])] and ramp["duration"] > 1e-4
    t, G = sim.series("t"), sim.series("grand_potential")
    rise = np.diff(G) / np.abs(G).max()
    assert rise.max() > 1e-6                       # the bath's ramp raises G
    assert sim.stats.energy_fallbacks == 0
    assert stress._dissipation(t, G, sim.bath_changes()) == 0.0
    assert stress._dissipation(t, G, [(0.0, 0.0)]) == pytest.approx(rise.max(), rel=1e-12)
    assert len(t) > 5


def test_the_stabilising_viscosity_is_the_gradient_of_its_dissipation_potential():
    """``GelForms.set_viscosity``: the step's residual gains η/(β Δt) K_v (u − u_hist), K_v the
    Hessian of ½ |Grad v|² (+ the hoop term), and the matrix η/(β Δt) K_v. A uniform dilation
    rate ε X over one step of the unit section dissipates at η |Grad v|² = 2 η ε² (plane
    strain, area 1); the matrix is the residual's derivative; the stability check sees the
    gel's stiffness alone."""
    f = _equilibrated_section(n=3)
    dt, eta, eps = 0.3, 0.07, 1e-3
    st = Step.make(1, dt, dt)
    f.set_step(st.coefficients, st.extrapolation)
    f.begin_solve()
    stable_before = f.stability(f.gf.vec)
    r0 = f.gf.vec.CreateVector()
    f.residual(f.gf.vec, r0)
    k0 = f.linearization(f.gf.vec).CreateMatrix()     # a copy: the next call overwrites it
    import ngsolve as ng
    dilation = ng.GridFunction(f.X)
    dilation.components[0].Set(ng.CF((eps * dt * ng.x, eps * dt * ng.y)))
    f.gf.vec.data += dilation.vec           # x − x_old = ε Δt X: the rate is ε X
    f.set_viscosity(eta)
    r = f.gf.vec.CreateVector()
    f.residual(f.gf.vec, r)
    assert f.viscous_power == pytest.approx(2 * eta * eps * eps, rel=1e-12)
    f.set_viscosity(0.0)
    r_plain = f.gf.vec.CreateVector()
    f.residual(f.gf.vec, r_plain)
    viscous = (r.FV().NumPy() - r_plain.FV().NumPy())[f._free_idx]
    # the viscous force on the dilation: its work on the rate is the dissipation rate
    rate = dilation.vec.FV().NumPy()[f._free_idx] / dt
    assert float(np.dot(viscous, rate)) == pytest.approx(2 * eta * eps * eps, rel=1e-9)
    mu_rows = f._free_idx >= f.X.Range(1).start
    assert np.all(viscous[mu_rows] == 0.0)
    # the matrix: K + η/Δt K_v, the derivative of the residual in any direction
    f.gf.vec.data -= dilation.vec
    f.set_viscosity(eta)
    k = f.linearization(f.gf.vec)
    rng = np.random.default_rng(3)
    d = f.gf.vec.CreateVector()
    d.FV().NumPy()[:] = 0.0
    d.FV().NumPy()[f._free_idx] = 1e-7 * rng.standard_normal(len(f._free_idx))
    rp, rm = f.gf.vec.CreateVector(), f.gf.vec.CreateVector()
    f.gf.vec.data += d
    f.residual(f.gf.vec, rp)
    f.gf.vec.data -= 2 * d
    f.residual(f.gf.vec, rm)
    f.gf.vec.data += d
    fd = 0.5 * (rp.FV().NumPy() - rm.FV().NumPy())[f._free_idx]
    kd_vec, k0d_vec = d.CreateVector(), d.CreateVector()
    kd_vec.data = k * d
    k0d_vec.data = k0 * d
    kd = kd_vec.FV().NumPy()[f._free_idx]
    assert np.linalg.norm(fd - kd) < 1e-6 * np.linalg.norm(kd)
    added = kd - k0d_vec.FV().NumPy()[f._free_idx]
    assert np.linalg.norm(added) > 1e-3 * np.linalg.norm(kd)
    assert f.stability(f.gf.vec) == stable_before == (0, "")
    with pytest.raises(ValueError, match="viscosity must be a finite number >= 0"):
        f.set_viscosity(-1.0)
