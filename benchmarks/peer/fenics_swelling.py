"""The peer of benchmarks/peer.py: the same swelling step in legacy FEniCS (dolfin 2019).

Run by benchmarks/peer.py with the system Python that has dolfin (Debian:
``apt-get install python3-dolfin``); it imports nothing of ngsgel, so that the two codes share
only the problem statement: ``python3 fenics_swelling.py SETUP.json OUT.json``.

The problem (SETUP.json, written by peer.py): a neutral gel (Hong et al. 2008: Neo-Hooke +
Flory-Huggins, NΩ, χ) in plane strain on the dry square [0, 1]², symmetry rollers on x = 0 and
y = 0, the bath on x = 1 and y = 1, at the free-swelling state of the bath's solvent potential
``mu_before`` when, at t = 0, the bath's potential becomes ``mu_after``. Lengths in the dry
size, time in (dry size)²/D, nominal concentration C = J − 1.

Each backward-Euler step is the stationary point (min in u, max in μ) of
    Π(u, μ) = ∫ Ŵ(F, μ) + μ C_n − Δt Φ_n(Grad μ) dX,
    Ŵ = NΩ/2 (I1 − 3 − 2 ln J) + (J−1) ln(1 − 1/J) + χ (1 − 1/J) − μ (J − 1),
    Φ_n = ½ C_n Grad μ · (F_nᵀF_n)⁻¹ Grad μ  (the mobility lagged at step n),
with I1 = F:F + 1, J = det F (F the in-plane block). Newton with forms by ``derivative()``,
u P2 × μ P1, the quadrature degree of SETUP.json; the update's max-norm ends it the way
ngsgel's Newton does (the error left after an update, estimated from its contraction).

OUT.json: the equilibrium stretch, per step (t, corner displacement at (1, 1), volume
∫ J dX, Newton iterations), and the timings (medians per call, one thread; setup_s: the
first assembly of each form, their just-in-time compilation included).
"""
import json
import math
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import dolfin as df  # noqa: E402

df.set_log_level(df.LogLevel.WARNING)
df.parameters["form_compiler"]["cpp_optimize"] = True
df.parameters["form_compiler"]["optimize"] = True


