"""Issue 7 (beam bending, paper Sec. 5.4, Figs. 11–12): Fig. 12 and the convergence behind the
presets.

Run:  /opt/venv/bin/python benchmarks/beam.py [--quick] [--no-3d] [--workers 2]
Writes benchmarks/beam.md (tables of what was measured) next to this file, and the curves
(CSV), Fig. 12a/12b and the 3D comparison (PNG) into benchmarks/results/beam/.

A. mesh convergence (plane strain, d = 1e-3, 0.2 M → 0.24 M): cells across the width, their
   grading (the first cell sets the size of the first step's discretisation bump), cells
   along the length;
B. time-error tolerances;
C. Fig. 12a (d = 1e-3, 1e-2, 1e-1 at 0.2 M) and Fig. 12b (20, 100, 200 mM at d = 1e-3), with
   and without cross-diffusion, at the paper preset and at a finer mesh + tighter tolerances
   (the extrema's convergence, case by case);
D. 3D (the paper's beam, half in X) against plane strain;
E. the presets as `ngsgel run beam` runs them (wall and CPU time).
Times: wall (perf_counter) and CPU (process_time); the machine's load average is recorded
(other jobs share the 2 cores).
"""
import argparse
import csv
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time
from multiprocessing import get_context

import numpy as np

from _report import LINES, out, table   # noqa: E402  (benchmarks/ is on sys.path)

HERE = pathlib.Path(__file__).resolve().parent
RES = HERE / "results" / "beam"
from ngsgel.scenes import beam as bm          # noqa: E402

S = bm.SCENE
FINE = {"ny": 40, "grading": 3000.0, "nz": 10, "rtol": 3e-4, "atol_u": 3e-5, "atol_mu": 3e-4}


def load():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def case(over, preset="paper"):
    """One run (preset + ``over``): the curve and its numbers."""
    p = S.resolve(preset, dict(over, figures=False, n_vtk=0))
    w, c = time.perf_counter(), time.process_time()
    sim = S.simulate(p)
    w, c = time.perf_counter() - w, time.process_time() - c
    t, u = sim.series("t"), sim.series("u2_over_W")
    r = S.numbers(t, u, p["sign_floor"])
    st = sim.stepper.stats
    r.update({"over": over, "ne": sim.mesh.ne, "ndof": sim.problem.ndof, "steps": st.accepted,
              "rej": st.rejected_error + st.rejected_newton, "newton": st.newton_iterations,
              "wall": w, "cpu": c, "first": float(u[1]), "settled": sim.tracker.settled(sim),
              "min_u_all": float(u.min()), "t": t.tolist(), "u": u.tolist()})
    return r


def run_all(jobs, workers):
    if workers > 1 and len(jobs) > 1:
        with get_context("spawn").Pool(workers) as pool:
            return pool.starmap(case, jobs, chunksize=1)
    return [case(*j) for j in jobs]


def g(x, d=4):
    return f"{x:.{d}g}"


def row(label, r):
    return [label, r["ne"], r["ndof"], f"{r['steps']} ({r['rej']})", r["newton"],
            f"{r['wall']:.1f}", f"{r['cpu']:.1f}", f"{r['first']:+.2e}", g(r["u2_min"]),
            f"{r['t_u2_min']:.3g}", g(r["u2_max"]), f"{r['t_u2_max']:.3g}", r["signs"],
            f"{r['u2_final']:+.1e}", f"{r['t_final']:.3g}"]


