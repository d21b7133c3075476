"""Strong scaling and memory of a distributed run (issue 20, item 5): the 3D beam's Newton
system at its first step after the salt jump, on 1, 2 and 3 MPI ranks (`mpiexec -np N`).

Per size and rank count, medians of 3 (rank 0's wall clock after a barrier): the assembly of
the Newton matrix (every rank its elements), a residual, the direct solve (NGSolve's
master inverse: the matrix gathered to rank 0, UMFPACK there, factor + solve), and GMRES
preconditioned by NGSolve's BDDC (iterations to 1e-8 relative residual, at most 200; the
distributed iterative option); peak resident memory of rank 0 (it holds the factors) and of
the largest other rank. Writes mpi.csv, mpi.md (the table, the fitted memory model and the
memory limit of each solver it implies on this machine) and plots/mpi.png.

    python benchmarks/mpi.py            # the driver: runs the worker under mpiexec
    python benchmarks/mpi.py --smoke    # the smallest size at 1 and 3 ranks, a temp folder
"""
import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time

import numpy as np

SIZES = [(1, 10, 3), (2, 20, 5), (2, 40, 8), (3, 60, 10)]   # (nx, ny, nz) as linear3d.py
RANKS = [1, 2, 3]               # 3 oversubscribes this machine's 2 cores (4: see mpi.md)
MAX_ITS = 200
MACHINE_GIB = 24.0


def worker(nx, ny, nz, path, repeats=3):
    """Under mpiexec: measure one size and write the row (rank 0)."""
    import ngsolve as ng
    from ngsolve.krylovspace import GMRes
    from ngsgel.distributed import Reduction, activate
    from ngsgel.solvers import DirectSolver
    activate()
    sys.path.insert(0, os.path.dirname(__file__))
    from linear3d import forms_at_first_step, median_time
    f = forms_at_first_step(nx, ny, nz)          # the scene's mesh, distributed when active
    red = Reduction(f.mesh)
    x = f.gf.vec
    rhs, du = x.CreateVector(), x.CreateVector()
    f.begin_solve()

    def timed(fn):
        """median_time of ``fn`` between barriers (rank 0's clock covers every rank)."""
        def synced():
            if red.parallel:
                red.comm.Barrier()
            out = fn()
            if red.parallel:
                red.comm.Barrier()
            return out
        return median_time(synced, repeats)

    row = {"nx": nx, "ny": ny, "nz": nz, "dofs": f.ndof_global, "ranks": red.size}
    row["residual_s"], _ = timed(lambda: f.residual(x, rhs))
    row["assemble_s"], mat = timed(lambda: f.linearization(x))

    solver = DirectSolver("umfpack")          # as the runs use it (one BLAS thread)

    def direct():
        solver.factor(mat, f.freedofs)
        solver.solve(rhs, du)
    row["direct_s"], _ = timed(direct)
    reference = du.CreateVector()
    reference.data = du
    a = f._step_form()                   # BDDC is built during the assembly of its form
    pre = ng.Preconditioner(a, "bddc")
    t0 = time.perf_counter()
    a.AssembleLinearization(f.relative_to_bath(x))       # as the forms take the state
    row["assemble_bddc_s"] = red.max(time.perf_counter() - t0)
    its = []
    du[:] = 0.0
    t0 = time.perf_counter()
    GMRes(a.mat, rhs, pre=pre.mat, x=du, tol=1e-8, maxsteps=MAX_ITS, printrates=False,
          callback=lambda *_: its.append(1))
    row["gmres_s"] = red.max(time.perf_counter() - t0)
    row["gmres_its"] = len(its)
    du.data -= reference
    row["gmres_rel_diff"] = f.free_norm(du) / max(f.free_norm(reference),
                                                           1e-300)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0      # MiB (Linux: KiB)
    all_rss = red.allgather(rss)
    row["rss_rank0_mib"] = all_rss[0]
    row["rss_other_max_mib"] = max(all_rss[1:]) if len(all_rss) > 1 else 0.0
    if red.root:
        with open(path, "w") as fh:
            json.dump(row, fh)


