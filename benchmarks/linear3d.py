"""UMFPACK against GMRES + BDDC on the 3D beam's Newton systems, by size (issue 19, item 3).

The 3D beam (Table 1 gel, u P2 × 3 μ P1 on structured hexahedra) at its first step after the
salt jump (the homogeneous state of the old bath, the new bath on the permeable face, β Δt =
1e-2 W²/D1: a matrix with the mass and the flux terms of a mid-transient step). Per size: the
assembly of the Newton matrix, UMFPACK's factorisation + solve, and GMRES (ngsolve.krylovspace)
preconditioned by NGSolve's BDDC (built during the assembly) to a relative residual of 1e-10
(at most MAX_ITS iterations, one run), its iterations, and the difference of the two
solutions. Two threads (TaskManager) as the
3D runs use. Writes benchmarks/linear3d.csv and the table in benchmarks/linear3d.md.
Run: python benchmarks/linear3d.py [--out DIR] [--smoke]
"""
import argparse
import os
import time

import numpy as np
import ngsolve as ng
from ngsolve.krylovspace import GMRes

from _report import markdown_table, study_folder, write_csv
from ngsgel._blas import blas_threads
from ngsgel.equilibrium import solve_equilibrium
from ngsgel.forms import GelForms
from ngsgel.inputs import salt_bath, table1_model
from ngsgel.scenes import get

HERE = os.path.dirname(os.path.abspath(__file__))
MAX_ITS = 300
SIZES = [(1, 10, 3), (2, 20, 5), (2, 40, 8), (3, 60, 10)]   # (nx, ny, nz)


def forms_at_first_step(nx, ny, nz, beta_dt=1e-2, grading=None):
    """The beam's forms at its first step; ``grading`` None: the scene's (graded toward the
    permeable face)."""
    scene = get("beam")
    extra = {} if grading is None else {"grading": grading}
    p = scene.resolve("paper", {"model": "3d", "nx": nx, "ny": ny, "nz": nz, **extra})
    mesh, kin, bcs, _ = scene.mesh(p)
    model = table1_model(p["d"], True, p["W_mm"] * 1e-3)
    f = GelForms(mesh, model, kin, bcs)
    f.set_homogeneous(solve_equilibrium(model, salt_bath(p["c_ion"]), f.kin))
    f.set_bath(solve_equilibrium(model, salt_bath(p["ratio"] * p["c_ion"]), f.kin).mu)
    f.set_step((1.0, 0.0, beta_dt))
    return f


def median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), out


def measure(nx, ny, nz, repeats=3):
    f = forms_at_first_step(nx, ny, nz)
    x = f.gf.vec
    rhs = x.CreateVector()
    f.begin_solve()
    f.residual(x, rhs)
    row = {"nx": nx, "ny": ny, "nz": nz, "dofs": f.ndof, "free": f.freedofs.NumSet()}
    with ng.TaskManager():
        row["assemble_s"], mat = median_time(lambda: f.linearization(x), repeats)

        def direct():           # as ngsgel.solvers.DirectSolver: one BLAS thread
            with blas_threads(1):
                inv = mat.Inverse(f.freedofs, inverse="umfpack")
                du = x.CreateVector()
                du.data = inv * rhs
            return du
        row["umfpack_s"], du_direct = median_time(direct, repeats)
        # BDDC is built from the element matrices during the assembly: a new form with the
        # preconditioner registered first (the step form itself stays untouched)
        a = f._step_form()
        pre = ng.Preconditioner(a, "bddc")
        t0 = time.perf_counter()
        a.AssembleLinearization(f.relative_to_bath(x))   # as the forms take the state
        row["assemble_bddc_s"] = time.perf_counter() - t0
        its = []

        def iterative():
            du = x.CreateVector()
            du[:] = 0.0
            GMRes(a.mat, rhs, pre=pre.mat, x=du, tol=1e-10, maxsteps=MAX_ITS,
                  printrates=False, callback=lambda *_: its.append(1))
            return du
        row["gmres_s"], du_iter = median_time(iterative, 1)
        row["gmres_its"] = len(its)
    free = np.array([f.freedofs[i] for i in range(f.ndof)], bool)
    a_, b_ = du_direct.FV().NumPy()[free], du_iter.FV().NumPy()[free]
    row["rel_diff"] = float(np.linalg.norm(a_ - b_) / np.linalg.norm(a_))
    row["converged"] = row["gmres_its"] < MAX_ITS and row["rel_diff"] < 1e-6
    row["direct_total_s"] = row["assemble_s"] + row["umfpack_s"]
    row["iterative_total_s"] = row["assemble_bddc_s"] + row["gmres_s"]
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the csv and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="the smallest size, a temporary "
                    "folder")
    args = ap.parse_args()
    out = study_folder(args, HERE)
    sizes = SIZES[:1] if args.smoke else SIZES
    rows = []
    for nx, ny, nz in sizes:
        rows.append(measure(nx, ny, nz))
        r = rows[-1]
        print(f"{r['dofs']:7d} dofs: assemble {r['assemble_s']:.3f} s, umfpack "
              f"{r['umfpack_s']:.3f} s | assemble+bddc {r['assemble_bddc_s']:.3f} s, gmres "
              f"{r['gmres_s']:.3f} s ({r['gmres_its']} its), diff {r['rel_diff']:.1e}",
              flush=True)
    os.makedirs(out, exist_ok=True)
    write_csv(os.path.join(out, "linear3d.csv"), rows)
    table = [(r["dofs"], f"{r['assemble_s']:.3f}", f"{r['umfpack_s']:.3f}",
              f"{r['direct_total_s']:.3f}", f"{r['assemble_bddc_s']:.3f}", f"{r['gmres_s']:.3f}",
              r["gmres_its"] if r["converged"] else f"{r['gmres_its']} (not converged)",
              f"{r['iterative_total_s']:.3f}", f"{r['rel_diff']:.1e}")
             for r in rows]
    lines = markdown_table(["dofs", "assembly [s]", "UMFPACK factor+solve [s]",
                            "direct total [s]", "assembly + BDDC [s]", "GMRES [s]",
                            "GMRES its", "iterative total [s]", "rel. diff"], table)
    faster = [r["dofs"] for r in rows
              if r["converged"] and r["iterative_total_s"] < r["direct_total_s"]]
    verdict = (f"GMRES + BDDC is faster from {min(faster)} dofs on." if faster else
               f"UMFPACK is faster at every size measured (up to {rows[-1]['dofs']} dofs).")
    with open(os.path.join(out, "linear3d.md"), "w") as f:
        f.write("# Direct against iterative linear solver, 3D beam (benchmarks/linear3d.py)\n\n"
                "The Newton matrix of the 3D beam's first step after the jump (β Δt = 1e-2), "
                "two threads, median of 3 (BDDC's assembly and GMRES: one run); written by "
                "`python benchmarks/linear3d.py`.\n\n" + "\n".join(lines) + f"\n\n{verdict}\n")
    print(f"wrote {out}/linear3d.csv, linear3d.md")


if __name__ == "__main__":
    main()
