"""Strong scaling and memory of a distributed run (issue 20, item 5): the 3D beam's Newton
system at its first step after the salt jump, on 1, 2 and 3 MPI ranks (`mpiexec -np N`),
with the direct solver and with ngsgel's distributed Krylov solver (`linear_solver="krylov"`:
restarted GMRES, BDDC of the block preconditioner of docs/theory.md §6b).

The beam is meshed with cells about cubes (k cells per width W: nx, ny, nz = k/2, k, 10 k,
no grading). The scene's default mesh is graded 1000:1 toward the permeable face for the
boundary layer; on its flat cells BDDC's displacement block fails (GMRES does not converge,
measured 600 iterations at grading 100 and 1000, 133 at 1), so this study of solver capacity
uses the mesh on which both solvers work.

Scaling rows, per size and rank count (rank 0's wall clock after a barrier, medians of 3):
the assembly of the Newton matrix (every rank its elements), a residual, the Krylov solver
(the preconditioner's setup, GMRES to 1e-8, iterations, the difference to the direct
solution), the direct solve (NGSolve's master inverse: the matrix gathered to rank 0, UMFPACK
there, factor + solve), and the peak resident memory of rank 0 and of the largest other rank
after the Krylov solve and after the direct one.

Memory rows: each solver alone in one process (1 rank), one Newton iteration (assembly +
factorisation or preconditioner + solve) at growing sizes, with the peak memory; a process
past WATCH_GIB is stopped (that size does not fit). The largest size that ran, and the growth
between the two largest, give each solver's limit on this machine (MemTotal).

Writes mpi.csv, mpi_memory.csv, mpi.md and plots/mpi.png.

    python benchmarks/mpi.py                  # the scaling rows and the memory rows
    python benchmarks/mpi.py --limit direct:15,16 krylov:20   # more memory rows, merged
    python benchmarks/mpi.py --smoke          # the smallest sizes, a temporary folder
"""
import argparse
import csv
import json
import os
import resource
import shutil
import subprocess
import sys
import time

import numpy as np

SIZES = [4, 6, 8]               # k: cells per width (12 780, 38 157, 84 834 dofs)
RANKS = [1, 2, 3]               # 3 oversubscribes this machine's 2 cores (4: see mpi.md)
LIMIT_SIZES = {"direct": [6, 8, 10, 12, 14, 16], "krylov": [6, 8, 10, 13, 16, 19]}
MACHINE_GIB = 24.0              # where /proc/meminfo cannot tell
WATCH_GIB = 22.5                # a 1-rank memory row above this is stopped: "does not fit"
SCALING_INT = ("k", "dofs", "ranks", "krylov_its")
MEMORY_INT = ("k", "dofs", "iterations")