def run_all(out, sizes, ranks):
    mpiexec = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or \
        shutil.which("mpiexec")
    rows = []
    for nx, ny, nz in sizes:
        for n in ranks:
            path = os.path.join(out, f"row_{nx}_{ny}_{nz}_{n}.json")
            cmd = ([mpiexec, "-np", str(n)] if n > 1 else []) + \
                [sys.executable, __file__, "--worker", str(nx), str(ny), str(nz), path]
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
            if r.returncode != 0:
                raise RuntimeError(f"{cmd}: {r.stderr[-2000:]}")
            with open(path) as fh:
                rows.append(json.load(fh))
            os.remove(path)
            print(rows[-1], flush=True)
    return rows


def memory_model(rows):
    """Peak memory of the process that factorises (rank 0, or the only one) against dofs:
    a + b·dofs^p fitted on the single-rank rows, as (a, b, p)."""
    single = [r for r in rows if r["ranks"] == 1]
    n = np.array([r["dofs"] for r in single], float)
    m = np.array([r["rss_rank0_mib"] for r in single], float)
    base = m.min() * 0.9             # the interpreter and NGSolve's libraries
    p, logb = np.polyfit(np.log(n), np.log(np.maximum(m - base, 1.0)), 1)
    return base, float(np.exp(logb)), float(p)


def power_law(rows, key):
    """c · dofs^p fitted on the 1-rank rows of ``key`` (seconds): (c, p)."""
    single = [r for r in rows if r["ranks"] == 1]
    p, logc = np.polyfit(np.log([r["dofs"] for r in single]),
                         np.log([r[key] for r in single]), 1)
    return float(np.exp(logc)), float(p)


