"""ngsgel against legacy FEniCS on the same swelling step (issue 24): assembly, LU, whole run.

The problem is stated in benchmarks/peer/fenics_swelling.py (the FEniCS side, run with the
system Python that has dolfin: ``apt-get install python3-dolfin``). Here ngsgel runs it
through its public API (``Simulation``: plane strain, lagged mobility, backward Euler at a
fixed step, Newton with a fresh matrix per iteration) on the same triangles, whose points and
cells are handed to FEniCS in SETUP.json. Per mesh: the median time per Jacobian assembly,
residual and LU (factor + solve) of each code, the whole run, Newton iterations, and the
largest difference of the two codes' corner displacement and volume over the steps.

ngsgel runs on one thread and, a second time, with NGSolve's TaskManager on every core.
Writes benchmarks/peer.csv, benchmarks/peer.md and benchmarks/plots/peer.png.
Run: python benchmarks/peer.py [--out DIR] [--smoke] [--fenics-python /usr/bin/python3]
[--repeats 3] [--maxh 0.034 0.017] (``--smoke``: one coarse mesh and 5 steps, once, into a
temporary folder unless ``--out`` is given; without dolfin the FEniCS rows are missing and the
table says so).
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from _report import markdown_table, study_folder, write_csv

HERE = os.path.dirname(os.path.abspath(__file__))
FENICS = os.path.join(HERE, "peer", "fenics_swelling.py")
PROBLEM = {"N_Omega": 1e-3, "chi": 0.4, "mu_before": -0.01, "mu_after": -0.008, "dt": 0.01,
           "steps": 40, "newton_tol": 1e-9, "quadrature_degree": 4}
# μ̄ −0.01 → −0.008 kT (J 4.26 → 4.61 at equilibrium): the jump to 0 kT (J → 11.9) defeats a
# plain Newton's first step on the 9k-dof mesh in both codes (ngsgel gets through by its
# continuation of the boundary values, which would then be what this measures)
BCS = {"left": "fix_x", "bottom": "fix_y", "right": "permeable", "top": "permeable"}


def square_mesh(maxh):
    import ngsolve as ng
    from netgen.occ import OCCGeometry, Rectangle, X, Y
    face = Rectangle(1.0, 1.0).Face()
    for edge, name in ((face.edges.Min(X), "left"), (face.edges.Max(X), "right"),
                       (face.edges.Min(Y), "bottom"), (face.edges.Max(Y), "top")):
        edge.name = name
    return ng.Mesh(OCCGeometry(face, dim=2).GenerateMesh(maxh=maxh))


def mesh_arrays(mesh):
    """Points and triangles (0-based point numbers) of a netgen mesh, for FEniCS."""
    ngm = mesh.ngmesh
    points = [list(p.p[:2]) for p in ngm.Points()]
    triangles = [[v.nr - 1 for v in el.vertices] for el in ngm.Elements2D()]
    return points, triangles


class Timed:
    """Wraps a bound method and records the wall time of each call."""

    def __init__(self, obj, name):
        self.fn, self.times = getattr(obj, name), []
        setattr(obj, name, self)

    def __call__(self, *args, **kw):
        tic = time.perf_counter()
        result = self.fn(*args, **kw)
        self.times.append(time.perf_counter() - tic)
        return result

    def median_ms(self):
        return 1e3 * float(np.median(self.times))


def run_ngsgel(mesh, problem, threads, compile=True):
    import ngsgel as g
    from ngsgel.protocol import Protocol
    from ngsgel.simulation import Simulation
    model = g.Model(g.Gel(N_Omega=problem["N_Omega"], chi=problem["chi"], D1=1e-9), ())
    sc = model.scales

    def bath(mu):         # an impermeable solute sets the solvent potential (van 't Hoff)
        return g.Bath({}, {"IS": sc.conc_to_mM(-mu)} if mu < 0 else {})

    corner = None
    probes = {"u_corner_x": lambda s: corner(s.u)[0], "u_corner_y": lambda s: corner(s.u)[1]}
    t0 = time.perf_counter()
    sim = Simulation(mesh, model, "plane_strain", BCS,
                     Protocol.step(bath(problem["mu_before"]), bath(problem["mu_after"])),
                     probes=probes, mobility="lagged", fixed_dt=problem["dt"], max_order=1,
                     jacobian="fresh", newton_tol=problem["newton_tol"],
                     intorder=problem["quadrature_degree"], summary=False, compile=compile)
    setup_s = time.perf_counter() - t0
    corner = sim.at(1.0, 1.0)
    sim.forms.threads = threads
    jac = Timed(sim.forms, "linearization")
    res = Timed(sim.forms, "residual")
    factor, solve = Timed(sim.newton.linear, "factor"), Timed(sim.newton.linear, "solve")
    t0 = time.perf_counter()
    sim.run(problem["steps"] * problem["dt"])
    run_s = time.perf_counter() - t0
    rows = [{k: r[k] for k in ("t", "u_corner_x", "u_corner_y", "volume", "newton")}
            for r in sim.rows]
    return {"lambda0": float(sim.eq0.stretches[0]), "ndof": sim.forms.ndof,
            "cells": mesh.ne, "rows": rows, "run_s": run_s, "setup_s": setup_s,
            "newton_iterations": int(sum(r["newton"] for r in rows)),
            "jacobian_ms": jac.median_ms(), "residual_ms": res.median_ms(),
            "lu_ms": float(np.median(np.add(factor.times, solve.times))) * 1e3}


def fenics_available(python):
    return subprocess.run([python, "-c", "import dolfin"], capture_output=True).returncode == 0


def run_fenics(points, triangles, problem, python, workdir):
    """The FEniCS side in its own interpreter (dolfin importable there)."""
    setup, out = os.path.join(workdir, "peer_setup.json"), os.path.join(workdir, "peer_out.json")
    with open(setup, "w") as f:
        json.dump(dict(problem, points=points, triangles=triangles), f)
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    subprocess.run([python, FENICS, setup, out], check=True, env=env)
    with open(out) as f:
        result = json.load(f)
    os.remove(setup)
    os.remove(out)
    return result


def agreement(a, b):
    """Largest difference of corner displacement (relative to its largest value) and volume
    (relative) over the steps of two runs with the same times."""
    ta, tb = np.array([r["t"] for r in a["rows"]]), np.array([r["t"] for r in b["rows"]])
    if len(ta) != len(tb) or np.abs(ta - tb).max() > 1e-6 * ta.max():
        raise RuntimeError("the two runs' steps differ")
    ua = np.array([[r["u_corner_x"], r["u_corner_y"]] for r in a["rows"]])
    ub = np.array([[r["u_corner_x"], r["u_corner_y"]] for r in b["rows"]])
    va, vb = np.array([r["volume"] for r in a["rows"]]), np.array([r["volume"] for r in b["rows"]])
    return float(np.abs(ua - ub).max() / np.abs(ua).max()), float(np.abs(va / vb - 1).max())


def measure(maxh, problem, python, workdir, realcompile, repeats=1):
    """Each code's run ``repeats`` times, the codes alternating (this machine's speed drifts
    by up to 3x over minutes): per code the median of each time over the repeats."""
    from ngsgel.forms import compile_mode
    mesh = square_mesh(maxh)
    points, triangles = mesh_arrays(mesh)
    codes = {"ngsgel, one thread": lambda: run_ngsgel(mesh, problem, threads=False),
             "ngsgel, TaskManager": lambda: run_ngsgel(mesh, problem, threads=True)}
    if realcompile and compile_mode("real") == "real":
        codes["ngsgel, realcompile"] = lambda: run_ngsgel(mesh, problem, threads=False,
                                                          compile="real")
        codes["ngsgel, realcompile, TaskManager"] = lambda: run_ngsgel(
            mesh, problem, threads=True, compile="real")
    if fenics_available(python):
        codes["FEniCS, one thread"] = lambda: run_fenics(points, triangles, problem, python,
                                                         workdir)
    results = {name: [] for name in codes}
    for _ in range(repeats):
        for name, run in codes.items():
            results[name].append(run())
    runs = {name: median_run(rs) for name, rs in results.items()}
    ref = runs.get("FEniCS, one thread")
    rows = []
    for name, r in runs.items():
        du, dv = agreement(r, ref) if ref is not None and r is not ref else (0.0, 0.0)
        rows.append({"maxh": maxh, "code": name, "ndof": r["ndof"], "cells": r["cells"],
                     "jacobian_ms": r["jacobian_ms"], "residual_ms": r["residual_ms"],
                     "lu_ms": r["lu_ms"], "run_s": r["run_s"], "setup_s": r.get("setup_s", 0.0),
                     "repeats": repeats, "newton_iterations": r["newton_iterations"],
                     "lambda0": r["lambda0"], "max_rel_diff_u_corner": du,
                     "max_rel_diff_volume": dv, "final_volume": r["rows"][-1]["volume"]})
        print(f"{r['ndof']:6d} dofs  {name:22s} jacobian {r['jacobian_ms']:7.1f} ms  residual "
              f"{r['residual_ms']:6.1f} ms  LU {r['lu_ms']:6.1f} ms  run {r['run_s']:6.1f} s  "
              f"({r['newton_iterations']} Newton)  vs FEniCS {du:.1e} {dv:.1e}", flush=True)
    return rows


def median_run(results):
    """One run's rows with the median of each timing over repeated runs."""
    run = dict(results[0])
    for key in ("jacobian_ms", "residual_ms", "lu_ms", "run_s", "setup_s"):
        if key in run:
            run[key] = float(np.median([r[key] for r in results]))
    return run