def cells(k):
    """(nx, ny, nz) of cells about cubes: k per width W, the half depth 0.5 W, length 10 W."""
    return max(1, k // 2), k, 10 * k


def dofs_of(k):
    """The system's size at k without building it: u Q2 (3 components) × 3 potentials Q1."""
    nx, ny, nz = cells(k)
    return 3 * (2 * nx + 1) * (2 * ny + 1) * (2 * nz + 1) + 3 * (nx + 1) * (ny + 1) * (nz + 1)


def peak_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # Linux: KiB


def worker(k, path, solvers, repeats):
    """Under mpiexec: measure one size with ``solvers`` (in this order) and write the row."""
    from ngsgel._cores import task_manager
    from ngsgel.distributed import Reduction, activate
    from ngsgel.solvers import factor, make_linear_solver
    activate()
    sys.path.insert(0, os.path.dirname(__file__))
    from linear3d import forms_at_first_step, median_time
    f = forms_at_first_step(*cells(k), grading=1.0)     # distributed when active
    red = Reduction(f.mesh)
    x = f.gf.vec
    rhs = x.CreateVector()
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

    def memory(prefix):
        every = red.allgather(peak_mib())
        row[prefix + "rss_rank0_mib"] = every[0]
        row[prefix + "rss_other_max_mib"] = max(every[1:]) if len(every) > 1 else 0.0

    row = {"k": k, "dofs": f.ndof_global, "ranks": red.size}
    du = {}
    with task_manager(f.newton_threads):              # as a run: 1 rank only
        row["residual_s"], _ = timed(lambda: f.residual(x, rhs))
        row["assemble_s"], mat = timed(lambda: f.linearization(x))
        for name in solvers:
            solver = make_linear_solver(name)
            du[name] = x.CreateVector()
            row[f"{name}_setup_s"], _ = timed(lambda: factor(solver, mat, f))
            row[f"{name}_solve_s"], _ = timed(lambda: solver.solve(rhs, du[name]))
            if name == "krylov":
                row["krylov_its"] = solver.last
            memory(f"{name}_")
    if len(du) == 2:
        d = du["direct"].CreateVector()
        d.data = du["krylov"] - du["direct"]
        row["krylov_rel_diff"] = f.free_norm(d) / max(f.free_norm(du["direct"]), 1e-300)
    if red.root:
        with open(path, "w") as fh:
            json.dump(row, fh)


def run_worker(k, ranks, solvers, repeats, out):
    """One worker process (under mpiexec for ranks > 1); its row."""
    mpiexec = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or \
        shutil.which("mpiexec")
    path = os.path.join(out, f"row_{k}_{ranks}_{'_'.join(solvers)}.json")
    cmd = ([mpiexec, "-np", str(ranks)] if ranks > 1 else []) + \
        [sys.executable, __file__, "--worker", str(k), path, ",".join(solvers), str(repeats)]
    with open(path + ".err", "w+") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, text=True)
        over = watch_memory(proc)
        err.seek(0)
        stderr = err.read()
    os.remove(path + ".err")
    if over:
        raise MemoryError(f"k = {k}: the process passed {WATCH_GIB} GiB (stopped)")
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd}: {stderr[-2000:]}")
    with open(path) as fh:
        row = json.load(fh)
    os.remove(path)
    print(row, flush=True)
    return row


def watch_memory(proc, timeout=7200.0):
    """Wait for ``proc``; stop it (and return True) when its resident memory passes
    WATCH_GIB, before the kernel's OOM killer would pick a process of its own."""
    t0 = time.time()
    while proc.poll() is None:
        try:
            with open(f"/proc/{proc.pid}/status") as fh:
                rss = next(int(l.split()[1]) for l in fh if l.startswith("VmRSS")) / 2**20
        except (OSError, StopIteration):
            rss = 0.0
        if rss > WATCH_GIB or time.time() - t0 > timeout:
            proc.kill()
            proc.wait()
            return rss > WATCH_GIB
        time.sleep(0.2)
    return False


def scaling_rows(out, sizes, ranks):
    return [run_worker(k, n, ("krylov", "direct"), 3, out) for k in sizes for n in ranks]


def memory_rows(out, limit_sizes):
    """Each solver alone in one process: one Newton iteration and its peak memory."""
    rows = []
    for solver, sizes in limit_sizes.items():
        for k in sizes:
            try:
                r = run_worker(k, 1, (solver,), 1, out)
            except MemoryError as e:        # a stopped row: no times, the watchdog's memory
                print(f"{solver}: {e}", flush=True)
                r = {"dofs": dofs_of(k), "assemble_s": 0.0, f"{solver}_setup_s": 0.0,
                     f"{solver}_solve_s": 0.0, f"{solver}_rss_rank0_mib": WATCH_GIB * 1024}
            times = [r["assemble_s"], r[f"{solver}_setup_s"], r[f"{solver}_solve_s"]]
            rows.append({"solver": solver, "k": k, "dofs": r["dofs"], "assemble_s": times[0],
                         "setup_s": times[1], "solve_s": times[2],
                         "newton_iteration_s": sum(times), "iterations": r.get("krylov_its", 0),
                         "peak_mib": r[f"{solver}_rss_rank0_mib"]})
            if not ran(rows[-1]):
                break
    return rows


def ran(row):
    """False for a memory row stopped by the watchdog (it has no times)."""
    return row["newton_iteration_s"] > 0


def parse_limit(items):
    """["direct:15,16", "krylov:20"] -> {"direct": [15, 16], "krylov": [20]}."""
    out = {}
    for item in items:
        solver, _, ks = item.partition(":")
        if solver not in LIMIT_SIZES or not ks:
            raise SystemExit(f"--limit takes SOLVER:K[,K...] with SOLVER in "
                             f"{', '.join(LIMIT_SIZES)}, got {item!r}")
        out.setdefault(solver, []).extend(int(k) for k in ks.split(","))
    return out


