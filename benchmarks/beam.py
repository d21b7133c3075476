"""Issue 7 (beam bending, paper Sec. 5.4, Figs. 11–12): Fig. 12 and the convergence behind the
presets.

Run:  /opt/venv/bin/python benchmarks/beam.py [--quick] [--no-3d] [--workers 2] [--smoke]
      [--out DIR]
Writes benchmarks/beam.md (tables of what was measured) next to this file, and the curves
(CSV), Fig. 12a/12b and the 3D comparison (PNG) into benchmarks/results/beam/ (``--out DIR``:
DIR/beam.md and DIR/results/beam/). ``--smoke``: the --quick sections (or those of --d1e-2,
--only-3d) with every run shrunk to a few cells and t <= 0.1 (the code paths only; the numbers
mean nothing), into a temporary folder unless ``--out`` is given.

A. mesh convergence (plane strain, d = 1e-3, 0.2 M → 0.24 M): cells across the width, their
   grading (the first cell sets the size of the first step's discretisation bump), cells
   along the length;
B. time-error tolerances;
C. Fig. 12a (d = 1e-3, 1e-2, 1e-1 at 0.2 M) and Fig. 12b (20, 100, 200 mM at d = 1e-3), with
   and without cross-diffusion, at the paper preset and at a finer mesh + tighter tolerances
   (the extrema's convergence, case by case);
D. 3D (the paper's beam, half in X) against plane strain;
E. the presets as `ngsgel run beam` runs them (wall and CPU time).
``--d1e-2``: the convergence study of the small left bend at d = 1e-2 (mesh and time levels,
   Richardson limits) into benchmarks/beam_d1e-2.md; the runs are cached in
   results/beam/d1e-2_runs.jsonl (``--rerun`` ignores the cache), one at a time.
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
OUT = HERE                          # where the .md files go (--out)
RES = OUT / "results" / "beam"
from ngsgel.scenes import beam as bm          # noqa: E402

S = bm.SCENE
# finer than the paper preset (ny 80, grading 1000, nz 5) in ny and in time; nz 5 (nz 5 -> 10
# moves u2_min at d = 1e-2 by 0.3 %, beam_d1e-2.md A5)
FINE = {"ny": 120, "grading": 1000.0, "nz": 5, "rtol": 3e-4, "atol_u": 3e-5, "atol_mu": 3e-4}
# --smoke: every run on a few cells to t = 0.1 (the code paths only); set by main, passed to
# the workers with each job
SMOKE = None
SMOKE_RUN = {"ny": 4, "grading": 100.0, "nz": 2, "nx": 1, "t_end": 0.1}


def load():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def case(over, preset="paper", smoke=None):
    """One run (preset + ``over``, then ``smoke``: the shrunk run of --smoke): the curve and
    its numbers."""
    p = S.resolve(preset, dict(over, figures=False, n_vtk=0, **(smoke or SMOKE or {})))
    w, c = time.perf_counter(), time.process_time()
    sim = S.simulate(p)
    w, c = time.perf_counter() - w, time.process_time() - c
    t, u = sim.series("t"), sim.series("u2_over_W")
    r = S.numbers(t, u, p["sign_floor"])
    st = sim.stats
    r.update({"over": over, "ne": sim.mesh.ne, "ndof": sim.forms.ndof, "steps": st.accepted,
              "rej": st.rejected_error + st.rejected_newton, "newton": st.newton_iterations,
              "wall": w, "cpu": c, "first": float(u[1]),
              "settled": bool(sim.stop_condition(sim)),
              "min_u_all": float(u.min()), "t": t.tolist(), "u": u.tolist()})
    return r


def run_all(jobs, workers):
    jobs = [tuple(j) + (SMOKE,) for j in jobs]     # spawned workers do not see main's SMOKE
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
    ap.add_argument("--d1e-2", dest="d1e2", action="store_true", help="the d = 1e-2 "
                    "convergence study only (into beam_d1e-2.md)")
    ap.add_argument("--rerun", action="store_true", help="with --d1e-2: ignore cached runs")
    ap.add_argument("--smoke", action="store_true", help="every run shrunk to a few cells and "
                    "t <= 0.1: the code paths only, into a temporary folder")
    ap.add_argument("--out", help="folder of the .md files and results/beam/ (default: "
                    "benchmarks/; with --smoke a temporary folder)")
    args = ap.parse_args()
    global OUT, RES, D12_CACHE, SMOKE
    if args.smoke:
        SMOKE = SMOKE_RUN
    if args.out or args.smoke:
        OUT = pathlib.Path(args.out or tempfile.mkdtemp(prefix="beam_smoke_"))
        RES = OUT / "results" / "beam"
        D12_CACHE = RES / "d1e-2_runs.jsonl"
    RES.mkdir(parents=True, exist_ok=True)
    if args.d1e2:
        if SMOKE:       # the left bend at d = 1e-2 needs t ~ 1 on the smoke mesh
            SMOKE = dict(SMOKE_RUN, t_end=1.0)
        study_d1e2(args.rerun)
        write(OUT / "beam_d1e-2.md")
        return
    out("# Benchmark 4: beam bending reversed by cross-diffusion (issue 7)")
    out()
    out("Generated by `benchmarks/beam.py`; curves, Fig. 12a/12b and the 3D comparison in "
        "`benchmarks/results/beam/` (git-ignored). Table 1 gel, NaCl, bath ×1.2 at t = 0+; "
        "dry beam W × W × 10 W (width Y, depth X, length Z); t = D1 t / W²; u2 = Y "
        "displacement of the top-left corner / W (< 0: left, away from the permeable face "
        "Y = W). Signs: the extrema larger than `sign_floor` = 2e-3 W (the default) in order. Machine "
        f"shared with other jobs (2 cores); load average at the start: {load()}.")
    out()
    base = {"d": 1e-3, "c_ion": 200.0}
    if args.only_3d:
        section_3d(args, base, load_curves("fig12a"))
        write(OUT / "beam_3d.md")
        return
    if not args.quick:
        out("## A. Mesh (plane strain, d = 1e-3, 0.2 M → 0.24 M, paper tolerances)")
        out()
        def m(ny, gr, nz):
            return {"ny": ny, "grading": gr, "nz": nz}

        meshes = [("ny 16, g 50, nz 10 (first cell 4.7e-3)", m(16, 50.0, 10)),
                  ("ny 24, g 300, nz 10 (7.3e-4)", m(24, 300.0, 10)),
                  ("ny 20, g 5000, nz 10 (7.2e-5)", m(20, 5000.0, 10)),
                  ("ny 12, g 1e4, nz 2 (fast preset mesh)", m(12, 1e4, 2)),
                  ("ny 30, g 2000, nz 10 (old paper; 1.2e-4)", m(30, 2000.0, 10)),
                  ("ny 40, g 3000, nz 10 (9.4e-5)", m(40, 3000.0, 10)),
                  ("ny 80, g 1000, nz 2", m(80, 1000.0, 2)),
                  ("**ny 80, g 1000, nz 5 (paper; 1.1e-4)**", m(80, 1000.0, 5)),
                  ("ny 80, g 1000, nz 10", m(80, 1000.0, 10)),
                  ("ny 120, g 1000, nz 10 (7.3e-5)", m(120, 1000.0, 10))]
        res = run_all([(dict(base, **o), "paper") for _, o in meshes], args.workers)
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
    out("Summary (paper preset; fine = " + ", ".join(f"{k} {v:g}" for k, v in FINE.items())
        + "; d = 1e-2 in detail, with the limit: beam_d1e-2.md):")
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
    write(OUT / ("beam_quick.md" if args.quick else "beam.md"))


def write(path):
    path.write_text("\n".join(LINES) + "\n")
    print(f"written {path}")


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
          ("3d, d = 1e-3, nx 2, nz 10", dict(base, model="3d", nx=2, nz=10)),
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
    q = {k: res[0][k] / ps[k] if ps[k] else float("nan")     # nan: no such extremum
         for k in ("u2_min", "u2_max", "t_u2_min", "t_u2_max")}
    out(f"3D / plane strain at d = 1e-3: u2_min {q['u2_min']:.3f}, u2_max {q['u2_max']:.3f}, "
        f"t_min {q['t_u2_min']:.3f}, t_max {q['t_u2_max']:.3f}. Figure: "
        "`results/beam/fig12_3d.png`.")
    out()


def section_cli():
    out("## E. `ngsgel run beam` as a user runs it (one at a time)")
    out()
    rows = []
    smoke = [a for k, v in (SMOKE or {}).items() for a in ("--set", f"{k}={v}")]
    for preset in ("fast", "paper"):
        with tempfile.TemporaryDirectory() as tmp:
            w, c0 = time.perf_counter(), os.times()
            r = subprocess.run([sys.executable, "-m", "ngsgel", "run", "beam", "--preset",
                                preset, "--quiet", "--out", tmp] + smoke, cwd=tmp,
                               capture_output=True, text=True)
            w = time.perf_counter() - w
            c1 = os.times()
            cpu = (c1.children_user + c1.children_system) - (c0.children_user +
                                                             c0.children_system)
            if r.returncode:
                rows.append([preset, "failed: " + r.stderr.strip().splitlines()[-1]])
                continue
            with open(os.path.join(tmp, "summary.json")) as f:
                s = json.load(f)
            rows.append([preset, f"{w:.1f}", f"{cpu:.1f}", f"{s['wall_s']:.1f}",
                         s["steps_accepted"], s["signs"], g(s["u2_min"]), g(s["u2_max"]),
                         s.get("no_cross", {}).get("signs", "–"), load()])
    table(["preset", "wall s (total)", "CPU s", "FEM wall s (main run)", "steps", "signs",
           "u2_min", "u2_max", "signs without cross-diffusion", "load after"], rows)


# ---------------------------------------------------------------------------------------------
# --d1e-2: convergence of the small left bend at d = 1e-2 (0.2 M -> 0.24 M, plane strain)
OLD = {"ny": 30, "grading": 2000.0, "nz": 10, "rtol": 1e-3, "atol_u": 1e-4, "atol_mu": 1e-3,
       "dt0": 1e-6}                  # the paper preset before this study
NEW = dict(OLD, ny=80, grading=1000.0, nz=5)      # the paper preset (defaults) after it
D12_CACHE = RES / "d1e-2_runs.jsonl"


def tol(r):
    return {"rtol": r, "atol_u": float(f"{0.1 * r:.3g}"), "atol_mu": r}


def d12_levels():
    """(family, label, key value, full mesh + tolerance spec); every spec explicit, so that the
    study does not move with the defaults."""
    fam = []
    for ny in (20, 30, 45, 68, 100):
        fam.append(("M1", f"ny {ny}", 1.0 / ny, dict(OLD, ny=ny)))
    for ny in (30, 45, 60, 68, 80, 100):
        fam.append(("M2", f"ny {ny}", 1.0 / ny, dict(OLD, ny=ny, grading=1000.0, nz=5)))
    for gr in (500.0, 2000.0, 8000.0):
        fam.append(("M3", f"grading {gr:g}", gr, dict(OLD, grading=gr)))
    for nz in (5, 10, 20):
        fam.append(("M4", f"ny 30 g 2000, nz {nz}", 1.0 / nz, dict(OLD, nz=nz)))
    for nz in (5, 10):
        fam.append(("M5", f"ny 68 g 1000, nz {nz}", 1.0 / nz, dict(OLD, ny=68, grading=1000.0,
                                                                   nz=nz)))
    for r in (3e-3, 1e-3, 3e-4, 1e-4, 3e-5):
        fam.append(("T1", f"rtol {r:g}", r, dict(OLD, **tol(r))))
    for dt0 in (1e-7, 1e-6, 1e-5, 1e-4):
        fam.append(("T2", f"dt0 {dt0:g}", dt0, dict(OLD, dt0=dt0)))
    for r in (3e-3, 1e-3, 3e-4, 1e-4):
        fam.append(("T3", f"rtol {r:g}", r, dict(NEW, **tol(r))))
    fam.append(("R", "ny 100 g 1000 nz 10, rtol 1e-4", 0.0,
                dict(OLD, ny=100, grading=1000.0, nz=10, **tol(1e-4))))
    fam.append(("P", "fast preset", 0.0, dict(OLD, ny=12, grading=1e4, nz=2, **tol(3e-3))))
    fam.append(("P", "old 'fine' (ny 40 g 3000 nz 10, rtol 3e-4)", 0.0,
                dict(OLD, ny=40, grading=3000.0, **tol(3e-4))))
    return fam


D12_FAMILIES = {
    "M1": "A1. Cells across the width, grading 2000, nz 10, rtol 1e-3 (the old paper line)",
    "M2": "A2. Cells across the width, grading 1000, nz 5, rtol 1e-3 (the new default's line)",
    "M3": "A3. Grading at ny 30, nz 10 (first cell against interior cells; not a sequence)",
    "M4": "A4. Cells along the length at ny 30, grading 2000",
    "M5": "A5. Cells along the length at ny 68, grading 1000",
    "T1": "B1. Tolerances (rtol, atol_u = rtol/10 W, atol_mu = rtol kT) at the old paper mesh",
    "T2": "B2. First step dt0 at the old paper mesh",
    "T3": "B3. Tolerances at the new default mesh (ny 80, grading 1000, nz 5)",
    "R": "C. Reference: finest mesh and tight tolerances together",
    "P": "D. Other presets and the old 'fine' run of beam_quick.md"}


def d12_key(spec, over=None):
    key = dict(spec, **(over or {}))
    if SMOKE:           # shrunk runs never pass for the study's own in a shared cache
        key["smoke"] = SMOKE
    return json.dumps(key, sort_keys=True)


def d12_cached(rerun):
    got = {}
    if D12_CACHE.exists() and not rerun:
        for line in D12_CACHE.read_text().splitlines():
            r = json.loads(line)
            got[r["key"]] = r
    return got


def d12_case(spec, cache, over=None):
    """One run (d = 1e-2, 200 mM unless ``over`` says otherwise), cached by its full spec."""
    k = d12_key(spec, over)
    if k not in cache:
        o = dict({"d": 1e-2, "c_ion": 200.0}, **spec)
        o.update(over or {})
        r = case(o)
        r = {a: b for a, b in r.items() if a not in ("t", "u")}
        r.update(key=k, load=load(), date=time.strftime("%Y-%m-%d %H:%M"))
        cache[k] = r
        with open(D12_CACHE, "a") as f:
            f.write(json.dumps(r, default=float) + "\n")
    return cache[k]


def richardson(h, u):
    """Limit and order from the last three levels (u = u∞ + C h^p, h decreasing): p from the
    ratio of the successive differences (bisection), or p = 2 when they do not shrink."""
    (h1, h2, h3), (u1, u2, u3) = h[-3:], u[-3:]
    q = (u3 - u2) / (u2 - u1) if u2 != u1 else 0.0

    def f(p):
        return (h3 ** p - h2 ** p) / (h2 ** p - h1 ** p) - q
    if not 0.0 < q < 1.0:
        p = 2.0
    else:
        lo, hi = 0.05, 8.0
        if f(lo) * f(hi) > 0:
            p = 2.0
        else:
            for _ in range(100):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if f(lo) * f(mid) > 0 else (lo, mid)
            p = 0.5 * (lo + hi)
    return u3 + (u3 - u2) * h3 ** p / (h2 ** p - h3 ** p), p


def pct(a, b):
    return f"{100 * (a - b) / abs(b):+.2f}" if b else "–"


def study_d1e2(rerun):
    cache = d12_cached(rerun)
    levels = d12_levels()
    res = [(f, lab, h, spec, d12_case(spec, cache)) for f, lab, h, spec in levels]
    fam = {}
    for f, lab, h, spec, r in res:
        fam.setdefault(f, []).append((lab, h, spec, r))

    def lim(f, key):
        rows = fam[f]
        if f == "M2":        # ratios ~1.5 for the order: ny 45, 68, 100
            rows = [x for x in rows if x[2]["ny"] in (45, 68, 100)]
        return richardson([x[1] for x in rows], [x[3][key] for x in rows])

    # the limit: the mesh limit of A1 (nz 10: converged along the length, A4) plus the time
    # correction (limit − rtol 1e-3) of B3; cross-check: A2 + the nz correction of A5 + B3
    est = {}
    for key in ("u2_min", "u2_max", "t_u2_min", "t_u2_max"):
        m1, p1 = lim("M1", key)
        m2, p2 = lim("M2", key)
        t3, q3 = lim("T3", key)
        t1, q1 = lim("T1", key)
        dt = t3 - fam["T3"][1][3][key]
        dnz = fam["M5"][1][3][key] - fam["M5"][0][3][key]
        est[key] = {"M1": (m1, p1), "M2": (m2, p2), "T1": (t1, q1), "T3": (t3, q3),
                    "dt": dt, "dnz": dnz, "limit": m1 + dt, "check": m2 + dnz + dt}
    L = {k: v["limit"] for k, v in est.items()}

    loads = sorted({r.get("load", "") for *_, r in res} - {""})
    out("# Beam, d = 1e-2: convergence of the extrema in mesh and time (issue 7)")
    out()
    out("Generated by `benchmarks/beam.py --d1e-2` (runs cached in "
        "`benchmarks/results/beam/d1e-2_runs.jsonl`, git-ignored; `--rerun` repeats them). "
        "Plane strain, Table 1 gel, D_ion = 1e-2 D1, NaCl 0.2 M → 0.24 M at t = 0+, dry beam "
        "W × 10 W, t = D1 t / W², u2 = Y displacement of the top-left corner / W. Every run "
        "alone on one core (the other core busy with other jobs); CPU = process_time, wall = "
        "perf_counter of `simulate`; load averages during the runs: "
        f"{', '.join(loads) if loads else 'not recorded'} (runs without a recorded load: the "
        "exploration runs of the same code, one at a time, load 1.5–2.3). Extrema "
        "parabola-refined in log t (`curves.extremum`). Δ % = 100 (value − reference) / "
        "|reference|, the reference being the finest level of the table or the estimated limit "
        "(E); Δmin > 0: a smaller left bend than the reference.")
    out()
    out("Old paper preset: ny 30, grading 2000, nz 10, rtol 1e-3, atol_u 1e-4, atol_mu 1e-3, "
        "dt0 1e-6. New default (paper preset): ny 80, grading 1000, nz 5, same tolerances.")
    out()
    out("Code version: the study ran 11:24–12:25 on 2026-12-14, across commit fa44299 (12:00; "
        "the working tree changed at 11:42–11:48: BDF2 steps that raise the grand potential "
        "redone with backward Euler, Newton's mass rows balanced). Runs of both ends repeated "
        "under the new code reproduce u2_min, u2_max, steps and Newton iterations bit for bit "
        "(the old paper preset, first run 11:25, again at 12:28; the new default, ~11:44, again "
        "as the CLI run at 12:25), so the tables mix no code versions in effect.")
    out()
    head = ["level", "elements", "ndof", "steps (rej.)", "Newton", "CPU s", "wall s",
            "u2 step 1", "u2_min", "t_min", "u2_max", "t_max", "signs", "Δmin % finest",
            "Δmax % finest", "Δmin % limit", "Δmax % limit"]
    for f, title in D12_FAMILIES.items():
        rows = fam[f]
        fin = rows[-1][3]
        out(f"## {title}")
        out()
        table(head, [[lab, r["ne"], r["ndof"], f"{r['steps']} ({r['rej']})", r["newton"],
                      f"{r['cpu']:.1f}", f"{r['wall']:.1f}", f"{r['first']:+.1e}",
                      f"{r['u2_min']:.5f}", f"{r['t_u2_min']:.3f}", f"{r['u2_max']:.4f}",
                      f"{r['t_u2_max']:.1f}", r["signs"],
                      pct(r["u2_min"], fin["u2_min"]), pct(r["u2_max"], fin["u2_max"]),
                      pct(r["u2_min"], L["u2_min"]), pct(r["u2_max"], L["u2_max"])]
                     for lab, h, spec, r in rows])
        if f in ("M1", "M2", "T1", "T3"):
            d = [r["u2_min"] for *_, r in rows]
            out("Successive differences of u2_min: " + ", ".join(
                f"{b - a:+.2e}" for a, b in zip(d, d[1:])) + "; Richardson (last three): " +
                "; ".join(f"{k} → {est[k][f][0]:.5g} (order {est[k][f][1]:.2f})"
                          for k in ("u2_min", "u2_max", "t_u2_min", "t_u2_max")) + ".")
            out()

    out("## E. Estimated limit")
    out()
    table(["quantity", "A1 mesh limit (rtol 1e-3)", "A2 mesh limit (nz 5)", "nz 5 → 10 (A5)",
           "B3 time limit − rtol 1e-3", "B1 time limit", "**limit** = A1 + B3", "check: A2 + A5 + B3"],
          [[k, f"{v['M1'][0]:.5g} (p {v['M1'][1]:.2f})", f"{v['M2'][0]:.5g} (p {v['M2'][1]:.2f})",
            f"{v['dnz']:+.2e}", f"{v['dt']:+.2e}", f"{v['T1'][0]:.5g}",
            f"**{v['limit']:.5g}**", f"{v['check']:.5g}"] for k, v in est.items()])
    ref = fam["R"][0][3]
    out(f"The reference run (C) is {pct(ref['u2_min'], L['u2_min'])} % (u2_min) and "
        f"{pct(ref['u2_max'], L['u2_max'])} % (u2_max) from the limit.")
    out()
    out("## F. Presets against the limit")
    out()
    prows = [("old paper (ny 30 g 2000 nz 10)", fam["M1"][1][3]),
             ("**new default** (ny 80 g 1000 nz 5)", fam["M2"][4][3]),
             ("ny 68 g 1000 nz 5", fam["M2"][3][3]),
             ("ny 60 g 1000 nz 5 (old cost)", fam["M2"][2][3]),
             ("fast preset", fam["P"][0][3]), ("old 'fine'", fam["P"][1][3])]
    table(["preset", "ndof", "CPU s", "wall s", "u2_min", "Δmin %", "u2_max", "Δmax %",
           "t_min", "t_max", "signs", "within 2 %"],
          [[lab, r["ndof"], f"{r['cpu']:.1f}", f"{r['wall']:.1f}", f"{r['u2_min']:.5f}",
            pct(r["u2_min"], L["u2_min"]), f"{r['u2_max']:.4f}", pct(r["u2_max"], L["u2_max"]),
            f"{r['t_u2_min']:.3f}", f"{r['t_u2_max']:.1f}", r["signs"],
            "yes" if max(abs(r["u2_min"] / L["u2_min"] - 1),
                         abs(r["u2_max"] / L["u2_max"] - 1)) < 0.02 else "no"]
           for lab, r in prows])

    out("## G. The new default at the other Fig. 12 cases (against beam_quick.md, old paper "
        "preset and old 'fine')")
    out()
    quick = {"d = 1e-3": (-0.5759, 6.702, -0.5782, 6.7, "-+"),
             "d = 1e-3, no cross-diffusion": (-11.09, 14.33, -11.07, 14.31, "+-"),
             "d = 1e-1": (None, 3.416, None, 3.41, "+"),
             "d = 1e-1, no cross-diffusion": (-0.5871, 3.455, -0.5866, 3.45, "+-")}
    quick["d = 1e-3, nz 10"] = quick["d = 1e-3"]
    others = [("d = 1e-3", {"d": 1e-3}), ("d = 1e-3, nz 10", {"d": 1e-3, "nz": 10}),
              ("d = 1e-3, no cross-diffusion", {"d": 1e-3, "cross_diffusion": False}),
              ("d = 1e-1", {"d": 1e-1}),
              ("d = 1e-1, no cross-diffusion", {"d": 1e-1, "cross_diffusion": False})]
    rows = []
    for lab, o in others:
        r = d12_case(NEW, cache, o)
        q = quick[lab]
        rows.append([lab, r["ndof"], f"{r['steps']} ({r['rej']})", f"{r['cpu']:.1f}",
                     f"{r['wall']:.1f}", f"{r['first']:+.1e}", r["signs"], q[4],
                     f"{r['u2_min']:.4g}" if q[0] else f"({r['u2_min']:.1e})",
                     pct(r["u2_min"], q[2]) if q[2] else "–", f"{r['t_u2_min']:.3g}",
                     f"{r['u2_max']:.4g}", pct(r["u2_max"], q[3]), f"{r['t_u2_max']:.3g}",
                     f"{r['u2_final']:+.1e}"])
    table(["case", "ndof", "steps (rej.)", "CPU s", "wall s", "u2 step 1", "signs",
           "signs (beam_quick)", "u2_min", "Δ % old fine", "t_min", "u2_max", "Δ % old fine",
           "t_max", "u2 end"], rows)

    out("## H. 3D (half beam, nx 1) at the new default mesh, d = 1e-3 (against beam_quick.md "
        "D: old paper mesh −0.7218 / 5.023, nx 2 nz 20 −0.7168 / 5.021)")
    out()
    rows = []
    for lab, o, rv in (("3d, d = 1e-3", {}, (-0.7168, 5.021)),
                        ("3d, d = 1e-3, no cross-diffusion (old paper mesh: −6.046 / 8.283)",
                         {"cross_diffusion": False}, (-6.046, 8.283))):
        r = d12_case(NEW, cache, dict({"d": 1e-3, "model": "3d"}, **o))
        rows.append([lab, r["ne"], r["ndof"], f"{r['steps']} ({r['rej']})", r["newton"],
                     f"{r['cpu']:.1f}", f"{r['wall']:.1f}", f"{r['first']:+.1e}", r["signs"],
                     f"{r['u2_min']:.4g}", pct(r["u2_min"], rv[0]), f"{r['t_u2_min']:.3g}",
                     f"{r['u2_max']:.4g}", pct(r["u2_max"], rv[1]), f"{r['t_u2_max']:.3g}",
                     f"{r['u2_final']:+.1e}"])
    table(["case", "elements", "ndof", "steps (rej.)", "Newton", "CPU s", "wall s", "u2 step 1",
           "signs", "u2_min", "Δ % ref.", "t_min", "u2_max", "Δ % ref.", "t_max", "u2 end"],
          rows)

    old, new = fam["M1"][1][3], fam["M2"][4][3]
    m1 = [r["u2_min"] for *_, r in fam["M1"]]
    out("## I. Conclusion")
    out()
    out(f"- The left bend at d = 1e-2 is the hardest extremum: u2_min → **{L['u2_min']:.5f} W** "
        f"at t → {L['t_u2_min']:.2f} (u2_max → **{L['u2_max']:.3f} W** at t → "
        f"{L['t_u2_max']:.0f}). The two independent mesh lines (A1, A2 + A5) agree on it to "
        f"{100 * abs(est['u2_min']['check'] / L['u2_min'] - 1):.2f} % (u2_max "
        f"{100 * abs(est['u2_max']['check'] / L['u2_max'] - 1):.2f} %); the reference run C, "
        "finest in both, is within "
        f"{100 * abs(ref['u2_min'] / L['u2_min'] - 1):.2f} % / "
        f"{100 * abs(ref['u2_max'] / L['u2_max'] - 1):.2f} % of it.")
    out(f"- u2_min converges at second order in the cells across the width (A1: successive "
        f"differences {', '.join(f'{abs(b - a):.1e}' for a, b in zip(m1, m1[1:]))} W for ny × "
        "1.5; Richardson order "
        f"{est['u2_min']['M1'][1]:.1f}) and hardly at all in time (B1, B3: ≤ 0.6 % from "
        "rtol 3e-3 to 3e-5; dt0 irrelevant, B2) or along the length (A4, A5: nz 5 → 10 "
        "≤ 0.35 %). The interior cells matter, not the first cell: at fixed ny a stronger "
        "grading shrinks the first-step bump but makes u2_min worse (A3).")
    out(f"- The old paper preset (ny 30, grading 2000, nz 10) is {pct(old['u2_min'], L['u2_min'])} "
        f"% off in u2_min (the 3.2 % against the old 'fine' run understated it: that run is "
        f"itself {pct(fam['P'][1][3]['u2_min'], L['u2_min'])} % off), "
        f"{pct(old['u2_max'], L['u2_max'])} % in u2_max.")
    out(f"- **New default** (paper preset): ny 80, grading 1000 (first cell 1.1e-4 W as before, "
        f"first-step bump {new['first']:.1e} W), nz 5, tolerances unchanged: u2_min "
        f"{pct(new['u2_min'], L['u2_min'])} %, u2_max {pct(new['u2_max'], L['u2_max'])} %, "
        f"t_min {pct(new['t_u2_min'], L['t_u2_min'])} %, t_max "
        f"{pct(new['t_u2_max'], L['t_u2_max'])} % (its mesh error alone is "
        f"{pct(new['u2_min'], est['u2_min']['M1'][0])} % in u2_min against the A1 mesh limit; "
        "the time error of rtol 1e-3, of the other sign, takes 0.46 % off it: B3 at rtol 1e-4 "
        f"is {pct(fam['T3'][-1][3]['u2_min'], L['u2_min'])} % from the limit), at "
        f"{new['cpu']:.0f} s CPU per plane-strain "
        f"run (old {old['cpu']:.0f} s). Every plane-strain case of G at the default mesh stays "
        "≤ 60 s (the slowest, d = 1e-3 without cross-diffusion, 49 s) with the signs and "
        "extrema of beam_quick.md (≤ 0.6 % from the old 'fine' runs). `ngsgel run beam --set d=1e-2` (main run + the "
        "no-cross-diffusion reference, figures, VTK), measured once by hand: 78.7 s wall, "
        "78.9 s CPU, main FEM run 35.3 s (load 0.5–0.9).")
    out("- 3D at the new default (H): 445 s wall / 474 s CPU with cross-diffusion, 524 s wall / "
        "617 s CPU without (old mesh: 317 / 373 and 356 / 477): within 10 min wall on 2 cores, "
        "the no-cross-diffusion reference 3 % over 10 min of CPU; `--set ny=60` keeps the old "
        "3D cost (plane strain: u2_min 1.5 % off at d = 1e-2). The 3D u2_min at d = 1e-3 moves "
        "by −1.8 % from ny 30 to ny 80 (the ny effect of plane strain, −1.0 %), signs now −+ "
        "(the first-step bump 7e-4 W, below the sign floor).")
    out()
    return est


if __name__ == "__main__":
    main()