def free_swelling_stretch(N_Omega, chi, mu):
    """λ of F = diag(λ, λ, 1) at which dŴ/dλ = 0 (bisection; J = λ²)."""
    def slope(lam):
        J = lam * lam
        return (N_Omega * (2 * lam - 2 / lam)
                + 2 * lam * (math.log1p(-1 / J) + 1 / J + chi / (J * J) - mu))
    lo, hi = 1.0 + 1e-9, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if slope(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def build_mesh(points, triangles):
    mesh = df.Mesh()
    editor = df.MeshEditor()
    editor.open(mesh, "triangle", 2, 2)
    editor.init_vertices(len(points))
    for i, p in enumerate(points):
        editor.add_vertex(i, p)
    editor.init_cells(len(triangles))
    for i, t in enumerate(triangles):
        editor.add_cell(i, t)
    editor.close()
    return mesh


def dmax_of(du):
    return du.vector().norm("linf")


def median(values):
    s = sorted(values)
    n = len(s)
    return 0.5 * (s[(n - 1) // 2] + s[n // 2]) if n else float("nan")


def main(setup_path, out_path):
    with open(setup_path) as f:
        setup = json.load(f)
    NO, chi = setup["N_Omega"], setup["chi"]
    mesh = build_mesh(setup["points"], setup["triangles"])
    cell = mesh.ufl_cell()
    W = df.FunctionSpace(mesh, df.MixedElement([df.VectorElement("P", cell, 2),
                                                df.FiniteElement("P", cell, 1)]))
    w, w_old, dw, v = df.Function(W), df.Function(W), df.TrialFunction(W), df.TestFunction(W)
    u, mu = df.split(w)
    u_old, _ = df.split(w_old)
    dt = df.Constant(setup["dt"])
    dx = df.dx(metadata={"quadrature_degree": setup["quadrature_degree"]})

    Id = df.Identity(2)
    F, F_old = Id + df.grad(u), Id + df.grad(u_old)
    J, J_old = df.det(F), df.det(F_old)
    I1 = df.inner(F, F) + 1.0
    energy = (0.5 * NO * (I1 - 3.0 - 2.0 * df.ln(J)) + (J - 1.0) * df.ln(1.0 - 1.0 / J)
              + chi * (1.0 - 1.0 / J) - mu * (J - 1.0))
    C_old = J_old - 1.0
    Phi = 0.5 * C_old * df.dot(df.grad(mu), df.inv(F_old.T * F_old) * df.grad(mu))
    Pi = (energy + mu * C_old - dt * Phi) * dx
    R = df.derivative(Pi, w, v)
    K = df.derivative(R, w, dw)

    def on(axis, value):
        return lambda x, on_boundary: on_boundary and df.near(x[axis], value)
    bcs = [df.DirichletBC(W.sub(0).sub(0), 0.0, on(0, 0.0)),
           df.DirichletBC(W.sub(0).sub(1), 0.0, on(1, 0.0)),
           df.DirichletBC(W.sub(1), setup["mu_after"], on(0, 1.0)),
           df.DirichletBC(W.sub(1), setup["mu_after"], on(1, 1.0))]
    bcs_update = [df.DirichletBC(b) for b in bcs]
    for b in bcs_update:
        b.homogenize()

    lam0 = free_swelling_stretch(NO, chi, setup["mu_before"])
    w.interpolate(df.Expression(("s * x[0]", "s * x[1]", "m"), s=lam0 - 1.0,
                                m=setup["mu_before"], degree=2))
    w_old.assign(w)
    corner = df.Point(1.0, 1.0)

    def observe(t, its):
        uc = w.sub(0, deepcopy=True)(corner)
        return {"t": t, "u_corner_x": float(uc[0]), "u_corner_y": float(uc[1]),
                "volume": float(df.assemble(J * dx)), "newton": its}

    rows = [observe(0.0, 0)]
    times = {"jacobian": [], "residual": [], "lu": []}
    A, b = df.PETScMatrix(), df.PETScVector()
    du = df.Function(W)
    tol, maxit = setup["newton_tol"], 25
    tic = time.perf_counter()      # the forms' just-in-time compilation (cached by dijitso)
    df.assemble(R, tensor=b)
    df.assemble(K, tensor=A)
    setup_s = time.perf_counter() - tic
    t0 = time.perf_counter()
    for n in range(1, setup["steps"] + 1):
        for bc in bcs:
            bc.apply(w.vector())
        tic = time.perf_counter()
        df.assemble(R, tensor=b)
        times["residual"].append(time.perf_counter() - tic)
        for bc in bcs_update:
            bc.apply(b)
        dprev = None
        for it in range(1, maxit + 1):
            tic = time.perf_counter()
            df.assemble(K, tensor=A)
            times["jacobian"].append(time.perf_counter() - tic)
            for bc in bcs_update:
                bc.apply(A)
            tic = time.perf_counter()
            solver = df.PETScLUSolver(A, "mumps")
            solver.solve(du.vector(), b)
            times["lu"].append(time.perf_counter() - tic)
            # damped as ngsgel's Newton: the first α = 1, 1/2, … with a finite residual
            # whose norm decreases (the first steps after the bath jump need it)
            rnorm, alpha = b.norm("l2"), 1.0
            for _ in range(16):
                w.vector().axpy(-alpha, du.vector())
                tic = time.perf_counter()
                df.assemble(R, tensor=b)
                times["residual"].append(time.perf_counter() - tic)
                for bc in bcs_update:
                    bc.apply(b)
                new = b.norm("l2")
                if math.isfinite(new) and (new <= (1 - 1e-4 * alpha) * rnorm or alpha < 1e-3
                                           or dmax_of(du) * alpha < tol):
                    break
                w.vector().axpy(alpha, du.vector())
                alpha *= 0.5
            else:
                raise RuntimeError(f"no admissible Newton update at step {n}")
            dmax = dmax_of(du)
            theta = dmax / dprev if (dprev and alpha == 1.0) else 1.0
            left = dmax * min(theta / (1 - theta), theta * theta) if theta < 0.1 else math.inf
            if alpha == 1.0 and (dmax < tol or left < tol):
                break
            dprev = dmax if alpha == 1.0 else None
        else:
            raise RuntimeError(f"Newton did not converge at step {n}")
        rows.append(observe(n * setup["dt"], it))
        w_old.assign(w)
    run_s = time.perf_counter() - t0
    result = {"lambda0": lam0, "ndof": W.dim(), "cells": mesh.num_cells(), "rows": rows,
              "run_s": run_s, "setup_s": setup_s,
              "newton_iterations": sum(r["newton"] for r in rows),
              "jacobian_ms": 1e3 * median(times["jacobian"]),
              "residual_ms": 1e3 * median(times["residual"]),
              "lu_ms": 1e3 * median(times["lu"]),
              "dolfin": df.__version__}
    with open(out_path, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