def merge_rows(old, new):
    """The memory rows of ``old`` with those of ``new`` in place of any of the same (solver,
    k), ordered by solver and size."""
    rows = {(r["solver"], r["k"]): r for r in old}
    rows.update({(r["solver"], r["k"]): r for r in new})
    order = list(LIMIT_SIZES)
    return sorted(rows.values(), key=lambda r: (order.index(r["solver"]), r["k"]))


def machine_gib():
    """This machine's memory (MemTotal), GiB."""
    try:
        with open("/proc/meminfo") as fh:
            return next(int(l.split()[1]) for l in fh if l.startswith("MemTotal")) / 2**20
    except (OSError, StopIteration):
        return MACHINE_GIB


def local_memory_law(rows):
    """Peak memory m₂·(n/n₂)^q through one solver's two largest rows (n₁, m₁), (n₂, m₂):
    the growth where the limit is, as (n₂, m₂, q). A fit over all sizes misleads here:
    UMFPACK's fill depends on its ordering (the direct rows do not lie on one power law)."""
    (n1, m1), (n2, m2) = sorted((r["dofs"], r["peak_mib"]) for r in rows)[-2:]
    return float(n2), float(m2), float(np.log(m2 / m1) / np.log(n2 / n1))


def power_law(n, t):
    """c · n^p fitted in log-log: (c, p)."""
    p, logc = np.polyfit(np.log(n), np.log(t), 1)
    return float(np.exp(logc)), float(p)


def read_csv(path, ints):
    with open(path) as fh:
        return [{k: (v if k == "solver" else int(v) if k in ints else float(v))
                 for k, v in r.items()} for r in csv.DictReader(fh)]


def report(rows, mem):
    """mpi.md's lines, with the fitted models (returned as a dict for the plot)."""
    from _report import markdown_table
    scaling = markdown_table(
        ["dofs", "ranks", "assembly [s]", "residual [s]", "Krylov setup [s]", "GMRES [s]",
         "GMRES its", "Krylov rel. diff", "direct (rank-0 UMFPACK) [s]",
         "rank 0 peak, Krylov [MiB]", "other ranks peak, Krylov [MiB]",
         "rank 0 peak, + direct [MiB]"],
        [[r["dofs"], r["ranks"], f"{r['assemble_s']:.3f}", f"{r['residual_s']:.3f}",
          f"{r['krylov_setup_s']:.2f}", f"{r['krylov_solve_s']:.2f}", r["krylov_its"],
          f"{r['krylov_rel_diff']:.1e}", f"{r['direct_setup_s'] + r['direct_solve_s']:.2f}",
          f"{r['krylov_rss_rank0_mib']:.0f}", f"{r['krylov_rss_other_max_mib']:.0f}",
          f"{r['direct_rss_rank0_mib']:.0f}"] for r in rows])
    lines = ["# Distributed runs: strong scaling and memory (benchmarks/mpi.py)", "",
             "The 3D beam's Newton system at its first step after the salt jump (β Δt = 1e-2) "
             "on cells about cubes (k per width W; the scene's graded mesh defeats BDDC's "
             "displacement block, see the script's docstring). Medians of 3 on rank 0's clock; "
             "3 ranks oversubscribe this machine's 2 cores (4 ranks crash inside NGSolve, see "
             "docs/mpi.md). Rank 0 keeps no elements, so 2 ranks run the mesh on one rank "
             "(measured here: the cost of the MPI layer alone), and MPICH's rank 0 spins on a "
             "core while it waits: on this 2-core machine 3 ranks are 3 busy processes, so the "
             "table shows the overheads, not the speed-up a machine with a core per rank "
             "would give. One assembly thread per rank under MPI, two (TaskManager) at 1 rank. "
             "The Krylov solver runs first, so its peak is its own; the direct solve gathers "
             "the matrix to rank 0 and factorises there.", "", *scaling, ""]
    models = {}
    mem_table = []
    gib = machine_gib()
    for solver in ("direct", "krylov"):
        sel = [r for r in mem if r["solver"] == solver and ran(r)]
        stopped = [r for r in mem if r["solver"] == solver and not ran(r)]
        if len(sel) < 2:
            continue
        n2, m2, q = local_memory_law(sel)
        limit = n2 * (gib * 1024 / m2) ** (1.0 / q)
        n = np.array([r["dofs"] for r in sel], float)
        ct, pt = power_law(n, [r["newton_iteration_s"] for r in sel])
        models[solver] = dict(n2=n2, m2=m2, q=q, limit=limit, ct=ct, pt=pt,
                              largest=max(r["dofs"] for r in sel),
                              per_dof_kib=[r["peak_mib"] * 1024 / r["dofs"] for r in sel],
                              stopped=min((r["dofs"] for r in stopped), default=None))
        mem_table += [[solver, r["dofs"], f"{r['assemble_s']:.2f}", f"{r['setup_s']:.2f}",
                       f"{r['solve_s']:.2f}", f"{r['newton_iteration_s']:.2f}",
                       r["iterations"] if solver == "krylov" else "",
                       f"{r['peak_mib'] / 1024:.2f}"] for r in sel]
        mem_table += [[solver, r["dofs"], "", "", "", "", "", f"> {WATCH_GIB} (stopped)"]
                      for r in stopped]
    lines += ["## Memory limit of each solver (one process, one Newton iteration)", "",
              *markdown_table(["solver", "dofs", "assembly [s]", "factor / preconditioner [s]",
                               "solve [s]", "Newton iteration [s]", "GMRES its",
                               "peak [GiB]"], mem_table), ""]
    for solver, m in models.items():
        stop = "" if m["stopped"] is None else \
            f"; {m['stopped']} dofs passed {WATCH_GIB} GiB and was stopped: it does not fit"
        lines.append(
            f"- **{solver}**: the largest size that ran: {m['largest']} dofs, "
            f"{m['m2'] / 1024:.1f} GiB of this machine's {gib:.1f} GiB{stop}. Peak memory grows "
            f"as dofs^{m['q']:.2f} between the two largest sizes, which reaches {gib:.1f} GiB "
            f"at {m['limit']:.3g} dofs (projected); time per Newton iteration {m['ct']:.3g} s · "
            f"dofs^{m['pt']:.2f} (fitted on its rows).")
    lines += ["", *projection_lines(rows, models)]
    return lines, models


