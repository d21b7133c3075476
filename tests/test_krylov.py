"""The Krylov linear solver (issue 20): GMRES preconditioned from the right by BDDC of the
block-diagonal fixed-stress approximation (``GelForms.preconditioner``, docs/theory.md §6b)
solves the step matrix as UMFPACK does, in a bounded number of iterations, and a run with it
takes the direct run's steps with the same numbers; bad choices are refused by name."""
import json
import os

import numpy as np
import ngsolve as ng
import pytest

from ngsgel import Simulation, Protocol
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.forms import GelForms
from ngsgel.inputs import salt_bath, table1_model
from ngsgel.kinematics import Confined1D
from ngsgel.scenes import get
from ngsgel.solvers import DirectSolver, KrylovSolver, factor, make_linear_solver

SCENE = get("constrained")
P = SCENE.resolve("fast", {"model": "3d", "n_cells": 12})


def _column_forms(beta_dt):
    """The 3D column at the first step after the salt jump (the old state, the new bath on
    the permeable face): the hardest state of a run for the preconditioner."""
    model = table1_model(P["d"], P["cross_diffusion"])
    mesh, kin, bcs, _, _ = SCENE.mesh(P)
    confined = Confined1D(P["lambda_f"])
    f = GelForms(mesh, model, kin, bcs)
    f.set_homogeneous(solve_equilibrium(model, salt_bath(P["c_ion"]), confined))
    f.set_bath(solve_equilibrium(model, salt_bath(P["ratio"] * P["c_ion"]), confined).mu)
    f.set_step((1.0, 0.0, beta_dt))
    return f


@pytest.mark.parametrize("beta_dt", [1e-6, 1e-2, 1.0])
def test_krylov_solves_the_step_matrix_as_umfpack(beta_dt):
    f = _column_forms(beta_dt)
    x = f.gf.vec
    rhs = x.CreateVector()
    f.begin_solve()
    f.residual(x, rhs)
    out = {}
    for solver in (DirectSolver(), KrylovSolver(tol=1e-10)):
        factor(solver, f.linearization(x), f)
        out[solver.name] = x.CreateVector()
        solver.solve(rhs, out[solver.name])
    free = np.array([f.freedofs[i] for i in range(f.ndof)], bool)
    a, b = (out[k].FV().NumPy()[free] for k in ("direct", "krylov"))
    diff = np.linalg.norm(a - b) / np.linalg.norm(a)
    # the residual GMRES claims, recomputed: ||rhs − A du|| on the free rows
    r = rhs.CreateVector()
    r.data = rhs - f.a.mat * out["krylov"]
    rel = np.linalg.norm(r.FV().NumPy()[free]) / np.linalg.norm(rhs.FV().NumPy()[free])
    print(f"\nbeta dt {beta_dt:g}: {solver.last} GMRES iterations, residual {rel:.1e}, "
          f"difference to UMFPACK {diff:.1e}")
    assert rel <= 1e-10
    # the error is at most cond(A) times the residual: ~1e4 at β Δt = 1 (measured 1.2e-6),
    # far below what Newton's updates need
    assert diff < (1e-7 if beta_dt < 1 else 1e-5)
    assert 0 < solver.last < 120


def test_without_the_preconditioner_gmres_needs_many_more_iterations():
    """The fixed-stress term carries the preconditioner: without it (the plain blocks) GMRES
    does not reach the tolerance in 200 iterations."""
    f = _column_forms(1e-2)
    x = f.gf.vec
    rhs = x.CreateVector()
    f.begin_solve()
    f.residual(x, rhs)
    plain = KrylovSolver(tol=1e-10, maxit=200)
    mat = f.linearization(x)
    pre = ng.Preconditioner(f.a, "local")     # Jacobi of the step matrix itself
    f.a.AssembleLinearization(f.relative_to_bath(x))

    class Jacobi:
        def preconditioner(self):
            return pre.mat
    plain.factor(f.a.mat, f.freedofs, Jacobi())
    with pytest.raises(Exception, match="GMRES did not converge"):
        plain.solve(rhs, x.CreateVector())
    good = KrylovSolver(tol=1e-10)
    good.factor(mat, f.freedofs, f)
    good.solve(rhs, x.CreateVector())
    assert good.last < 120


