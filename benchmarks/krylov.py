"""UMFPACK against ngsgel's Krylov solver (GMRES + BDDC of the fixed-stress block
preconditioner, docs/theory.md §6b) on the 3D cylinder's Newton systems, by size (issue 20).

The tetrahedral eighth of the cylinder (netgen, prism layers at the permeable faces; Table 1
gel) at its first step after the salt jump 50 → 200 mM (the old homogeneous state, the new bath
on the permeable faces), β Δt = 1e-2. Per size and solver, in a fresh process (so that its
peak memory is its own): the matrix assembly, the factorisation (UMFPACK) or the
preconditioner's setup (one assembly of its form, BDDC), one solve (GMRES to a relative
residual of 1e-8), the GMRES iterations, the process's peak resident memory, and the
difference of the two updates. Two threads, as 3D runs assemble. Writes
benchmarks/krylov.csv and krylov.md. Run: python benchmarks/krylov.py [--out DIR] [--smoke]
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

from _report import markdown_table, study_folder, write_csv

HERE = os.path.dirname(os.path.abspath(__file__))
SIZES = [0.8, 0.5, 0.35]          # maxh_3d (mm, dry); boundary_maxh_3d = maxh/2
BETA_DT = 1e-2


def one(maxh, solver, save):
    """Measure one (size, solver) in this process; the update is saved to ``save`` (.npy)."""
    import ngsolve as ng
    from ngsgel.equilibrium import solve_equilibrium
    from ngsgel.forms import GelForms
    from ngsgel.inputs import salt_bath
    from ngsgel.scenes import get
    from ngsgel.solvers import factor, make_linear_solver
    sc = get("cylinder")
    p = sc.resolve("paper", dict(model="3d", mesh_3d="tetrahedral", maxh_3d=maxh,
                                 boundary_maxh_3d=maxh / 2))
    mesh, bcs, _, _ = sc.mesh(p, "3d")
    model = sc.model(p)
    f = GelForms(mesh, model, "3d", bcs)
    f.set_homogeneous(solve_equilibrium(model, salt_bath(p["c_low"]), f.kin))
    f.set_bath(solve_equilibrium(model, salt_bath(p["c_high"]), f.kin).mu)
    f.set_step((1.0, 0.0, BETA_DT))
    x = f.gf.vec
    rhs, du = x.CreateVector(), x.CreateVector()
    f.begin_solve()
    f.residual(x, rhs)
    lin = make_linear_solver(solver)
    row = {"maxh": maxh, "dofs": f.ndof, "solver": solver}
    with ng.TaskManager():
        t0 = time.perf_counter()
        mat = f.linearization(x)
        t1 = time.perf_counter()
        factor(lin, mat, f)
        t2 = time.perf_counter()
        lin.solve(rhs, du)
        t3 = time.perf_counter()
    row.update(assemble_s=t1 - t0, setup_s=t2 - t1, solve_s=t3 - t2,
               iterations=getattr(lin, "last", 0),
               peak_MiB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    free = np.array([f.freedofs[i] for i in range(f.ndof)], bool)
    np.save(save, du.FV().NumPy()[free])
    return row


def measure(maxh, tmp):
    rows = {}
    for solver in ("direct", "krylov"):
        save = os.path.join(tmp, f"du_{solver}.npy")
        r = subprocess.run([sys.executable, __file__, "--one", str(maxh), solver, save],
                           capture_output=True, text=True, cwd=HERE, check=True)
        rows[solver] = json.loads(r.stdout.strip().splitlines()[-1])
        rows[solver]["du"] = np.load(save)
    a, b = rows["direct"].pop("du"), rows["krylov"].pop("du")
    diff = float(np.linalg.norm(a - b) / np.linalg.norm(a))
    d, k = rows["direct"], rows["krylov"]
    return {"maxh": maxh, "dofs": d["dofs"], "assemble_s": d["assemble_s"],
            "umfpack_s": d["setup_s"] + d["solve_s"], "umfpack_peak_MiB": d["peak_MiB"],
            "krylov_setup_s": k["setup_s"], "krylov_solve_s": k["solve_s"],
            "krylov_s": k["setup_s"] + k["solve_s"], "gmres_its": k["iterations"],
            "krylov_peak_MiB": k["peak_MiB"], "rel_diff": diff}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the csv and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="the smallest size, a temporary "
                    "folder")
    ap.add_argument("--one", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        maxh, solver, save = args.one
        print(json.dumps(one(float(maxh), solver, save)))
        return
    out = study_folder(args, HERE)
    os.makedirs(out, exist_ok=True)
    rows = []
    for maxh in (SIZES[:1] if args.smoke else SIZES):
        rows.append(measure(maxh, out))
        r = rows[-1]
        print(f"{r['dofs']:7d} dofs: UMFPACK {r['umfpack_s']:.2f} s, {r['umfpack_peak_MiB']:.0f} "
              f"MiB | Krylov {r['krylov_s']:.2f} s ({r['gmres_its']} its), "
              f"{r['krylov_peak_MiB']:.0f} MiB | diff {r['rel_diff']:.1e}", flush=True)
    for name in ("du_direct.npy", "du_krylov.npy"):
        os.remove(os.path.join(out, name))
    write_csv(os.path.join(out, "krylov.csv"), rows)
    table = [(r["dofs"], f"{r['assemble_s']:.2f}", f"{r['umfpack_s']:.2f}",
              f"{r['umfpack_peak_MiB']:.0f}", f"{r['krylov_setup_s']:.2f}",
              f"{r['krylov_solve_s']:.2f}", r["gmres_its"], f"{r['krylov_peak_MiB']:.0f}",
              f"{r['rel_diff']:.1e}") for r in rows]
    lines = markdown_table(["dofs", "assembly [s]", "UMFPACK factor+solve [s]",
                            "UMFPACK peak [MiB]", "Krylov setup [s]", "GMRES [s]",
                            "GMRES its", "Krylov peak [MiB]", "rel. diff"], table)
    with open(os.path.join(out, "krylov.md"), "w") as f:
        f.write("# UMFPACK against the Krylov solver, 3D cylinder (benchmarks/krylov.py)\n\n"
                "The Newton matrix of the tetrahedral cylinder eighth's first step after the "
                f"jump (β Δt = {BETA_DT:g}), two threads, one run per size and solver, each in "
                "its own process (peak resident memory of that process, the mesh and forms "
                "included); written by `python benchmarks/krylov.py`.\n\n"
                + "\n".join(lines) + "\n")
    print(f"wrote {out}/krylov.csv, krylov.md")


if __name__ == "__main__":
    main()