def projection_lines(rows, models):
    """The cost model and what it projects for 10⁶ and 10⁷ dofs on a cluster (not measured)."""
    single = [r for r in rows if r["ranks"] == 1]
    if len(single) < 2:
        return []
    n = np.array([r["dofs"] for r in single], float)
    ca, pa = power_law(n, [r["assemble_s"] for r in single])
    ck, pk = power_law(n, [(r["krylov_setup_s"] + r["krylov_solve_s"]) / r["krylov_its"]
                           for r in single])
    ci, pi = power_law(n, [r["krylov_its"] for r in single])
    mk = models.get("krylov")
    per_dof = mk["per_dof_kib"] if mk else [0.0]
    lines = ["## Cost model and projection (not measured)", "",
             f"Fitted on the 1-rank scaling rows: assembly {ca:.3g} s · dofs^{pa:.2f}; Krylov "
             f"(setup + GMRES) per iteration {ck:.3g} s · dofs^{pk:.2f}; GMRES iterations "
             f"{ci:.3g} · dofs^{pi:.2f}. Both the assembly and the Krylov work per iteration "
             "split over the ranks that hold elements (ideal strong scaling assumed; the "
             "table's 2–3 rank rows on 2 cores cannot measure it); the BDDC coarse problem "
             "and the iteration growth are what a cluster adds.", "",
             "The memory per rank is the largest Krylov row's memory per dof. BDDC's coarse "
             "problem (the wirebasket: vertex and edge dofs) is factorised whole; its share of "
             "the memory grows with the size (the Krylov rows' memory per dof grows from "
             f"{min(per_dof):.0f} to {max(per_dof):.0f} KiB), and on a "
             "cluster it would need a coarse solver of its own (e.g. BDDC's h1amg coarse "
             "type): not measured here.", "",
             "| dofs (projected) | ranks | GMRES its | assembly [s] | Krylov [s] | "
             "Newton iteration [s] | memory per rank [GiB] |", "|---|---|---|---|---|---|---|"]
    for dofs, ranks in ((1e6, 16), (1e6, 64), (1e7, 64), (1e7, 256)):
        its = ci * dofs ** pi
        ta = ca * dofs ** pa / ranks
        tk = ck * dofs ** pk * its / ranks
        memr = "" if mk is None else f"{mk['m2'] / mk['n2'] * dofs / ranks / 1024:.2g}"
        lines.append(f"| {dofs:.0e} | {ranks} | {its:.0f} | {ta:.3g} | {tk:.3g} | "
                     f"{ta + tk:.3g} | {memr} |")
    lines += ["", "Sparse direct factorisation of 3D meshes grows faster than any fit over "
              "the measured range (fill ~ n^(4/3), work ~ n²) and its factors live on rank 0, "
              "so the direct solver has no projection beyond its memory limit above.", ""]
    return lines