def projection_lines(rows, base, b, p):
    """The cost model and what it projects for 10⁶ and 10⁷ dofs (not measured)."""
    ca, pa = power_law(rows, "assemble_s")
    cd, pd = power_law(rows, "direct_s")
    lines = [f"Cost model, fitted on the 1-rank rows: assembly {ca:.3g} s · dofs^{pa:.2f} "
             f"(split over the ranks with elements: ideal strong scaling), direct solve "
             f"{cd:.3g} s · dofs^{pd:.2f} (on rank 0 whatever the ranks), peak memory of "
             f"rank 0 {base:.0f} MiB + {b:.3g} MiB · dofs^{p:.2f}.", "",
             "| dofs (projected) | assembly, 1 rank [s] | assembly, 64 ranks [s] | "
             "direct solve [s] | rank-0 memory [GiB] |", "|---|---|---|---|---|"]
    for n in (1e6, 1e7):
        lines.append(f"| {n:.0e} | {ca * n ** pa:.3g} | {ca * n ** pa / 64:.3g} | "
                     f"{cd * n ** pd:.3g} | {(base + b * n ** p) / 1024:.3g} |")
    lines += ["", "These are extrapolations far beyond the measured sizes (≤ 61k dofs); sparse "
              "direct factorisation of 3D meshes grows faster than any fit over this range "
              "suggests (fill ~ n^(4/3), work ~ n²), so they are lower bounds for the direct "
              "solver. A scalable run needs an iterative solver that converges on these "
              "systems; NGSolve's BDDC with GMRES does not (the GMRES column).", ""]
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", nargs=4, metavar=("NX", "NY", "NZ", "JSON"))
    ap.add_argument("--out", help="folder for the csv and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="the smallest size at 1 and 3 "
                    "ranks, into a temporary folder")
    ap.add_argument("--report-only", action="store_true", help="the table and plot from the "
                    "folder's mpi.csv, without measuring")
    args = ap.parse_args()
    if args.worker:
        nx, ny, nz, path = args.worker
        return worker(int(nx), int(ny), int(nz), path)
    sys.path.insert(0, os.path.dirname(__file__))
    from _report import markdown_table, study_folder, write_csv
    here = os.path.dirname(os.path.abspath(__file__))
    out = study_folder(args, here)
    os.makedirs(out, exist_ok=True)
    sizes, ranks = (SIZES[:1], [1, 3]) if args.smoke else (SIZES, RANKS)
    if args.report_only:
        import csv
        with open(os.path.join(out, "mpi.csv")) as fh:
            rows = [{k: (float(v) if k not in ("nx", "ny", "nz", "dofs", "ranks", "gmres_its")
                         else int(v)) for k, v in r.items()} for r in csv.DictReader(fh)]
    else:
        rows = run_all(out, sizes, ranks)
        write_csv(os.path.join(out, "mpi.csv"), rows)
    base, b, p = memory_model(rows)
    limit = ((MACHINE_GIB * 1024 - base) / b) ** (1.0 / p)
    table = [[r["dofs"], r["ranks"], f"{r['assemble_s']:.3f}", f"{r['residual_s']:.3f}",
              f"{r['direct_s']:.3f}",
              f"{r['gmres_its']}" + ("" if r["gmres_its"] < MAX_ITS else " (not converged)"),
              f"{r['gmres_s']:.2f}", f"{r['gmres_rel_diff']:.1e}",
              f"{r['rss_rank0_mib']:.0f}", f"{r['rss_other_max_mib']:.0f}"] for r in rows]
    lines = ["# Distributed runs: strong scaling and memory (benchmarks/mpi.py)", "",
             "The 3D beam's Newton system at its first step after the salt jump (β Δt = 1e-2), "
             "medians of 3 on rank 0's clock; 3 ranks oversubscribe this machine's 2 cores (4 ranks crash "
             "inside NGSolve, see docs/mpi.md). "
             "Rank 0 keeps no elements, so 2 ranks run the mesh on one rank (measured here: the "
             "cost of the MPI layer alone), and MPICH's rank 0 spins on a core while it waits: "
             "on this 2-core machine 3 ranks are 3 busy processes, so the table shows the "
             "overheads, not the speed-up a machine with a core per rank would give. One "
             "assembly thread per rank.", "",
             *markdown_table(["dofs", "ranks", "assembly [s]", "residual [s]",
                              "direct (rank-0 UMFPACK) [s]", "GMRES+BDDC its",
                              "GMRES [s]", "GMRES rel. diff", "rank 0 peak [MiB]",
                              "other ranks peak [MiB]"], table), "",
             f"Memory of the factorising process, fitted on the 1-rank rows: "
             f"{base:.0f} MiB + {b:.3g} MiB · dofs^{p:.2f}. Projected (not measured): the "
             f"direct solver on rank 0 reaches this machine's {MACHINE_GIB:.0f} GiB at about "
             f"{limit:.3g} dofs, whatever the number of ranks, since the factors live on rank 0.",
             "", *(projection_lines(rows, base, b, p) if len(sizes) > 2 else [])]
    with open(os.path.join(out, "mpi.md"), "w") as fh:
        fh.write("\n".join(lines))
    print("\n".join(lines))
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for n in sorted({r["ranks"] for r in rows}):
        sel = [r for r in rows if r["ranks"] == n]
        ax[0].loglog([r["dofs"] for r in sel], [r["assemble_s"] for r in sel], "o-",
                     label=f"assembly, {n} ranks")
        ax[0].loglog([r["dofs"] for r in sel], [r["direct_s"] for r in sel], "s--",
                     label=f"direct solve, {n} ranks")
    ax[0].set_xlabel("dofs")
    ax[0].set_ylabel("s per Newton iteration")
    ax[0].legend(fontsize=7)
    single = [r for r in rows if r["ranks"] == 1]
    ax[1].loglog([r["dofs"] for r in single], [r["rss_rank0_mib"] for r in single], "o",
                 label="measured (1 rank)")
    n = np.logspace(np.log10(single[0]["dofs"]), np.log10(limit), 30)
    ax[1].loglog(n, base + b * n ** p, "-", label="model")
    ax[1].axhline(MACHINE_GIB * 1024, color="0.5", ls=":")
    ax[1].set_xlabel("dofs")
    ax[1].set_ylabel("peak memory [MiB]")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    os.makedirs(os.path.join(out, "plots"), exist_ok=True)
    fig.savefig(os.path.join(out, "plots", "mpi.png"), dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