HEAD = ["run", "elements", "ndof", "steps (rej.)", "Newton", "wall s", "CPU s", "u2 step 1",
        "u2_min", "t_min", "u2_max", "t_max", "signs", "u2 end", "t end"]


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def save_curves(name, results, labels):
    with open(RES / f"{name}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["curve", "t", "u2_over_W"])
        for lab, r in zip(labels, results):
            for t, u in zip(r["t"], r["u"]):
                w.writerow([lab, f"{t:.10g}", f"{u:.10g}"])


def fig12(panel, results, labels, title):
    from ngsgel.plotting import plt
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    styles = {}
    for lab, r in zip(labels, results):
        base = lab.replace(", no cross-diffusion", "")
        col = styles.setdefault(base, f"C{len(styles)}")
        ls = "--" if "no cross" in lab else "-"
        ax.semilogx(np.array(r["t"][1:]), np.array(r["u"][1:]), ls, color=col, label=lab)
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlim(1e-2, None)
    ax.set_xlabel("D1 t / W²")
    ax.set_ylabel("u2 / W  (< 0: left, away from the permeable face)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(RES / f"fig12{panel}.png", dpi=130)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="sections C and E only (into "
                    "beam_quick.md)")
    ap.add_argument("--no-3d", action="store_true")
    ap.add_argument("--only-3d", action="store_true", help="section D only (into beam_3d.md; "
                    "the plane-strain curves from results/beam/fig12a.csv)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    RES.mkdir(parents=True, exist_ok=True)
    out("# Benchmark 4: beam bending reversed by cross-diffusion (issue 7)")
    out()
    out("Generated by `benchmarks/beam.py`; curves, Fig. 12a/12b and the 3D comparison in "
        "`benchmarks/results/beam/` (git-ignored). Table 1 gel, NaCl, bath ×1.2 at t = 0+; "
        "dry beam W × W × 10 W (width Y, depth X, length Z); t = D1 t / W²; u2 = Y "
        "displacement of the top-left corner / W (< 0: left, away from the permeable face "
        "Y = W). Signs: the extrema larger than `sign_floor` = 1e-3 W in order. Machine "
        f"shared with other jobs (2 cores); load average at the start: {load()}.")
    out()
    base = {"d": 1e-3, "c_ion": 200.0}
    if args.only_3d:
        section_3d(args, base, load_curves("fig12a"))
        (HERE / "beam_3d.md").write_text("\n".join(LINES) + "\n")
        return
    if not args.quick:
        out("## A. Mesh (plane strain, d = 1e-3, 0.2 M → 0.24 M, paper tolerances)")
        out()
        meshes = [("ny 16, g 50, nz 10 (first cell 4.7e-3)", {"ny": 16, "grading": 50.0}),
                  ("ny 24, g 300, nz 10 (7.3e-4)", {"ny": 24, "grading": 300.0}),
                  ("ny 20, g 5000, nz 10 (7.2e-5)", {"ny": 20, "grading": 5000.0}),
                  ("ny 16, g 5000, nz 4 (fast preset mesh)", {"ny": 16, "grading": 5000.0,
                                                              "nz": 4}),
                  ("ny 30, g 2000, nz 5", {"nz": 5}),
                  ("**ny 30, g 2000, nz 10 (paper; 1.2e-4)**", {}),
                  ("ny 30, g 2000, nz 20", {"nz": 20}),
                  ("ny 40, g 3000, nz 10 (9.4e-5)", {"ny": 40, "grading": 3000.0}),
                  ("ny 60, g 10000, nz 10 (2.6e-5)", {"ny": 60, "grading": 1e4})]
        res = run_all([(dict(base, **m), "paper") for _, m in meshes], args.workers)
        table(HEAD, [row(lab, r) for (lab, _), r in zip(meshes, res)])
        ref = res[-1]
        out("Against the finest mesh: " + "; ".join(
            f"{lab.split(' (')[0]}: u2_min {100 * rel(r['u2_min'], ref['u2_min']):.2f} %, "
            f"u2_max {100 * rel(r['u2_max'], ref['u2_max']):.2f} %"
            for (lab, _), r in zip(meshes[:-1], res[:-1])) + ".")
        out()
        out("## B. Time-error tolerances (paper mesh)")
        out()
        tols = [("rtol 3e-3, atol_u 3e-4, atol_mu 3e-3", {"rtol": 3e-3, "atol_u": 3e-4,
                                                          "atol_mu": 3e-3}),
                ("**rtol 1e-3, atol_u 1e-4, atol_mu 1e-3 (paper)**", {}),
                ("rtol 3e-4, atol_u 3e-5, atol_mu 3e-4", {"rtol": 3e-4, "atol_u": 3e-5,
                                                          "atol_mu": 3e-4}),
                ("rtol 1e-4, atol_u 1e-5, atol_mu 1e-4", {"rtol": 1e-4, "atol_u": 1e-5,
                                                          "atol_mu": 1e-4}),
                ("dt0 1e-4", {"dt0": 1e-4})]
        res = run_all([(dict(base, **m), "paper") for _, m in tols], args.workers)
        table(HEAD, [row(lab, r) for (lab, _), r in zip(tols, res)])
        ref = res[3]
        out("Against the tightest: " + "; ".join(
            f"{lab.split(',')[0].strip('*')}: u2_min {100 * rel(r['u2_min'], ref['u2_min']):.2f} %, "
            f"u2_max {100 * rel(r['u2_max'], ref['u2_max']):.2f} %"
            for (lab, _), r in zip(tols, res) if r is not ref) + ".")
        out()

    out("## C. Fig. 12 (plane strain): paper preset and finer mesh + tighter tolerances")
    out()
    cases = [("a", "d = 1e-3", {"d": 1e-3}), ("a", "d = 1e-2", {"d": 1e-2}),
             ("a", "d = 1e-1", {"d": 1e-1}),
             ("b", "20 mM", {"c_ion": 20.0}), ("b", "100 mM", {"c_ion": 100.0})]
    jobs, labels = [], []
    for panel, lab, over in cases:
        for cross in (True, False):
            for fine in (False, True):
                o = dict(base, **over, cross_diffusion=cross, **(FINE if fine else {}))
                jobs.append((o, "paper"))
                labels.append((panel, lab + ("" if cross else ", no cross-diffusion"), fine))
    res = run_all(jobs, args.workers)
    rows, summary = [], []
    by = {lab: (r, rf) for (lab, r), (_, rf) in zip(
        [(l[1], r) for l, r in zip(labels, res) if not l[2]],
        [(l[1], r) for l, r in zip(labels, res) if l[2]])}
    for lab, (r, rf) in by.items():
        rows.append(row(lab, r))
        rows.append(row(lab + " (fine)", rf))
        summary.append([lab, r["signs"], rf["signs"], g(r["u2_min"]), g(r["u2_max"]),
                        f"{100 * rel(r['u2_min'], rf['u2_min']):.2f}" if rf["u2_min"] else "–",
                        f"{100 * rel(r['u2_max'], rf['u2_max']):.2f}",
                        f"{min(r['min_u_all'], 0):.1e}", f"{r['u2_final']:+.1e}",
                        f"{r['wall']:.1f}"])
    table(HEAD, rows)
    out("Summary (paper preset; fine = ny 40, g 3000, rtol 3e-4, atol_u 3e-5, atol_mu 3e-4):")
    out()
    table(["case", "signs", "signs (fine)", "u2_min", "u2_max", "Δmin %", "Δmax %",
           "min u2 (any)", "u2 end", "wall s"], summary)
    for panel, title in (("a", "Fig. 12a: 0.2 M → 0.24 M, plane strain"),
                         ("b", "Fig. 12b: d = 1e-3, ×1.2 jumps, plane strain")):
        sel = [(lab, r) for lab, r in by.items() if any(c[0] == panel and lab.startswith(c[1])
                                                        for c in cases)]
        if panel == "b":     # the 200 mM curves of panel a belong to panel b too
            sel = [(lab.replace("d = 1e-3", "200 mM"), r) for lab, r in by.items()
                   if lab.startswith("d = 1e-3")] + sel
        fig12(panel, [r[0] for _, r in sel], [lab for lab, _ in sel], title)
        save_curves(f"fig12{panel}", [r[0] for _, r in sel], [lab for lab, _ in sel])
    out("Figures: `results/beam/fig12a.png`, `fig12b.png` (curves in `fig12a.csv`, "
        "`fig12b.csv`).")
    out()

    if not args.no_3d:
        section_3d(args, base, {lab: r for lab, (r, _) in by.items()})
    section_cli()
    name = "beam_quick.md" if args.quick else "beam.md"
    (HERE / name).write_text("\n".join(LINES) + "\n")


def load_curves(name):
    curves = {}
    with open(RES / f"{name}.csv") as f:
        for r in csv.DictReader(f):
            c = curves.setdefault(r["curve"], {"t": [], "u": []})
            c["t"].append(float(r["t"]))
            c["u"].append(float(r["u2_over_W"]))
    for c in curves.values():
        t, u = np.array(c["t"]), np.array(c["u"])
        c.update(S.numbers(t, u, 1e-3))
    return curves


def section_3d(args, base, ps_curves):
    out("## D. 3D (half beam, nx = 1 cell across the half depth) against plane strain")
    out()
    d3 = [("3d, d = 1e-3", dict(base, model="3d")),
          ("3d, d = 1e-3, nx 2, nz 20", dict(base, model="3d", nx=2, nz=20)),
          ("3d, d = 1e-3, no cross-diffusion", dict(base, model="3d",
                                                    cross_diffusion=False)),
          ("3d, d = 1e-1", dict(base, model="3d", d=1e-1))]
    res = run_all([(o, "paper") for _, o in d3], args.workers)
    table(HEAD, [row(lab, r) for (lab, _), r in zip(d3, res)])
    ps = ps_curves["d = 1e-3"]
    fig12("_3d", [ps, res[0], res[2], ps_curves["d = 1e-3, no cross-diffusion"]],
          ["plane strain", "3d", "3d, no cross-diffusion", "plane strain, no cross-diffusion"],
          "d = 1e-3, 0.2 M → 0.24 M: 3D vs plane strain")
    save_curves("fig12_3d", res, [lab for lab, _ in d3])
    out(f"3D / plane strain at d = 1e-3: u2_min {res[0]['u2_min'] / ps['u2_min']:.3f}, "
        f"u2_max {res[0]['u2_max'] / ps['u2_max']:.3f}, t_min "
        f"{res[0]['t_u2_min'] / ps['t_u2_min']:.3f}, t_max "
        f"{res[0]['t_u2_max'] / ps['t_u2_max']:.3f}. Figure: `results/beam/fig12_3d.png`.")
    out()


def section_cli():
    out("## E. `ngsgel run beam` as a user runs it (one at a time)")
    out()
    rows = []
    for preset in ("fast", "paper"):
        with tempfile.TemporaryDirectory() as tmp:
            w, c0 = time.perf_counter(), os.times()
            r = subprocess.run([sys.executable, "-m", "ngsgel", "run", "beam", "--preset",
                                preset, "--quiet", "--out", tmp], cwd=tmp, capture_output=True,
                               text=True)
            w = time.perf_counter() - w
            c1 = os.times()
            cpu = (c1.children_user + c1.children_system) - (c0.children_user +
                                                             c0.children_system)
            if r.returncode:
                rows.append([preset, "failed: " + r.stderr.strip().splitlines()[-1]])
                continue
            with open(os.path.join(tmp, "summary.json")) as f:
                s = json.load(f)
            rows.append([preset, f"{w:.1f}", f"{cpu:.1f}", f"{s['fem_wall_s']:.1f}",
                         s["steps_accepted"], s["signs"], g(s["u2_min"]), g(s["u2_max"]),
                         s.get("no_cross", {}).get("signs", "–"), load()])
    table(["preset", "wall s (total)", "CPU s", "FEM wall s (main run)", "steps", "signs",
           "u2_min", "u2_max", "signs without cross-diffusion", "load after"], rows)


if __name__ == "__main__":
    main()