def _run(tmp_path, solver, **run):
    model = table1_model(P["d"], P["cross_diffusion"])
    mesh, kin, bcs, top, axis = SCENE.mesh(P)
    confined = Confined1D(P["lambda_f"])
    sim = Simulation(mesh, model, kin, bcs, Protocol.step(salt_bath(P["c_ion"]),
                                                          salt_bath(P["ratio"] * P["c_ion"])),
                     probes={"u_top": lambda s: s.at(*top)(s.u)[axis]},
                     out=str(tmp_path / solver), equilibrium=confined, dt0=P["dt0"],
                     linear_solver=solver, jacobian="reuse")
    sim.run(1e-2, **run)
    return sim


def test_a_run_with_krylov_takes_the_direct_runs_steps(tmp_path):
    direct, krylov = _run(tmp_path, "direct"), _run(tmp_path, "krylov")
    assert len(direct.rows) == len(krylov.rows) > 10
    for c in ("t", "u_top", "volume", "amount_Na", "amount_Cl"):
        a, b = direct.series(c), krylov.series(c)
        assert np.abs(a - b).max() <= 1e-8 * np.abs(a).max(), c
    s = json.loads((tmp_path / "krylov" / "summary.json").read_text())
    s0 = json.loads((tmp_path / "direct" / "summary.json").read_text())
    assert (s["linear_solver"], s0["linear_solver"]) == ("krylov", "direct")
    assert s["krylov_iterations"] == krylov.newton.linear.iterations > 0
    assert s0["krylov_iterations"] is None
    assert s["newton_iterations"] == s0["newton_iterations"]


def test_bad_linear_solvers_are_refused_by_name(monkeypatch):
    with pytest.raises(ValueError, match="linear_solver must be one of direct, krylov"):
        make_linear_solver("lu")
    monkeypatch.setenv("NGSGEL_LINEAR_SOLVER", "cg")
    with pytest.raises(ValueError, match="NGSGEL_LINEAR_SOLVER"):
        make_linear_solver()
    monkeypatch.setenv("NGSGEL_LINEAR_SOLVER", "krylov")
    assert isinstance(make_linear_solver(), KrylovSolver)
    with pytest.raises(ValueError, match=r"tol .* must lie in \(0, 1\)"):
        KrylovSolver(tol=2.0)
    # the 1D column: solved directly, refused with the reason
    model = table1_model(1e-2, True)
    p = SCENE.resolve("fast", {})
    mesh, kin, bcs, _, _ = SCENE.mesh(p)
    with pytest.raises(ValueError, match="linear_solver='krylov' needs a 2D or 3D mesh"):
        Simulation(mesh, model, kin, bcs, Protocol.step(salt_bath(100.0), salt_bath(200.0)),
                   linear_solver="krylov")


def test_a_resumed_krylov_run_counts_all_its_iterations(tmp_path):
    """The checkpoint carries the Krylov iterations: a run stopped after 6 steps and resumed
    reports, in summary.json, the count of both sessions: the uninterrupted run's to 2 %
    (without the count restored it would miss the first session's share)."""
    from ngsgel.simulation import CHECKPOINT, RunControl, SimulationInterrupted, read_checkpoint
    whole = _run(tmp_path / "whole", "krylov")
    with pytest.raises(SimulationInterrupted):
        _run(tmp_path / "part", "krylov", control=RunControl(max_steps=6))
    meta, _ = read_checkpoint(tmp_path / "part" / "krylov" / CHECKPOINT)
    assert 0.02 * whole.newton.linear.iterations < meta["krylov_iterations"] \
        < whole.newton.linear.iterations
    resumed = _run(tmp_path / "part", "krylov", resume=True)
    s = json.loads((tmp_path / "part" / "krylov" / "summary.json").read_text())
    assert s["resumes"] == 1
    assert s["krylov_iterations"] == resumed.newton.linear.iterations > meta["krylov_iterations"]
    # the resumed step begins on a new preconditioner where the whole run's chord iterations
    # kept one: a few iterations differ (measured 3012 against 3003), not the count restored
    assert abs(s["krylov_iterations"] - whole.newton.linear.iterations) \
        < 0.02 * whole.newton.linear.iterations