def write(rows, out, problem):
    os.makedirs(os.path.join(out, "plots"), exist_ok=True)
    rows = write_csv(os.path.join(out, "peer.csv"), rows, ".6g")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 3.2))
    sizes = sorted({r["ndof"] for r in rows if r["code"].startswith("ngsgel, one")})
    for code in dict.fromkeys(r["code"] for r in rows):
        sel = [r for r in rows if r["code"] == code]
        ax.plot([r["ndof"] for r in sel], [r["run_s"] for r in sel], "o-", label=code)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("dofs")
    ax.set_ylabel(f"whole run [s] ({problem['steps']} steps)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "plots", "peer.png"), dpi=120)
    plt.close(fig)
    header = ["dofs", "code", "Jacobian [ms]", "residual [ms]", "LU [ms]", "whole run [s]",
              "Newton", "setup [s]", "vs FEniCS: u corner", "volume"]
    lines = markdown_table(header, [
        (r["ndof"], r["code"], f"{r['jacobian_ms']:.1f}", f"{r['residual_ms']:.1f}",
         f"{r['lu_ms']:.1f}", f"{r['run_s']:.2f}", r["newton_iterations"],
         f"{r['setup_s']:.1f}",
         *(("reference", "") if r["code"].startswith("FEniCS") else
           (f"{r['max_rel_diff_u_corner']:.1e}", f"{r['max_rel_diff_volume']:.1e}")))
        for r in rows])
    ratios = []
    for n in sizes:
        by = {r["code"]: r for r in rows if r["ndof"] == n}
        fe = by.get("FEniCS, one thread")
        if fe is None:
            continue
        for code, threaded in (("ngsgel, one thread", "ngsgel, TaskManager"),
                               ("ngsgel, realcompile", "ngsgel, realcompile, TaskManager")):
            if code not in by:
                continue
            one, tm = by[code], by[threaded]
            ratios.append((n, code, f"{one['jacobian_ms'] / fe['jacobian_ms']:.2f}",
                           f"{one['residual_ms'] / fe['residual_ms']:.2f}",
                           f"{one['lu_ms'] / fe['lu_ms']:.2f}",
                           f"{one['run_s'] / fe['run_s']:.2f}",
                           f"{tm['run_s'] / fe['run_s']:.2f}"))
    ratio_lines = (markdown_table(["dofs", "ngsgel", "Jacobian", "residual", "LU", "whole run",
                                   "whole run, TaskManager"], ratios) if ratios else
                   ["FEniCS (dolfin) was not importable: no ratios."])
    with open(os.path.join(out, "peer.md"), "w") as f:
        f.write("# ngsgel against legacy FEniCS (benchmarks/peer.py)\n\n"
                f"Neutral gel (NΩ = {problem['N_Omega']:g}, χ = {problem['chi']:g}), plane "
                f"strain on the dry unit square, μ̄ {problem['mu_before']:g} → "
                f"{problem['mu_after']:g} kT, {problem['steps']} backward-Euler steps of "
                f"{problem['dt']:g}, lagged mobility, u P2 × μ P1 on the same triangles, "
                f"quadrature degree {problem['quadrature_degree']}, Newton tolerance "
                f"{problem['newton_tol']:g}. Medians per call, then the median over "
                f"{rows[0]['repeats']} runs per code, the codes alternating; FEniCS with MUMPS "
                "on one thread. Written by `python benchmarks/peer.py`.\n\n"
                + "\n".join(lines) + "\n\nsetup: building the forms (realcompile: "
                "generating their C++ code and compiling it, or copying the objects that "
                "ngsgel's compiler cache kept from an earlier run, ngsgel/_compiler.py; "
                "realcompile assembles the residual and matrix at the integration points, "
                "ngsgel/pointwise.py). ngsgel / FEniCS (one thread each; the last column the "
                "same ngsgel with the TaskManager on every core):\n\n"
                + "\n".join(ratio_lines) + "\n\n![peer](plots/peer.png)\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the csv, plot and table (default benchmarks/)")
    ap.add_argument("--smoke", action="store_true", help="one coarse mesh, 5 steps")
    ap.add_argument("--fenics-python", default="/usr/bin/python3",
                    help="the Python that imports dolfin")
    ap.add_argument("--repeats", type=int, default=3, help="runs per code, alternating; the "
                    "medians are reported (default 3)")
    ap.add_argument("--maxh", type=float, nargs="+", default=[0.034, 0.017],
                    help="mesh sizes (default 0.034 0.017: 9.3k and 36.8k dofs)")
    args = ap.parse_args()
    out = study_folder(args, HERE)
    os.makedirs(out, exist_ok=True)
    problem = dict(PROBLEM, steps=5) if args.smoke else PROBLEM
    rows = []
    for maxh in ((0.25,) if args.smoke else args.maxh):
        rows += measure(maxh, problem, args.fenics_python, out, realcompile=not args.smoke,
                        repeats=1 if args.smoke else args.repeats)
    write(rows, out, problem)
    print(f"wrote {out}/peer.csv, peer.md, plots/peer.png")


if __name__ == "__main__":
    sys.exit(main())