def plot(rows, mem, models, out):
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for n in sorted({r["ranks"] for r in rows}):
        sel = [r for r in rows if r["ranks"] == n]
        d = [r["dofs"] for r in sel]
        ax[0].loglog(d, [r["assemble_s"] for r in sel], "o-", label=f"assembly, {n} ranks")
        ax[0].loglog(d, [r["krylov_setup_s"] + r["krylov_solve_s"] for r in sel], "^-",
                     label=f"Krylov, {n} ranks")
        ax[0].loglog(d, [r["direct_setup_s"] + r["direct_solve_s"] for r in sel], "s--",
                     label=f"direct, {n} ranks")
    ax[0].set_xlabel("dofs")
    ax[0].set_ylabel("s per Newton iteration")
    ax[0].legend(fontsize=6)
    for solver, m in models.items():
        sel = [r for r in mem if r["solver"] == solver and ran(r)]
        line, = ax[1].loglog([r["dofs"] for r in sel], [r["peak_mib"] for r in sel], "o",
                             label=f"{solver}, measured")
        n = np.logspace(np.log10(m["n2"]), np.log10(m["limit"]), 10)
        ax[1].loglog(n, m["m2"] * (n / m["n2"]) ** m["q"], ":", color=line.get_color(),
                     label=f"{solver}, to the limit")
    ax[1].axhline(machine_gib() * 1024, color="0.5", ls=":")
    ax[1].set_xlabel("dofs")
    ax[1].set_ylabel("peak memory [MiB]")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    os.makedirs(os.path.join(out, "plots"), exist_ok=True)
    fig.savefig(os.path.join(out, "plots", "mpi.png"), dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", nargs=4, metavar=("K", "JSON", "SOLVERS", "REPEATS"))
    ap.add_argument("--out", help="folder for the csv and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="the smallest sizes, into a "
                    "temporary folder")
    ap.add_argument("--limit", nargs="+", metavar="SOLVER:K,K", help="only these memory rows "
                    "(e.g. direct:15,16 krylov:20), merged into the folder's mpi_memory.csv; "
                    "the scaling rows from its mpi.csv")
    ap.add_argument("--report-only", action="store_true", help="the table and plot from the "
                    "folder's csv files, without measuring")
    args = ap.parse_args()
    if args.worker:
        k, path, solvers, repeats = args.worker
        return worker(int(k), path, solvers.split(","), int(repeats))
    sys.path.insert(0, os.path.dirname(__file__))
    from _report import study_folder, write_csv
    here = os.path.dirname(os.path.abspath(__file__))
    out = study_folder(args, here)
    os.makedirs(out, exist_ok=True)
    scaling_csv, memory_csv = os.path.join(out, "mpi.csv"), os.path.join(out, "mpi_memory.csv")
    if args.report_only or args.limit:
        rows = read_csv(scaling_csv, SCALING_INT)
    else:
        rows = scaling_rows(out, [2] if args.smoke else SIZES, [1, 3] if args.smoke else RANKS)
        write_csv(scaling_csv, rows)
    if args.report_only:
        mem = read_csv(memory_csv, MEMORY_INT)
    elif args.limit:
        mem = merge_rows(read_csv(memory_csv, MEMORY_INT), memory_rows(out, parse_limit(args.limit)))
        write_csv(memory_csv, mem)
    else:
        mem = memory_rows(out, {s: [2, 3] for s in LIMIT_SIZES} if args.smoke else LIMIT_SIZES)
        write_csv(memory_csv, mem)
    lines, models = report(rows, mem)
    with open(os.path.join(out, "mpi.md"), "w") as fh:
        fh.write("\n".join(lines))
    print("\n".join(lines))
    plot(rows, mem, models, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
